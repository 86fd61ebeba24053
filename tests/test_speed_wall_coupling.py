"""The speed-ups of issue 12 keep the answers: the stiff Jacobian's one-chamber columns equal full
right-hand sides bit for bit, and the wall balance closed between cycles reports a wall that satisfies
Eq. (1) on the reported cycle's own figures."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from expander_sim.losses import wall_balance as wb


def _film_machine(r_settled, stored_W, seen):
    """A fake cycle map: the first cycle after a wall-temperature change passes ``stored_W`` (T_new -
    T_old) [W] of latent heat through the wall on top of its settled residual (the film left from the old
    wall condensing or evaporating) and reports ``seen`` times that as its film storage; every later
    cycle is periodic. ``mass_balance_rel`` is off on the first cycle, as a real one's is."""
    state = {"T_run": None}

    def cycle_at(T):
        first = state["T_run"] is not None and T != state["T_run"]
        extra = stored_W * (T - state["T_run"]) if first else 0.0
        state["T_run"] = T
        return SimpleNamespace(q=r_settled(T) + extra, storage=seen * extra,
                               mass_balance_rel=5e-3 if first else 1e-7, change=1e-6)

    return cycle_at


def _drive(coupled, cycle_at, max_cycles=40):
    """What solve_cycles does with its on_cycle: a cycle at the wall's temperature, the wall's answer
    applied to the next; converged on an accepted cycle settled at an unchanged temperature."""
    T = coupled.T_cycle
    prev_same = False
    for n in range(1, max_cycles + 1):
        T_next, ok = coupled(cycle_at(T))
        if T_next is None and ok and prev_same:
            return T, n
        prev_same = T_next is None
        T = T if T_next is None else T_next
    raise AssertionError("no convergence")


def _knee(T):
    # steep where the wall condenses, flat above: r = 40 - 3 (T - 415) - 0.02 (T - 415)^2 [W] up to 425 K
    # (8 W there), then falling at 0.5 W/K: the root is 441 K
    return (40.0 - 3.0 * (T - 415.0) - 0.02 * (T - 415.0) ** 2) if T < 425.0 else 8.0 - 0.5 * (T - 425.0)


@pytest.mark.parametrize("stored", [0.0, -1.3, -4.0, 2.0])
@pytest.mark.parametrize("seen", [1.0, 0.5, 0.0])
def test_cycle_wall_balance_closes_on_a_film_lagged_knee(stored, seen):
    # whether the film storage is priced fully (seen 1), half (the gas carries the rest) or not at all: the
    # balance closes on a periodic cycle, at the knee's root, in a bounded number of cycles (poor
    # estimates are found out and each step then waits for its second cycle)
    cycle_at = _film_machine(_knee, stored, seen)
    coupled = wb.CycleWallBalance(lambda c, T: (c.q, 0.0, None), lambda T: 0.0, T_guess=415.0, T_lo=253.0,
                                  T_hi=493.0, storage_W=lambda c: c.storage, tol_W=0.05, rel_tol=0.0)
    T, cycles = _drive(coupled, cycle_at)
    assert abs(_knee(T)) <= 0.05 and T == pytest.approx(441.0, abs=0.1)
    sol = coupled.balance(None)
    assert sol is not None and sol.T_wall_K == T and abs(sol.residual_W) <= 0.05
    assert cycles <= (9 if seen == 1.0 or stored == 0.0 else 18)


def test_film_storage_is_one_cycle_per_step():
    # priced exactly, a step's first cycle tells its settled residual: the same steps as with no lag at all
    counts = []
    for stored in (0.0, -4.0):
        coupled = wb.CycleWallBalance(lambda c, T: (c.q, 0.0, None), lambda T: 0.0, T_guess=415.0, T_lo=253.0,
                                      T_hi=493.0, storage_W=lambda c: c.storage, tol_W=0.05, rel_tol=0.0)
        counts.append(_drive(coupled, _film_machine(_knee, stored, 1.0))[1])
    assert counts[0] == counts[1]


