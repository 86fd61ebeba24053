"""Where ``expsim validate``'s runs spend their cycles: every run behind the validation (base, parameter step,
supply-pressure end and gauge runs, as intervals.run_predictions plans them) in this process, grouped by run
kind, machine, fluid and the integrator the cycles needed, with the cycles per solve (mean, median, max),
right-hand sides per cycle and seconds, and the seconds of each run kind outside its cyclic solves
(assembly, result). In one process, so the seconds add up; on a loaded machine quote the cycles and the
right-hand sides rather than the seconds.

Run: ``python benches/profile_validate_runs.py [--machine M ...]``. A benchmark, not a test: it prints numbers.
"""
from __future__ import annotations

import argparse
import collections
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--machine", action="append", help="only this machine's rows (repeat; default all)")
    a = ap.parse_args()

    import expander_sim.api as api
    from expander_sim.validation import compare, intervals

    solves: list[dict] = []
    runs: list[dict] = []
    current: dict = {}
    solve_cycles = api.solve_cycles
    figures = compare._figures

    def timed_solve(*args, **kw):
        t = time.perf_counter()
        r = solve_cycles(*args, **kw)
        solves.append({**current, "cycles": r.cycles, "method": r.method, "rhs": r.n_rhs,
                       "s": time.perf_counter() - t})
        return r

    def timed_run(row, spec, catch, params=None, p_bar=None, start=None, keep_state=False):
        kind = "base" if start is None else "parameter step" if params else "pressure end/gauge"
        current.clear()
        current.update(kind=kind, machine=row["machine"], fluid=row["fluid"])
        n0, t = len(solves), time.perf_counter()
        out = figures(row, spec, catch, params, p_bar, start, keep_state=keep_state)
        runs.append({**current, "s": time.perf_counter() - t, "solve_s": sum(s["s"] for s in solves[n0:])})
        return out

    api.solve_cycles, compare._figures = timed_solve, timed_run
    specs = compare.load_spec_cache()
    rows = compare.torque_rows(a.machine) + compare.mass_flow_rows(a.machine) + compare.dryness_rows(a.machine)
    rows = intervals.with_joint_rows(rows)
    t0 = time.perf_counter()
    intervals.run_predictions(rows, specs, executor=None)
    total = time.perf_counter() - t0

    groups = collections.defaultdict(list)
    for s in solves:
        groups[(s["kind"], s["machine"], s["fluid"], s["method"])].append(s)
    print(f"{len(runs)} runs, {len(solves)} cyclic solves, {total:.1f} s in this process")
    print(f"{'run kind':<20}{'machine':<13}{'fluid':<10}{'method':<10}{'solves':>7}{'cycles mean':>12}"
          f"{'median':>7}{'max':>5}{'rhs/cycle':>10}{'s':>8}")
    for (kind, machine, fluid, method), ss in sorted(groups.items()):
        c = np.array([s["cycles"] for s in ss])
        print(f"{kind:<20}{machine:<13}{fluid:<10}{method:<10}{len(ss):>7}{c.mean():>12.2f}{np.median(c):>7g}"
              f"{c.max():>5d}{sum(s['rhs'] for s in ss) / c.sum():>10.0f}{sum(s['s'] for s in ss):>8.2f}")
    for kind in sorted({r["kind"] for r in runs}):
        rs = [r for r in runs if r["kind"] == kind]
        s_all, s_solve = sum(r["s"] for r in rs), sum(r["solve_s"] for r in rs)
        print(f"{kind}: {len(rs)} runs, {s_all:.2f} s, of which {s_all - s_solve:.2f} s outside the cyclic "
              f"solves ({1e3 * (s_all - s_solve) / len(rs):.1f} ms a run)")


if __name__ == "__main__":
    main()
