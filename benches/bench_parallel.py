"""Parallel benchmark: one sweep run by ``expsim sweep`` with ``--jobs 1``, ``--jobs N`` and through a dask
``LocalCluster`` of N worker processes (``--scheduler``), each as a fresh ``expsim`` process timed from
outside (start-up, kernel loading from the disk cache and all).

Run: ``python benches/bench_parallel.py [--jobs N] [--repeats R] [--json]``. A benchmark, not a test: it
prints numbers. With ``--json`` the last stdout line is one JSON object: ``points``, ``jobs1_s``,
``jobsN_s``, ``jobs``, ``dask_s`` (its workers cold: the first sweep sent to a new cluster), ``dask_preload_s``
(the same on a cluster whose workers were started with ``--preload expander_sim.dask_worker``, as a standing
cluster's are after its first sweep) and ``identical`` (true when every table holds the same rows, every column
but the per-point wall time compared as written); the runs are repeated ``--repeats R`` times in turn (jobs 1,
jobs N, dask, jobs 1, ...; default 3) and the times are the medians, their ranges printed (a shared virtual
machine's speed drifts by tens of per cent within minutes: one run of each can mislead).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# a speed-pressure map of the Wankel on steam, 4 pressures x 100 speeds: 400 points of ~35-100 ms each, 15-25 s
# on one core. The map's work must dwarf the fixed ~1 s of a process start (imports, Numba's start-up, the
# kernels from the disk cache: the cold-start work, not the executor's), or the benchmark measures that start:
# the 40-point low-speed map this used to run (2 pressures x 20 speeds, 100:575:25) took 0.5-3 s a point when
# it was chosen and takes ~45 ms now, 2.9 s in all on one core, 1 s of it the start (--jobs 2: 1.3x)
DEFAULT_P = ["6bar", "8bar", "10bar", "12bar"]
DEFAULT_RPM = "100:1090:10"


def _env() -> dict:
    env = dict(os.environ)
    root = str(HERE.parent)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


CPU: dict[str, float] = {}  # CPU seconds of each run's own process tree (not the dask workers')


def run_sweep(args: list[str], out: Path, extra: list[str]) -> float:
    """Wall time of one ``expsim sweep`` process writing ``out`` (removed first: no resume)."""
    out.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "expander_sim.cli", "sweep", *args, "--out", str(out), "--quiet", *extra]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU[out.stem] = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"bench_parallel: {' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return dt


def table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(f)]


def main() -> int:
    os.environ.update(_env())  # the dask workers inherit it: they import this checkout's expander_sim
    sys.path.insert(0, str(HERE.parent))
    from expander_sim.executor import available_cores

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=available_cores(), help="N (default: all cores)")
    ap.add_argument("--geometry", default="wankel")
    ap.add_argument("--fluid", default="steam")
    ap.add_argument("--p", action="append", help=f"supply pressures (default {' '.join(DEFAULT_P)})")
    ap.add_argument("--rpm", default=DEFAULT_RPM, help=f"speeds (default {DEFAULT_RPM})")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of the runs, in turn (medians; default 3)")
    ap.add_argument("--json", action="store_true", help="last line: one JSON object")
    a = ap.parse_args()
    if a.repeats < 1:
        ap.error(f"--repeats: {a.repeats} is not allowed: an integer >= 1")
    sweep_args = ["--geometry", a.geometry, "--fluid", a.fluid, "--rpm", a.rpm]
    for p in a.p or DEFAULT_P:
        sweep_args += ["--p", p]
    times: dict[str, list[float]] = {"jobs1": [], "jobsN": [], "dask": [], "dask_preload": []}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        from distributed import LocalCluster

        for _ in range(a.repeats):
            times["jobs1"].append(run_sweep(sweep_args, d / "jobs1.csv", ["--jobs", "1"]))
            times["jobsN"].append(run_sweep(sweep_args, d / "jobsN.csv", ["--jobs", str(a.jobs)]))
            # a new cluster each time, started outside the timing: its workers cold (a user's first sweep on
            # a new cluster), or loaded at their start by the preload
            for key, kw in (("dask", {}), ("dask_preload", {"preload": ["expander_sim.dask_worker"]})):
                with LocalCluster(n_workers=a.jobs, threads_per_worker=1, processes=True,
                                  dashboard_address=None, **kw) as cluster:
                    times[key].append(run_sweep(sweep_args, d / f"{key}.csv",
                                                ["--scheduler", cluster.scheduler_address]))
            rows += [table(d / f"{k}.csv") for k in times]
    load = os.getloadavg()[0]
    t1, tn, td, tp = (statistics.median(times[k]) for k in ("jobs1", "jobsN", "dask", "dask_preload"))
    out = {"points": len(rows[0]), "jobs1_s": round(t1, 3), "jobsN_s": round(tn, 3), "jobs": a.jobs,
           "dask_s": round(td, 3), "dask_preload_s": round(tp, 3), "identical": all(r == rows[0] for r in rows)}
    print(f"{out['points']} points ({a.geometry}, {a.fluid}, p {' '.join(a.p or DEFAULT_P)}, rpm {a.rpm}); "
          f"expsim sweep wall time: --jobs 1 {t1:.2f} s, --jobs {a.jobs} {tn:.2f} s ({t1 / tn:.2f}x), "
          f"dask LocalCluster of {a.jobs} {td:.2f} s ({t1 / td:.2f}x), preloaded workers {tp:.2f} s ({t1 / tp:.2f}x); "
          f"identical rows: {out['identical']}")
    if a.repeats > 1:
        print("medians of " + str(a.repeats) + " rounds; ranges: " + ", ".join(
            f"{k} {min(v):.2f}-{max(v):.2f} s" for k, v in times.items()))
    # a shared machine gives fewer cores than it has: the CPU seconds show the work was not duplicated
    print(f"CPU s of the expsim process trees: --jobs 1 {CPU['jobs1']:.1f}, --jobs {a.jobs} {CPU['jobsN']:.1f}; "
          f"load average {load:.2f} on {os.cpu_count()} cores at the end")
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