def test_cycle_wall_balance_reports_nothing_unclosed():
    # a cycle that does not close the balance: a step the way its residual points (the first one: 5 K), and
    # no solved wall to report
    coupled = wb.CycleWallBalance(lambda c, T: (c.q, 0.0, None), lambda T: 0.0, T_guess=400.0, T_lo=300.0,
                                  T_hi=500.0, tol_W=0.01, rel_tol=0.0)
    T_next, ok = coupled(SimpleNamespace(q=5.0, change=math.inf, mass_balance_rel=0.0))
    assert T_next == 405.0 and not ok and coupled.balance(None) is None


def test_film_storage_prices_a_real_step():
    # the headline Wankel at 300 rpm settled at 425 K, then one cycle at 432 K: the residual less the
    # latent heat of the film it lost is nearer the settled residual at 432 K than the cycle's own
    from expander_sim.assemble import assemble, with_wall
    from expander_sim.fluids.transport import latent_heat
    from expander_sim.solver.driver import SolverSettings, solve_cycles

    case = assemble(geometry="wankel", fluid="steam", p_supply=10e5, rpm=300.0, inlet="port")
    sup = case.supply
    kw = dict(rho_ref=sup.rho, e_ref=max(abs(sup.h), case.dh_s), traces=False)
    args = (case.supply_paths, case.exhaust_paths, case.dh_s)
    tab = case.fluid.table
    y425 = solve_cycles(tab, with_wall(case, 425.0), case.y0, *args, **kw).y_end[:3 * case.sm.n_ch]
    # one whole cycle (not three windows of one, solver/symmetry.py: each window's figures are its own rates,
    # and the film is gone within the first)
    one = solve_cycles(tab, with_wall(case, 432.0), y425, *args,
                       settings=SolverSettings(max_cycles=1, symmetric=False), **kw)
    settled = solve_cycles(tab, with_wall(case, 432.0), one.y_end[:3 * case.sm.n_ch], *args, **kw)
    t_cycle = one.cycle_rad / case.mach.omega

    def gas_heat_W(res):
        return -float(np.sum(res.heat_J)) / t_cycle

    assert one.film_change_kg < -1e-6  # the hotter wall evaporates the film of the colder one
    stored = latent_heat(case.fluid, 432.0) * one.film_change_kg / t_cycle
    raw_error = abs(gas_heat_W(one) - gas_heat_W(settled))
    assert abs(gas_heat_W(one) - stored - gas_heat_W(settled)) < 0.5 * raw_error


def test_secant_root_matches_the_solver_on_an_analytic_balance():
    # the per-solve secant on the same SecantRoot: the root of a linear balance to 1e-6 W
    sol = wb.solve_wall_balance(lambda T, w: SimpleNamespace(q=8.0 * (430.0 - T)), lambda r, T: (r.q, 10.0, None),
                                lambda T: 0.3 * (T - 293.15), T_guess=393.0, T_lo=253.0, T_hi=493.0,
                                tol_W=1e-6, rel_tol=0.0)
    assert sol.T_wall_K == pytest.approx((8.0 * 430.0 + 10.0 + 0.3 * 293.15) / 8.3, abs=1e-6)


