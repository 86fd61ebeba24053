"""First run after an install: the background precompile compiles the signatures the integrators call
(else its work is wasted and the run compiles again), a sweep's workers compile nothing, and a cold run
says what it is doing."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest
from expander_sim.api import run_case
from expander_sim.solver.driver import SolverSettings
from expander_sim.solver.precompile import cycle_signature
from expander_sim.solver.stiff import integrate_cycle_stiff

_PISTON = dict(geometry="pdsim_piston", fluid="nitrogen", p_supply=501325.0, T_supply=298.15,
               p_exhaust=50132.5, rpm=3600.0, losses="none")


def test_precompile_signature_is_the_stiff_drivers_call():
    run_case(**_PISTON, settings=SolverSettings(method="stiff"))
    assert cycle_signature() in integrate_cycle_stiff.signatures


_STIFF_ON_CACHED_RHS = """
from numba.core import event
from expander_sim.solver.precompile import compile_kernel
from expander_sim.solver.kernel import rhs_part
compile_kernel("rhs")
print(len(rhs_part.signatures))
names = []
class Seen(event.Listener):
    def on_start(self, ev):
        f = getattr((ev.data or {}).get("dispatcher"), "py_func", None)
        if f is not None:
            names.append(f.__name__)
    def on_end(self, ev):
        pass
with event.install_listener("numba:compile", Seen()):
    compile_kernel("stiff")
print(" ".join(names))
"""


@pytest.mark.slow
@pytest.mark.coldstart
def test_stiff_kernel_compiles_no_right_hand_side_once_they_are_cached(tmp_path):
    # the precompiled signatures must be the ones the stiff kernel calls, else it compiles them again; and one:
    # a literal argument (kernel.rhs passing -1 or False) made Numba compile rhs_part twice, 30-47 s of a
    # fresh install's first run
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    p = subprocess.run([sys.executable, "-c", _STIFF_ON_CACHED_RHS], env=env, capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr
    n_specialisations, *compiled = p.stdout.split()
    assert n_specialisations == "1"
    assert "integrate_cycle_stiff" in compiled
    assert "rhs" not in compiled and "rhs_part" not in compiled, compiled


@pytest.mark.slow
@pytest.mark.coldstart
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the background compile needs a second core")
def test_cold_sweep_compiles_each_kernel_once_and_says_so(tmp_path):
    env = {**os.environ, "EXPSIM_CACHE": str(tmp_path / "tables"), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    p = subprocess.run([sys.executable, "-m", "expander_sim.cli", "sweep", "--geometry", "wankel", "--rpm",
                        "200,300", "--jobs", "2", "--quiet"], env=env, capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr
    err = p.stderr
    assert err.count("building the Water property table") == 1
    assert err.count("compiling the cycle kernels in the background") == 1 and "about" in err
    # the parent compiles the stiff kernel once before the pool forks; the workers compile nothing
    assert err.count("compiling the stiff cycle kernel") == 1
    assert "compiling the cycle kernel (" not in err
    assert len(p.stdout.strip().splitlines()) == 3  # header and both points


def test_finishing_a_background_compile_that_is_still_running_waits_once(monkeypatch, capsys):
    # a fresh install's sweep: the stiff kernel compiled here before the background's explicit kernel was cached,
    # so the parent waits for the background, then ends it: its output pipe must be read once, not twice
    # (the README's first command failed so: "I/O operation on closed file")
    from expander_sim.solver import first_run

    bg = first_run._Background.__new__(first_run._Background)
    bg.proc = subprocess.Popen([sys.executable, "-c", "print('rhs'); print('explicit')"], stdout=subprocess.PIPE,
                               stdin=subprocess.DEVNULL, text=True)
    bg.kernels, bg.done = ("rhs", "explicit"), set()
    monkeypatch.setattr(first_run, "_background", bg)
    monkeypatch.setattr(first_run, "_compile_stiff_here", lambda: None)
    monkeypatch.setattr(first_run, "needs_compile", lambda dispatcher: dispatcher is first_run.integrate_cycle)
    first_run._finish_background()
    assert first_run._background is None and bg.proc.returncode == 0
    assert "waiting for the background compile" in capsys.readouterr().err
    bg.wait()  # again: no error


def test_the_background_compile_imports_this_very_package(monkeypatch, tmp_path):
    # run from a directory holding another copy of the package (a source checkout, expsim installed elsewhere),
    # ``python -m`` imported that copy first: its kernels were cached under its own source paths (Numba keys
    # its cache on them), so the caller found nothing cached and every sweep worker compiled the explicit
    # kernel again
    import expander_sim
    from pathlib import Path

    from expander_sim.solver import first_run

    (tmp_path / "expander_sim").mkdir()
    (tmp_path / "expander_sim" / "__init__.py").write_text("")
    monkeypatch.chdir(tmp_path)
    popen = subprocess.Popen

    def report_the_import(argv, **kw):  # the background's start, with its argv swapped for a report of the import
        return popen([sys.executable, "-c", "import expander_sim; print(expander_sim.__file__)"], **kw)

    monkeypatch.setattr(first_run.subprocess, "Popen", report_the_import)
    bg = first_run._Background(("rhs",))
    out, _ = bg.proc.communicate(timeout=60)
    assert Path(out.strip()).resolve() == Path(expander_sim.__file__).resolve()
