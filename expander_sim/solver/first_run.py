"""First run after an install: the kernels compile once into Numba's disk cache (NUMBA_CACHE_DIR), which is
most of a fresh install's first run. Say so on stderr and how long it takes, and share the work between
two cores: a second process (:mod:`.precompile`) compiles the chamber right-hand side and then the
explicit cycle kernel while this one builds the property table, compiles the property kernels and then
the stiff cycle kernel (the right-hand side, one specialisation for its stages and its Jacobian alike, it
loads once the second process has cached it, instead of compiling it again).

A sweep's parent does all of it before its pool forks (:func:`prepare`), so that its workers load the
kernels instead of each compiling the same ones at the same time.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .. import fluids
from ..fluids.cache import needs_compile
from .explicit import integrate_cycle
from .kernel import rhs
from .stiff import integrate_cycle_stiff

#: the directory holding this ``expander_sim`` package
_PACKAGE_PARENT = str(Path(__file__).resolve().parents[2])

#: compile time of the right-hand side plus the explicit cycle kernel, in one process, on this project's
#: reference 2-core machine [s] (33 + 5 s, twenty-sixth session)
COMPILE_ESTIMATE_S = 40.0
#: this process's wait for the right-hand side after the property table and kernels, plus the stiff cycle
#: kernel's compile on it, same machine [s] (16 s measured)
STIFF_COMPILE_ESTIMATE_S = 20.0


class _Background:
    """The second process of :mod:`.precompile`: it prints each kernel's name once that kernel is cached."""

    def __init__(self, kernels: tuple[str, ...]):
        # ``-m`` puts the working directory first on the child's sys.path: run from the directory this
        # package was imported from, so that the child compiles this very copy (Numba keys its cache on the
        # source file's path). From a source checkout with expsim installed elsewhere, the child compiled
        # the checkout's copy, the caller still had nothing cached, and every sweep worker compiled the
        # explicit kernel again.
        self.proc = subprocess.Popen([sys.executable, "-m", "expander_sim.solver.precompile", *kernels],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, cwd=_PACKAGE_PARENT,
                                     env=_child_env())
        self.kernels = kernels
        self.done: set[str] = set()

    def wait_for(self, name: str) -> None:
        """Until kernel ``name`` is cached or the process has ended (then the caller compiles what is missing)."""
        while name in self.kernels and name not in self.done:
            line = self.proc.stdout.readline()
            if not line:
                self.proc.wait()
                self.done.add(name)  # ended (or failed): nothing more will come
                return
            self.done.add(line.strip())

    def wait(self) -> None:
        """Until the process has ended (any number of calls: its output pipe is read and closed once)."""
        if self.proc.stdout is not None and not self.proc.stdout.closed:
            self.proc.communicate()
        self.proc.wait()


def _child_env() -> dict:
    """This process's environment, its Numba cache directory made absolute (the child runs elsewhere)."""
    env = dict(os.environ)
    if env.get("NUMBA_CACHE_DIR"):
        env["NUMBA_CACHE_DIR"] = os.path.abspath(env["NUMBA_CACHE_DIR"])
    return env


_background: _Background | None = None


def _cold() -> bool:
    return needs_compile(integrate_cycle) or needs_compile(integrate_cycle_stiff)


def start_background_compile() -> None:
    """Start the second process if a cycle kernel is not cached and there is a second core."""
    global _background
    if _background is not None or not _cold() or (os.cpu_count() or 1) < 2:  # cheapest first: every run asks
        return
    kernels = tuple(k for k, d in (("rhs", rhs), ("explicit", integrate_cycle)) if needs_compile(d))
    if not kernels:
        return
    print(f"expsim: compiling the cycle kernels in the background (first run after install only, about "
          f"{COMPILE_ESTIMATE_S:.0f} s; cached afterwards)", file=sys.stderr, flush=True)
    _background = _Background(kernels)


def _compile_stiff_here() -> None:
    """This process's share while the second one compiles the right-hand side and the explicit kernel: the
    stiff kernel, loading the right-hand side the second one has cached."""
    if _background is None or not needs_compile(integrate_cycle_stiff):
        return
    from .precompile import compile_kernel

    with _notice("the stiff cycle kernel", STIFF_COMPILE_ESTIMATE_S):
        _background.wait_for("rhs")
        compile_kernel("stiff")


def _finish_background() -> None:
    global _background
    _compile_stiff_here()
    if _background is not None:
        if needs_compile(integrate_cycle):
            t0 = time.perf_counter()
            print("expsim: waiting for the background compile of the cycle kernel...", file=sys.stderr,
                  flush=True)
            _background.wait()
            print(f"expsim: cycle kernel ready after {time.perf_counter() - t0:.0f} s more", file=sys.stderr,
                  flush=True)
        else:
            _background.wait()
        _background = None


def prepare() -> None:
    """Have both cycle kernels compiled (cached) now: a sweep's parent calls it before its pool forks, so
    that its workers load them rather than compile them, each the same, at the same time."""
    if not _cold():
        return
    start_background_compile()
    if _background is not None:
        _finish_background()
        return
    from .precompile import compile_kernel  # one core: in turn, here

    for name, disp, what in (("explicit", integrate_cycle, "the cycle kernel"),
                             ("stiff", integrate_cycle_stiff, "the stiff cycle kernel")):
        if needs_compile(disp):
            with _notice(what, COMPILE_ESTIMATE_S):
                compile_kernel(name)


def load_cycle_kernels() -> None:
    """Both cycle kernels into this process's memory from the disk cache (after :func:`prepare`): a pool
    forked after it starts with them, instead of each worker loading the same two (0.2-0.4 s each) on
    its first point."""
    from .precompile import compile_kernel

    for name in ("explicit", "stiff"):
        compile_kernel(name)


@contextmanager
def _notice(what: str, estimate_s: float) -> Iterator[None]:
    print(f"expsim: compiling {what} (first run after install only, about {estimate_s:.0f} s; "
          f"cached afterwards)...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    yield
    print(f"expsim: compiled {what} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)


@contextmanager
def compile_notice(dispatcher, what: str) -> Iterator[None]:
    """Around a call of ``dispatcher``: finish a background compile first (this process's share of it
    included); then, if it still has to compile, a line before (what, how long it will take) and one
    after (how long it took)."""
    if _background is not None:
        _finish_background()
    if not needs_compile(dispatcher):
        yield
        return
    with _notice(what, COMPILE_ESTIMATE_S):
        yield


fluids.TABLE_BUILD_HOOKS.append(start_background_compile)