def test_stiff_jacobian_columns_equal_full_right_hand_sides():
    from expander_sim.assemble import assemble, with_wall
    from expander_sim.solver.kernel import new_node_cache, rhs, rhs_part
    from expander_sim.solver.state import N_COL, Layout

    case = assemble(geometry="wankel", fluid="steam", p_supply=10e5, rpm=600.0, inlet="port")
    mach = with_wall(case, 422.0)
    n, k = case.sm.n_ch, mach.CA.shape[0]
    lay = Layout(n, k)
    y = np.zeros(lay.size)
    y[lay.controlled] = run_state(case, mach)  # a settled state, with films on the wall
    assert np.any(y[lay.film] > 0.0)
    tab = case.fluid.table
    theta = 1.234
    st, fl, nodes = np.empty((n, N_COL)), np.empty(k), new_node_cache(mach)
    f0 = np.empty(lay.size)
    rhs(tab, mach, theta, y, f0, st, fl, nodes)
    st0, fl0, nodes0 = st.copy(), fl.copy(), nodes.copy()
    for j in range(3 * n):
        yt = y.copy()
        yt[j] += 1e-7 * abs(y[j]) + 1e-9
        full = np.empty(lay.size)
        rhs(tab, mach, theta, yt, full, np.empty((n, N_COL)), np.empty(k), new_node_cache(mach))
        part = np.empty(lay.size)
        st[:], fl[:], nodes[:] = st0, fl0, nodes0
        rhs_part(tab, mach, theta, yt, part, st, fl, nodes, j % n, j >= 2 * n)
        assert np.array_equal(part, full), j


def run_state(case, mach):
    """The chamber states (mass, energy, film) at the end of a converged cycle at ``mach``'s wall."""
    from expander_sim.solver.driver import solve_cycles

    sup = case.supply
    res = solve_cycles(case.fluid.table, mach, case.y0, case.supply_paths, case.exhaust_paths, case.dh_s,
                       rho_ref=sup.rho, e_ref=max(abs(sup.h), case.dh_s), traces=False)
    return res.y_end[:3 * case.sm.n_ch]


def test_traced_run_reports_the_same_closed_wall():
    from expander_sim.api import run_case

    kw = dict(geometry="wankel", fluid="steam", p_supply=10e5, rpm=1100.0, inlet="port")
    plain, traced = run_case(**kw), run_case(traces=True, **kw)
    for r in (plain, traced):
        assert r.converged
        tol = wb.TOL_W + wb.REL_TOL * (abs(r.wall_heat_gas_W) + r.wall_heat_friction_W)
        assert abs(r.wall_balance_residual_W) <= tol
    assert traced.T_wall_K == plain.T_wall_K
    assert traced.torque_indicated_Nm == pytest.approx(plain.torque_indicated_Nm, rel=1e-3)


def test_fallback_to_one_solve_per_step_closes_the_balance(monkeypatch):
    # when the between-cycles iteration does not close the balance, the per-solve secant takes over from
    # where it stopped and closes it on its own converged cycle
    from expander_sim.api import run_case

    kw = dict(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=300.0, inlet="solenoid")
    coupled = run_case(**kw)
    monkeypatch.setattr(wb.CycleWallBalance, "balance", lambda self, result: None)
    fallback = run_case(**kw)
    for r in (coupled, fallback):
        tol = wb.TOL_W + wb.REL_TOL * (abs(r.wall_heat_gas_W) + r.wall_heat_friction_W)
        assert r.converged and abs(r.wall_balance_residual_W) <= tol
    assert fallback.T_wall_K == pytest.approx(coupled.T_wall_K, abs=0.5)


def test_a_closed_first_cycle_is_not_judged_by_the_step_before():
    # a step's first cycle that closes is compared with its own second cycle, not with the estimate of the
    # step before (which, stale, would mark the estimates poor and make every later step wait a cycle)
    coupled = wb.CycleWallBalance(lambda c, T: (c.q, 0.0, None), lambda T: 0.0, T_guess=400.0, T_lo=300.0,
                                  T_hi=500.0, tol_W=0.1, rel_tol=0.0, storage_W=lambda c: c.storage)

    def cycle(q, storage=0.0, imbalance=1e-4):
        return SimpleNamespace(q=q, storage=storage, change=1e-3, mass_balance_rel=imbalance)

    assert coupled(cycle(20.0)) == (405.0, False)            # the first step, 5 K the way r points
    T_next, ok = coupled(cycle(12.0, storage=-2.0))           # estimate 14 W: a step from it
    assert T_next is not None and not ok
    assert coupled(cycle(0.05)) == (None, True)               # its first cycle closes (estimate too)
    T_next, ok = coupled(cycle(0.2))                          # the second does not: a step, from its own
    assert T_next is not None and not ok
    assert not coupled.two_cycles                             # 0.05 told 0.2 well; the stale 14 W would not


