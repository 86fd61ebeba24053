"""Wall-balance benchmark: cycles and CPU time of steam runs whose wall temperature is solved.

Run: ``python benches/bench_wall_balance.py [--jobs N] [--json]``. A benchmark, not a test: it prints numbers.
Three sets of wall-solved steam runs: the 10 bar steam points of the validation (``validation``), the headline
sweep's speeds (``headline``), and a grid of the three machines and the Wankel's solenoid inlet at 5-15 bar
(``grid``). Every cycle integrated is counted (the wall balance is closed between the cycles of one solve, or as
a fallback over several solves: ``progress`` is called once per cycle of each), and each run's CPU time is its
own process's. With ``--json`` the last stdout line is one JSON object: per set ``runs``, ``cycles``,
``cpu_s``, ``converged`` (all of them), and ``cases`` (label, cycles, T_wall_K, torque_indicated_Nm, cpu_s).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
HEADLINE_RPM = (200, 300, 500, 700, 900, 1100, 1300, 1500, 1700, 2000)  # expsim sweep's default speeds


def cases() -> dict[str, list[tuple[str, dict]]]:
    from expander_sim.validation import data
    from expander_sim.validation.compare import series_conditions

    rows = [r for r in data.load_torque(status="measured") if r["p_supply_bar"] == 10.0 and r["fluid"] == "steam"]
    grid = []
    for p in (5, 7, 12, 15):
        for rpm in (250, 450, 800):
            for g in ("uniflow", "counterflow"):
                grid.append((f"{g}/{p}bar/{rpm}", dict(geometry=g, fluid="steam", p_supply=p * 1e5, rpm=float(rpm))))
        for rpm in (150, 600, 1200, 2500):
            for inlet in ("port", "solenoid"):
                grid.append((f"wankel-{inlet}/{p}bar/{rpm}",
                             dict(geometry="wankel", inlet=inlet, fluid="steam", p_supply=p * 1e5, rpm=float(rpm))))
    return {
        "validation": [(f"{r['machine']}-{r['inlet']}/{r['rpm']:g}",
                        {**series_conditions(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]),
                         "rpm": float(r["rpm"]), "calibrated": True}) for r in rows],
        "headline": [(f"wankel/{rpm}", dict(geometry="wankel", fluid="steam", p_supply=10e5, rpm=float(rpm)))
                     for rpm in HEADLINE_RPM],
        "grid": grid,
    }


def one(task: tuple[str, dict]) -> dict:
    from expander_sim.api import run_case

    label, kw = task
    count = [0.0]

    def progress(_cycle: int, figs: dict) -> None:
        # cycles integrated: a symmetric machine's window is 1/n of one (solver/symmetry.py)
        count[0] += figs["span_rad"] / figs["cycle_rad"]

    c0 = time.process_time()
    res = run_case(progress=progress, **kw)
    return {"label": label, "cycles": count[0], "T_wall_K": res.T_wall_K, "torque_indicated_Nm": res.torque_indicated_Nm,
            "converged": res.converged, "cpu_s": time.process_time() - c0}


def main() -> int:
    sys.path.insert(0, os.path.dirname(HERE))
    from expander_sim.executor import Executor, available_cores

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=available_cores())
    ap.add_argument("--json", action="store_true", help="last line: one JSON object")
    a = ap.parse_args()
    sets = cases()
    out = {}
    with Executor(jobs=a.jobs, fluids=["steam"]) as ex:
        for name, tasks in sets.items():
            res = ex.map(one, tasks)
            out[name] = {"runs": len(res), "cycles": sum(r["cycles"] for r in res),
                         "cpu_s": round(sum(r["cpu_s"] for r in res), 3), "converged": all(r["converged"] for r in res),
                         "cases": res}
            print(f"{name:10s} {len(res):3d} runs  {out[name]['cycles']:4d} cycles  {out[name]['cpu_s']:7.2f} CPU s  "
                  f"all converged: {out[name]['converged']}")
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
