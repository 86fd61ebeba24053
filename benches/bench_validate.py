"""Validation benchmark: the runs behind ``expsim validate`` (every point and its 95 % interval runs), with
the step and pressure-end runs warm-started from their point's base state (what validate does) and all
cold-started (as before), on the same executor.

Run: ``python benches/bench_validate.py [--jobs N] [--machine M] [--json]``. A benchmark, not a test: it
prints the wall and CPU seconds of each (CPU: this process and its workers), the number of runs, and how
far apart the two give the predictions (relative, the base runs are the same runs) and the interval bounds
(as a share of the cold-started half-width; tests/test_intervals_warm.py holds them to 2 %).
"""
from __future__ import annotations

import argparse
import json
import resource
import time


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # workers count once they have exited
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _timed(rows, specs, jobs, warm: bool):
    from expander_sim.executor import Executor
    from expander_sim.validation import intervals

    t0, c0 = time.perf_counter(), _cpu()
    with Executor(jobs=jobs) as ex:
        pred = intervals.run_predictions(rows, specs, executor=ex, warm=warm)
    return pred, time.perf_counter() - t0, _cpu() - c0


def _bounds(pred, rows) -> dict:
    from expander_sim.validation.calibrate import condition_key

    out = {}
    for r in rows:
        if r.get("covariance_only"):
            continue
        for q in ("torque", "mass_flow"):
            out[(condition_key(r), q)] = (pred.points[condition_key(r)].value(q), *pred.interval(q, r))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--machine", action="append")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    from expander_sim.validation import compare, intervals

    specs = compare.load_spec_cache()
    rows = intervals.with_joint_rows(compare.torque_rows(a.machine) + compare.mass_flow_rows(a.machine)
                                     + compare.dryness_rows(a.machine))
    n_runs = len(intervals.plan_tasks(rows, specs)[0])
    warm, w_wall, w_cpu = _timed(rows, specs, a.jobs, True)
    cold, c_wall, c_cpu = _timed(rows, specs, a.jobs, False)
    bw, bc = _bounds(warm, rows), _bounds(cold, rows)
    d_y, d_b = 0.0, 0.0
    for k, (y, lo, hi) in bc.items():
        yw, low, hiw = bw[k]
        if y is not None:
            d_y = max(d_y, abs(yw - y) / abs(y))
        if lo is not None and low is not None and hi > lo:
            d_b = max(d_b, abs(low - lo) / ((hi - lo) / 2), abs(hiw - hi) / ((hi - lo) / 2))
    out = {"runs": n_runs, "warm_wall_s": w_wall, "warm_cpu_s": w_cpu, "cold_wall_s": c_wall, "cold_cpu_s": c_cpu,
           "max_rel_diff_prediction": d_y, "max_bound_diff_of_half_width": d_b}
    if a.json:
        print(json.dumps(out))
        return
    print(f"{n_runs} runs; warm-started steps: {w_wall:.1f} s wall, {w_cpu:.1f} s CPU; all cold: "
          f"{c_wall:.1f} s wall, {c_cpu:.1f} s CPU; predictions differ by <= {d_y:.2g} (relative), interval bounds by <= "
          f"{100 * d_b:.2f} % of the half-width")


if __name__ == "__main__":
    main()