def test_settled_slope_takes_the_nearest_point_far_enough_from_the_root():
    pts = [(420.0, 30.0), (427.0, 5.5), (428.4, -0.5)]
    # 428.4 is within SLOPE_MIN_DT_K of the root (noise), 427 the nearest beyond it
    assert wb.settled_slope(pts, 428.6, -0.4) == pytest.approx((-0.4 - 5.5) / 1.6)
    assert wb.settled_slope([(428.4, -0.5)], 428.6, -0.4) is None      # nothing far enough
    assert wb.settled_slope([(400.0, 30.0)], 428.6, -0.4) is None      # nothing near enough
    assert wb.settled_slope([(426.0, -5.0)], 428.6, -0.4) is None      # rising with T: not a balance's


def test_a_nearby_cases_slope_gives_a_newton_first_step():
    # seeded with dr/dT = -4 W/K, a residual of -36 W steps 9 K colder (not the fixed 5 K), and a large
    # residual at most FIRST_STEP_MAX_K; an unusable slope (>= 0) falls back to the fixed step
    assert wb.SecantRoot(430.0, 300.0, 500.0, slope=-4.0).add(-36.0) == pytest.approx(421.0)
    assert wb.SecantRoot(430.0, 300.0, 500.0, slope=-1.0).add(100.0) == pytest.approx(430.0 + wb.FIRST_STEP_MAX_K)
    assert wb.SecantRoot(430.0, 300.0, 500.0, slope=2.0).add(-36.0) == 425.0
    assert wb.SecantRoot(430.0, 300.0, 500.0).add(-36.0) == 425.0


def test_a_warm_start_at_another_pressure_uses_the_slope_of_its_start():
    # the steam points of the uni-flow and the Wankel (both inlets) solved at 10 bar, then at the boiler's 8 bar from
    # their end states: with
    # the start's dr/dT their walls close in fewer cycles together than with the fixed first step (a single
    # point may tie), each on a wall within the closure band of the same balance, the torques within the
    # cycles' own noise. Which points' searches met a settled point 1-25 K from the root (and so carry a
    # slope) depends on the calibration; that some do is the search's
    from dataclasses import replace

    from expander_sim.api import RunState
    from expander_sim.validation import compare, data

    n_seeded = n_blind = n_points = 0
    rows = [r for m in ("uniflow", "wankel") for r in data.load_torque(machine=m, fluid="steam", status="measured")]
    for row in rows:
        base, start = compare.simulate_state(row)
        if base.wall_balance_slope_W_K is None:
            continue
        n_points += 1
        assert base.wall_balance_slope_W_K < 0.0
        assert start.warm.wall_slope == base.wall_balance_slope_W_K
        seeded, _ = compare.simulate_state(row, p_supply_bar=8.0, start=start)
        blind_start = RunState(replace(start.warm, wall_slope=None), start.digest, start.result)
        blind, _ = compare.simulate_state(row, p_supply_bar=8.0, start=blind_start)
        assert seeded.converged and blind.converged
        n_seeded += seeded.cycles
        n_blind += blind.cycles
        band = wb.TOL_W + wb.REL_TOL * (abs(seeded.wall_heat_gas_W) + abs(seeded.wall_heat_friction_W))
        assert abs(seeded.wall_balance_residual_W) <= band
        assert seeded.torque_indicated_Nm == pytest.approx(blind.torque_indicated_Nm, rel=5e-3)
    assert n_points >= 2
    assert n_seeded < n_blind
