"""One executor layer for every multi-point job: in-process, a local process pool, or a dask cluster.

``Executor(jobs=N)`` runs a picklable function over a list of arguments on N worker processes (default:
every core this process may use); ``Executor(scheduler="tcp://host:8786")`` sends the same calls to a
``dask.distributed`` scheduler (optional extra: ``pip install 'expander_sim[cluster]'``). Workers live for
the executor's lifetime, so each one loads the property tables (disk cache) and the compiled kernels
(``NUMBA_CACHE_DIR``) once and reuses them for every later point. A local pool gets them before it forks:
the cycle kernels always, the property tables of the ``fluids`` it is told about (on a first run after
install each worker would otherwise build the same table from CoolProp at the same time).

Results are returned in the order of the arguments whatever the executor, job count or completion order;
the computation itself is the same code on the same inputs, so results are identical bit for bit.

A cluster for ``--scheduler``: on one machine ``dask scheduler`` (it prints its address, tcp://host:8786),
on every machine ``dask worker tcp://host:8786 --nworkers N --nthreads 1 --preload expander_sim.dask_worker``
in an environment where this same expander_sim is installed (calls are sent by reference to its functions,
not as code; the preload, :mod:`expander_sim.dask_worker`, loads the kernels as a worker starts).
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import re
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterator, Sequence

from .errors import InputError

# how long to wait for a dask scheduler to answer before the address is reported as wrong
CONNECT_TIMEOUT_S = 10.0


def available_cores() -> int:
    """Cores this process may run on (the affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


MAX_JOBS_PER_CORE = 32  # more workers than this per core is a typo: a local pool forks them all at once


def check_jobs(jobs: int | None, field: str = "jobs") -> int:
    """``None`` -> all cores; otherwise an integer >= 1 (``field`` names the flag in the error)."""
    if jobs is None:
        return available_cores()
    most = MAX_JOBS_PER_CORE * available_cores()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= most:
        raise InputError(field, jobs, f"an integer in [1, {most}] ({MAX_JOBS_PER_CORE} per core; default: all cores)")
    return jobs


_SCHEDULER = re.compile(r"^(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_scheduler(address: str) -> str:
    """A dask scheduler address as ``[tcp://]host:port`` (also tls, ws, wss, ucx), else an InputError: a typo
    fails here in one line, before any point, instead of inside dask."""
    m = _SCHEDULER.match(str(address).strip())
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise InputError("scheduler", address, "a dask scheduler address [tcp://]host:port, e.g. tcp://host:8786")
    return str(address).strip()


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``--jobs`` and ``--scheduler``, the same on every multi-point command."""
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run the points on a dask.distributed cluster, e.g. tcp://host:8786 "
                   "(pip install 'expander_sim[cluster]')")


class _Raised:
    """An exception carried back from a worker by value: one whose constructor takes other arguments than
    ``args`` (a library's) cannot be unpickled as such (expsim's own InputError pickles itself)."""

    def __init__(self, exc: BaseException):
        self.cls = type(exc)
        self.args = exc.args
        self.state = dict(getattr(exc, "__dict__", {}))

    def rebuild(self) -> BaseException:
        exc = self.cls.__new__(self.cls)
        exc.args = self.args
        exc.__dict__.update(self.state)
        return exc


def _call(fn: Callable, arg: Any) -> Any:
    """Worker side of every call: exceptions come back as values and are raised again in the caller."""
    try:
        return fn(arg)
    except Exception as e:  # noqa: BLE001 - re-raised unchanged by the caller
        return _Raised(e)


def _call_chunk(fn: Callable, args: list) -> list:
    """Worker side of a dask task: a run of consecutive calls (see :func:`dask_chunk`)."""
    return [_call(fn, a) for a in args]


#: the most calls one dask task carries. A task costs the scheduler, its worker and the caller ~1-2 ms of
#: CPU each way (measured: 400 tasks of 45 ms on a LocalCluster of two took 2-3 s longer than the same
#: points on two forked workers, the cluster's processes sharing the cores with the workers). A task's results
#: come back together: a sweep stopped part-way runs again, on resume, the points of the tasks it had in flight.
#: Sizing tasks by the time their calls take instead (submitted as results come in) was tried: the caller's
#: submissions during the sweep cost the workers' cores more than they saved (200 points, two pairs: 7.6, 6.4 s
#: against 7.1, 5.2 s)
DASK_CHUNK_MAX = 8
#: tasks per worker the chunks leave at least, so that the last ones still balance the workers' loads
DASK_TASKS_PER_WORKER = 16


def dask_chunk(n_calls: int, n_workers: int) -> int:
    """Calls per dask task: one while there are few calls per worker (calibration's evaluations, a short
    sweep) or no worker has joined yet (how many will is unknown), up to :data:`DASK_CHUNK_MAX` for a long
    sweep."""
    if n_workers < 1:
        return 1
    per = n_calls // (n_workers * DASK_TASKS_PER_WORKER)
    return max(1, min(DASK_CHUNK_MAX, per))


def _worker_init() -> None:
    """Pool initializer. Ctrl-C reaches the whole process group: only the caller acts on it (it stops the
    pool), so a worker ignores it. A worker must not outlive a caller killed with SIGKILL (Linux prctl)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _start_context():
    # fork (Linux): a worker starts with the caller's modules already imported (0.4 s saved per worker)
    # and its cycle kernels loaded (first_run.load_cycle_kernels); a spawned one loads them from the Numba
    # disk cache on its first call. Elsewhere fork is unsafe (macOS system libraries) or absent: spawn.
    return multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")


class Executor:
    """Run ``fn(arg)`` for many arguments: serially, on a process pool, or on a dask cluster.

    Use as a context manager; one executor can serve many :meth:`map` calls (calibration's objective
    evaluations), with the same warm workers.
    """

    def __init__(self, jobs: int | None = None, scheduler: str | None = None, fluids: Sequence[str] = ()):
        if scheduler is not None and jobs is not None:
            raise InputError("jobs", jobs, "no --jobs with --scheduler (the cluster's workers are the jobs)")
        self.scheduler = None if scheduler is None else check_scheduler(scheduler)
        self.jobs = check_jobs(jobs)
        self._pool: ProcessPoolExecutor | None = None
        self._client = None
        self._fluids = tuple(sorted(set(fluids)))

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(abort=exc_type is not None)

    @property
    def kind(self) -> str:
        return "dask" if self.scheduler else ("serial" if self.jobs == 1 else "processes")

    def close(self, abort: bool = False) -> None:
        """Stop the workers; ``abort`` (an interrupt or an error): at once, without finishing running points."""
        if self._pool is not None:
            if abort:
                # ProcessPoolExecutor has no public way to stop a running call: end its processes
                for proc in list(getattr(self._pool, "_processes", {}).values()):
                    proc.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def imap(self, fn: Callable, args: Sequence, on_done: Callable[[int, Any], None] | None = None) -> Iterator:
        """Yield ``fn(a)`` for each ``a`` of ``args`` in order; ``on_done(i, result)`` is called as each one
        finishes (completion order), so a caller can store it before earlier ones are done. An exception of
        ``fn`` is raised, at its position in the order, after the calls before it have been yielded."""
        args = list(args)
        if not args:
            return
        if self.kind == "serial" or (len(args) == 1 and not self.scheduler):  # no pool for one point
            for i, a in enumerate(args):
                r = _call(fn, a)
                if on_done is not None and not isinstance(r, _Raised):
                    on_done(i, r)
                yield _unwrap(r)
            return
        done: dict[int, Any] = {}
        nxt = 0
        for i, r in self._completed(fn, args):
            if on_done is not None and not isinstance(r, _Raised):
                on_done(i, r)
            done[i] = r
            while nxt in done:
                yield _unwrap(done.pop(nxt))
                nxt += 1

    def map(self, fn: Callable, args: Sequence, on_done: Callable[[int, Any], None] | None = None) -> list:
        """:meth:`imap` as a list."""
        return list(self.imap(fn, args, on_done))

    def _completed(self, fn: Callable, args: list) -> Iterator[tuple[int, Any]]:
        if self.scheduler:
            yield from self._dask_completed(fn, args)
            return
        if self._pool is None:
            from .solver.first_run import load_cycle_kernels, prepare, start_background_compile

            if self._fluids:
                from .fluids import get_fluid

                start_background_compile()  # a first run: the tables below build while the kernels compile
                for name in self._fluids:  # the property tables built or loaded once, here
                    get_fluid(name)
            prepare()  # the cycle kernels compiled once, here, not by every worker at the same time
            ctx = _start_context()
            if ctx.get_start_method() == "fork":
                load_cycle_kernels()  # and loaded once, here: the forked workers start with them
            # a forking pool starts all its workers at once: no more of them than there are points to run
            self._pool = ProcessPoolExecutor(max_workers=max(1, min(self.jobs, len(args))), mp_context=ctx,
                                             initializer=_worker_init)
        futs: dict[Future, int] = {self._pool.submit(_call, fn, a): i for i, a in enumerate(args)}
        try:
            pending = set(futs)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in sorted(finished, key=futs.__getitem__):
                    yield futs[f], f.result()
        finally:
            for f in futs:
                f.cancel()

    def _dask_completed(self, fn: Callable, args: list) -> Iterator[tuple[int, Any]]:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise InputError("scheduler", self.scheduler, "dask.distributed installed: "
                             "pip install 'expander_sim[cluster]'") from None
        if self._client is None:
            self._client = _connect(Client, self.scheduler)
        try:
            n_workers = sum(self._client.nthreads().values())
        except Exception:  # noqa: BLE001 - the answer only sizes the tasks
            n_workers = 0
        if n_workers == 0:  # the points would wait, silently, until a worker joins
            sys.stderr.write(f"expsim: the dask scheduler at {self.scheduler} has no workers yet: waiting for one "
                             f"(start them with `dask worker {self.scheduler} --nthreads 1 --preload "
                             f"expander_sim.dask_worker`)\n")
            sys.stderr.flush()
        k = dask_chunk(len(args), n_workers)
        starts = list(range(0, len(args), k))
        # pure=False: every point is computed, never deduplicated by dask's own task keys
        futs = self._client.map(_call_chunk, [fn] * len(starts), [args[s:s + k] for s in starts], pure=False)
        index = {f.key: s for f, s in zip(futs, starts)}
        try:
            for f, rs in as_completed(futs, with_results=True):
                for j, r in enumerate(rs):
                    yield index[f.key] + j, r
        finally:
            self._client.cancel(futs)


def _connect(Client, address: str):
    """A dask Client on ``address``, or an InputError naming it. The connection is made on a daemon thread
    and waited for a little longer than its own timeout: a server that accepts the connection but never
    answers dask's handshake (another service on that port) would otherwise hold the command forever."""
    import threading

    out: dict = {}

    def go() -> None:
        try:
            out["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except Exception as e:  # noqa: BLE001 - every way of not connecting is the address's to report
            out["error"] = e

    t = threading.Thread(target=go, daemon=True, name="expsim-dask-connect")
    t.start()
    t.join(CONNECT_TIMEOUT_S + 5.0)
    if "client" in out:
        return out["client"]
    e = out.get("error")
    why = (f"no dask scheduler answered within {CONNECT_TIMEOUT_S + 5.0:.0f} s" if e is None
           else str(e).splitlines()[0] if str(e) else type(e).__name__)
    if address.startswith(("tls://", "wss://")):
        why += "; tls and wss need a dask security configuration (certificates) in the dask config"
    raise InputError("scheduler", address, f"the address of a running dask scheduler ({why})")


def _unwrap(r: Any) -> Any:
    if isinstance(r, _Raised):
        raise r.rebuild()
    return r
