"""Solver benchmark: time per chamber-revolution, per converged case, and cold / warm ``expsim`` processes.

Run: ``python benches/bench_solver.py [--repeats 5] [--json]``. A benchmark, not a test: it prints numbers.
A chamber-revolution is one chamber integrated over one shaft revolution (the Wankel's cycle is three
chambers over three revolutions: nine chamber-revolutions).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

CASES = [
    {"geometry": "uniflow", "fluid": "steam", "p_supply": 10e5, "rpm": 600.0, "inlet": "solenoid"},
    {"geometry": "uniflow", "fluid": "nitrogen", "p_supply": 10e5, "rpm": 300.0, "inlet": "solenoid"},
    {"geometry": "counterflow", "fluid": "steam", "p_supply": 10e5, "rpm": 300.0},
    {"geometry": "wankel", "fluid": "steam", "p_supply": 10e5, "rpm": 600.0, "inlet": "port"},
    {"geometry": "wankel", "fluid": "nitrogen", "p_supply": 10e5, "rpm": 1500.0, "inlet": "port"},
    {"geometry": "pdsim_piston", "fluid": "nitrogen", "p_supply": 501325.0, "T_supply": 298.15,
     "p_exhaust": 50132.5, "rpm": 377 * 60 / (2 * math.pi), "losses": "none"},
]


def bench_cases(repeats: int) -> list[dict]:
    from expander_sim.api import run_case

    rows = []
    for case in CASES:
        try:
            run_case(**case)  # compile and build tables outside the timing
        except Exception as e:  # noqa: BLE001 - report and go on with the other cases
            rows.append({**case, "error": str(e)})
            continue
        times, cpu, res = [], [], None
        cycles = [0]
        turned = [0.0, 0.0, 0]  # shaft revolutions integrated: all solves, the last solve; its last cycle number

        def count(cycle: int, figs: dict) -> None:
            # a symmetric machine's windows are 1/n of a cycle each (solver/symmetry.py)
            cycles[0] += 1
            rev = figs["span_rad"] / (2.0 * math.pi)
            if cycle < turned[2]:  # the numbering starts again: a new solve (wall balance fallback)
                turned[1] = 0.0
            turned[0] += rev
            turned[1] += rev
            turned[2] = cycle

        for _ in range(repeats):
            cycles[0] = 0
            turned[:] = [0.0, 0.0, 0]
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_case(**case, progress=count)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        t = statistics.median(times)
        c = statistics.median(cpu)
        # every revolution integrated (the wall heat balance is closed between the cycles of one solve, or, as
        # a fallback, over several solves, of which res.n_rhs counts the last only; the solver calls
        # ``progress`` once per integrated cycle or window of every solve, with the angle it covered)
        revs = turned[0]
        revs_last = turned[1]
        # CPU time is the figure to compare on a shared machine (wall time counts the other processes)
        rows.append({**case, "case_s": t, "case_cpu_s": c, "cycles": cycles[0], "wall_solves": res.wall_balance_solves,
                     "ms_per_chamber_rev": 1e3 * t / (revs * res.n_chambers),
                     "cpu_ms_per_chamber_rev": 1e3 * c / (revs * res.n_chambers),
                     "rhs_per_chamber_rev": res.n_rhs / (revs_last * res.n_chambers),
                     "torque_Nm": res.torque_indicated_Nm, "converged": res.converged})
    return rows


def bench_cli() -> dict:
    cmd = [sys.executable, "-m", "expander_sim.cli", "run", "--json"]
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as nb:
        env = {**os.environ, "EXPSIM_CACHE": cache, "NUMBA_CACHE_DIR": nb}
        out = {}
        for label in ("cold", "warm", "warm2"):
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            out[label + "_s"] = time.perf_counter() - t0
    out["warm_s"] = min(out.pop("warm_s"), out.pop("warm2_s"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-cli", action="store_true")
    a = ap.parse_args()
    rows = bench_cases(a.repeats)
    cli = {} if a.no_cli else bench_cli()
    print(f"{'case':<44} {'s/case':>8} {'cycles':>6} {'ms/ch-rev':>9} {'cpu ms':>7} {'rhs/ch-rev':>10}")
    for r in rows:
        name = f"{r['geometry']} {r.get('inlet', '')} {r['fluid']} {r['rpm']:.0f} rpm"
        if "error" in r:
            print(f"{name:<44} error: {r['error']}")
            continue
        print(f"{name:<44} {r['case_s']:8.3f} {r['cycles']:6d} {r['ms_per_chamber_rev']:9.3f} "
              f"{r['cpu_ms_per_chamber_rev']:7.3f} {r['rhs_per_chamber_rev']:10.0f}")
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if cli:
        print(f"expsim run (default case) process wall time: cold {cli['cold_s']:.2f} s, warm {cli['warm_s']:.2f} s")
    if a.json:
        print(json.dumps({"cases": rows, "cli": cli}))


if __name__ == "__main__":
    main()
