"""Where a solve's time goes, per bench_solver case: integrator calls by method, steps, rejected steps,
right-hand sides, and the unit costs of a full right-hand side, a one-chamber partial one (a Jacobian column)
and an LU factorisation, timed at states met in the run.

Run: ``python benches/profile_solver.py [--repeats 3]``. A benchmark, not a test: it prints numbers.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def _unit_costs(tab, mach, y) -> dict:
    """Unit costs [us] inside compiled code (a call from Python costs more than a right-hand side)."""
    from expander_sim.solver.state import N_COL, n_controlled

    n, k = mach.V.shape[0], mach.CA.shape[0]
    reps = 4000
    thetas = np.linspace(0.0, mach.cycle, reps, endpoint=False)
    m = n_controlled(n)
    A = np.random.default_rng(0).random((m, m)) + m * np.eye(m)
    _time_units(tab, mach, y, thetas[:4], A, N_COL)  # compile outside the timing
    t_rhs, t_part, t_lu = _time_units(tab, mach, y, thetas, A, N_COL)
    return {"rhs_us": 1e6 * t_rhs / reps, "part_us": 1e6 * t_part / reps, "lu_us": 1e6 * t_lu / reps, "n_ctrl": m}


def _time_units(tab, mach, y, thetas, A, n_col):
    from expander_sim.solver.kernel import new_node_cache, rhs, rhs_part
    from expander_sim.solver.stiff import _lu_factor
    from numba import njit, objmode

    @njit
    def run(tab, mach, y, thetas, A):
        n, k = mach.V.shape[0], mach.CA.shape[0]
        st, fl, nodes = np.empty((n, n_col)), np.empty(k), new_node_cache(mach)
        f = np.empty(y.shape[0])
        yt = y.copy()
        yt[0] *= 1.0 + 1e-7
        B = A.copy()
        piv = np.zeros(A.shape[0], dtype=np.int64)
        with objmode(t0="f8"):
            t0 = time.perf_counter()
        for th in thetas:
            rhs(tab, mach, th, y, f, st, fl, nodes)
        with objmode(t1="f8"):
            t1 = time.perf_counter()
        for th in thetas:
            rhs_part(tab, mach, th, yt, f, st, fl, nodes, 0, False)
        with objmode(t2="f8"):
            t2 = time.perf_counter()
        for _ in range(thetas.shape[0]):
            B[:, :] = A
            _lu_factor(B, piv)
        with objmode(t3="f8"):
            t3 = time.perf_counter()
        return t1 - t0, t2 - t1, t3 - t2
    return run(tab, mach, y, thetas, A)


def profile_case(case: dict, repeats: int) -> dict:
    from expander_sim.api import run_case
    from expander_sim.solver import driver

    calls: list[tuple] = []
    orig = {"explicit": driver.integrate_cycle, "stiff": driver.integrate_cycle_stiff}
    seen = {}

    def wrap(name):
        fn = orig[name]

        def timed(*args):
            t0 = time.perf_counter()
            out = fn(*args)
            calls.append((name, time.perf_counter() - t0, out[2], out[3], out[4], out[5]))
            seen["tab"], seen["mach"], seen["y"] = args[0], args[1], out[0].copy()
            return out
        timed.overloads = fn.overloads  # the driver's first-run notice asks the dispatcher
        return timed

    run_case(**case)
    driver.integrate_cycle, driver.integrate_cycle_stiff = wrap("explicit"), wrap("stiff")
    try:
        tot = []
        for _ in range(repeats):
            calls.clear()
            t0 = time.perf_counter()
            res = run_case(**case)
            tot.append((time.perf_counter() - t0, list(calls)))
    finally:
        driver.integrate_cycle, driver.integrate_cycle_stiff = orig["explicit"], orig["stiff"]
    t_case, calls = sorted(tot, key=lambda r: r[0])[len(tot) // 2]
    row = {"case_ms": 1e3 * t_case, "torque_Nm": res.torque_indicated_Nm, "converged": res.converged}
    for name in ("explicit", "stiff"):
        c = [x for x in calls if x[0] == name]
        row[name] = {"calls": len(c), "aborted": sum(x[5] == 3 for x in c), "ms": 1e3 * sum(x[1] for x in c),
                     "steps": sum(x[2] for x in c), "rejected": sum(x[3] for x in c), "rhs": sum(x[4] for x in c)}
    row["units"] = _unit_costs(seen["tab"], seen["mach"], seen["y"])
    row["n_chambers"] = res.n_chambers
    row["revs"] = len(calls) and sum(1 for x in calls if x[5] != 3) * res.cycle_deg / 360.0
    return row


def main() -> None:
    from bench_solver import CASES

    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    for case in CASES:
        r = profile_case(case, a.repeats)
        u = r["units"]
        name = f"{case['geometry']} {case.get('inlet', '')} {case['fluid']} {case['rpm']:.0f} rpm"
        print(f"{name}: {r['case_ms']:.1f} ms/case, {r['revs'] * r['n_chambers']:.0f} chamber-revs, "
              f"torque {r['torque_Nm']:.6g} Nm, converged {r['converged']}")
        for m in ("explicit", "stiff"):
            s = r[m]
            if s["calls"]:
                print(f"  {m:8s} calls {s['calls']:3d} (aborted {s['aborted']}) {s['ms']:7.1f} ms, steps {s['steps']:6d}, "
                      f"rejected {s['rejected']:5d}, rhs {s['rhs']:7d}")
        print(f"  units: rhs {u['rhs_us']:.2f} us, one-chamber rhs {u['part_us']:.2f} us, "
              f"LU({u['n_ctrl']}) {u['lu_us']:.2f} us")


if __name__ == "__main__":
    main()
