"""Solver against independent references: CoolProp, the analytic blow-down, conservation, step halving.

Tolerances (stated here, not widened to pass):
- sealed chamber, expanded and recompressed: state returns to within 1e-6 relative; entropy along the
  path and at the expanded end equal CoolProp's initial entropy within 1e-6 relative;
- isentropic steam expansion 10 bar saturated -> 1.2 bar: enthalpy and quality at 1.2 bar equal
  CoolProp's (p, s) state within 2e-5 relative / 2e-5 absolute;
- rigid nitrogen tank blow-down through a choked orifice: pressure within 0.5 % of the ideal-gas
  analytic solution (nitrogen at 3 bar, 300 K deviates from the ideal gas by about 0.1 %);
- conservation over a converged cycle: mass and energy identities (in - out - stored) better than 1e-9;
  the cyclic residuals (mass in - mass out, energy) within the driver's stated tolerances (1e-5);
- halving the tolerance changes the cycle work by less than 0.1 %.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from expander_sim.fluids import get_fluid
from expander_sim.losses.wall import N_PAR
from expander_sim.solver.driver import SolverSettings, solve_cycles
from expander_sim.solver.steps import event_angles
from factories import machine_arrays, piston_machine

CP = pytest.importorskip("CoolProp.CoolProp", reason="CoolProp is a declared dependency")


def cosine_volume(n: int, V_min: float, V_swept: float):
    th = np.arange(n) * 2 * math.pi / n
    return V_min + V_swept / 2 * (1 - np.cos(th)), V_swept / 2 * np.sin(th)


def run_sealed(fluid_name: str, rho0: float, u0: float, V_min: float, V_swept: float):
    fl = get_fluid(fluid_name)
    V, dV = cosine_volume(1440, V_min, V_swept)
    mach = machine_arrays(V=V, dV=dV)       # one sealed adiabatic chamber
    m = rho0 * V_min
    y0 = np.array([m, m * u0, 0.0])
    settings = SolverSettings(rtol=1e-8, max_cycles=1, out_step_deg=0.5)
    res = solve_cycles(fl.table, mach, y0, [], [], 1.0, rho0, abs(u0) + 1e5, settings, traces=True)
    return fl, res


@pytest.mark.parametrize("fluid_name,p0,T0,x0,ratio", [
    ("nitrogen", 10e5, 300.0, None, 8.0),
    ("steam", 10e5, None, 1.0, 8.0),     # saturated steam expanding deep into the wet region
])
def test_sealed_chamber_returns_to_initial_state(fluid_name, p0, T0, x0, ratio):
    name = "Water" if fluid_name == "steam" else "Nitrogen"
    if x0 is None:
        rho0 = CP.PropsSI("D", "P", p0, "T", T0, name)
    else:
        rho0 = CP.PropsSI("D", "P", p0, "Q", x0, name)
    u0 = CP.PropsSI("U", "P", p0, "D", rho0, name)
    s0 = CP.PropsSI("S", "D", rho0, "U", u0, name)
    V_min = 5e-6
    fl, res = run_sealed(fluid_name, rho0, u0, V_min, V_min * (ratio - 1))
    st = res.states
    # the initial state comes back after expansion and recompression
    m1, U1 = res.y_end[0], res.y_end[1]
    assert m1 == pytest.approx(rho0 * V_min, rel=1e-12)
    assert U1 / m1 == pytest.approx(u0, rel=1e-6, abs=1e-2)
    p1, T1, _ = fl.pTx(np.array([m1 / V_min]), np.array([U1 / m1]))
    assert p1[0] == pytest.approx(p0, rel=1e-5)
    # work of a reversible adiabatic cycle is zero; the stored energy returns
    assert abs(res.work_J) <= 1e-6 * abs(p0 * V_min * ratio)
    # entropy stays at its initial value all along, and CoolProp agrees at the most expanded state
    s_path = st[:, 0, 4]
    assert np.max(np.abs(s_path - s0)) <= 1e-6 * abs(s0) + 1e-3
    j = int(np.argmax(st[:, 0, 6]))
    rho_e = st[j, 0, 5]
    u_e = st[j, 0, 3] - st[j, 0, 0] / rho_e
    s_cp = CP.PropsSI("S", "D", rho_e, "U", u_e, name)
    assert s_cp == pytest.approx(s0, rel=1e-6, abs=1e-3)
    if fluid_name == "steam":
        assert 0.0 < st[j, 0, 2] < 1.0, "steam must expand into the wet region"


def test_isentropic_steam_expansion_to_1p2_bar_matches_coolprop():
    p0, p1 = 10e5, 1.2e5
    rho0 = CP.PropsSI("D", "P", p0, "Q", 1.0, "Water")
    u0 = CP.PropsSI("U", "P", p0, "Q", 1.0, "Water")
    s0 = CP.PropsSI("S", "P", p0, "Q", 1.0, "Water")
    V_min = 5e-6
    fl, res = run_sealed("steam", rho0, u0, V_min, V_min * 9.0)
    st = res.states
    half = st[: st.shape[0] // 2 + 1, 0, :]          # expansion stroke
    p = half[:, 0]
    j = int(np.searchsorted(-p, -p1))                 # first sample below 1.2 bar
    w = (p1 - p[j - 1]) / (p[j] - p[j - 1])
    h = half[j - 1, 3] + w * (half[j, 3] - half[j - 1, 3])
    x = half[j - 1, 2] + w * (half[j, 2] - half[j - 1, 2])
    h_cp = CP.PropsSI("H", "P", p1, "S", s0, "Water")
    x_cp = CP.PropsSI("Q", "P", p1, "S", s0, "Water")
    assert h == pytest.approx(h_cp, rel=2e-5)
    assert x == pytest.approx(x_cp, abs=2e-5)


def test_rigid_tank_blowdown_follows_ideal_gas_solution():
    fl = get_fluid("nitrogen")
    p0, T0, p_back = 3e5, 300.0, 0.3e5
    V = 1e-3
    CA = 2e-7
    R = 8.314462618 / 0.0280134
    k = CP.PropsSI("CP0MASS", "P", p0, "T", T0, "Nitrogen") / CP.PropsSI("CVMASS", "P", 1e2, "T", T0, "Nitrogen")
    n = 720
    omega = 1.0  # one "cycle" = 2 pi seconds of blow-down
    # the exhaust reservoir's h and s stay zero: the flow only leaves the tank
    mach = machine_arrays(n_grid=n, omega=omega, V=V, paths=[(0, 1)], CA=CA, res_p=[p_back])
    st0 = fl.state_pT(p0, T0)
    rho0, u0 = float(st0["rho"]), float(st0["u"])
    y0 = np.array([rho0 * V, rho0 * V * u0, 0.0])
    res = solve_cycles(fl.table, mach, y0, [], [0], 1.0, rho0, abs(u0) + 1e5,
                       SolverSettings(rtol=1e-8, max_cycles=1), traces=True)
    t = (res.theta + mach.cycle) / omega  # the recorded cycle is the one after the first
    p = res.states[:, 0, 0]
    C = CA / V * math.sqrt(k * R * T0) * (2 / (k + 1)) ** ((k + 1) / (2 * (k - 1)))
    p_an = p0 * (1 + (k - 1) / 2 * C * t) ** (-2 * k / (k - 1))
    assert p[-1] < 0.8 * p0, "the test must blow the tank well down"
    assert p[-1] > p_back / 0.528 * 1.05, "the orifice must stay choked"
    assert np.max(np.abs(p / p_an - 1)) < 5e-3


def test_converged_cycle_balances_close():
    fl = get_fluid("nitrogen")
    mach, y0, rho, h, dh = piston_machine(fl)   # loss-free: no wall model
    res = solve_cycles(fl.table, mach, y0, [0], [1], dh, rho, abs(h) + dh, SolverSettings(), traces=False)
    assert res.converged
    assert abs(res.conservation_mass_rel) < 1e-9
    assert abs(res.conservation_energy_rel) < 1e-9
    assert abs(res.mass_balance_rel) <= SolverSettings().tol_mass
    assert abs(res.energy_balance_rel) <= SolverSettings().tol_energy
    assert res.work_J > 0


def test_halving_tolerance_changes_work_by_less_than_0p1_percent():
    fl = get_fluid("nitrogen")
    mach, y0, rho, h, dh = piston_machine(fl)   # loss-free: no wall model
    base = SolverSettings()
    works = []
    for s in (base, SolverSettings(rtol=base.rtol / 2, max_step_deg=base.max_step_deg / 2)):
        r = solve_cycles(fl.table, mach, y0, [0], [1], dh, rho, abs(h) + dh, s, traces=False)
        works.append(r.work_J)
    assert abs(works[1] / works[0] - 1) < 1e-3


def test_event_angles_are_the_closed_nodes_beside_an_open_cell():
    n = 360
    row = np.zeros(n)
    row[10:21] = 1.0                      # open from node 10 to node 20: linear from node 9 to node 21
    wrap = np.zeros(n)
    wrap[-3:], wrap[:2] = 1.0, 1.0        # open across the cycle's end
    CA = np.vstack([row, wrap, np.ones(n), np.zeros(n)])  # and a leak always open, a path always shut
    deg = np.degrees(event_angles(CA, 2 * math.pi))
    assert deg.tolist() == pytest.approx([2.0, 9.0, 21.0, 356.0])
    assert event_angles(np.ones((2, n)), 2 * math.pi).size == 0
    # a seat leak under the valve (a floor, not zero) is closed too
    assert np.degrees(event_angles(np.maximum(CA, 1e-6), 2 * math.pi)).tolist() == pytest.approx(deg.tolist())


@pytest.mark.parametrize("floor", [0.0, 1e-6])
def test_a_valve_event_shorter_than_the_largest_step_is_not_stepped_over(floor):
    """A rigid tank fed through a valve open for one degree (a cosine lift over 100-101 deg), shut or with a seat
    leak of 1e-6 of its open area (an outside review: a row that never reaches zero had no events): with 30
    degree steps allowed the steps land on the event's ends (solver.steps.event_angles) and admit what 0.25
    degree steps do; with the landing switched off the steps' stages fall on both sides of it and only the leak
    comes in."""
    fl = get_fluid("nitrogen")
    n = 14400
    deg = np.arange(n) * 360.0 / n
    CA = np.where((deg >= 100.0) & (deg <= 101.0), 2e-6 * (1.0 - np.cos(2 * math.pi * (deg - 100.0))), 0.0)
    CA = np.maximum(CA, floor * CA.max())
    sup, tank = fl.state_pT(5e5, 300.0), fl.state_pT(1e5, 300.0)
    f = lambda d: float(np.asarray(d))  # noqa: E731 - the fluid returns 0-d arrays
    mach = machine_arrays(V=1e-5, paths=[(1, 0)], CA=CA[None, :], res_p=[5e5], res_h=[f(sup["h"])],
                          res_s=[f(sup["s"])])
    y0 = np.array([f(tank["rho"]) * 1e-5, f(tank["rho"]) * 1e-5 * f(tank["u"]), 0.0])

    def admitted(m, max_step_deg):
        res = solve_cycles(fl.table, m, y0, [0], [], 1.0, f(sup["rho"]), abs(f(sup["h"])),
                           SolverSettings(max_step_deg=max_step_deg, max_cycles=1), traces=False)
        return res.m_in_kg

    fine = admitted(mach, 0.25)
    assert fine > 0.01 * y0[0], "the test's valve must admit a fair share of the tank's mass"
    # the same within the steps' tolerance on the state they control, the tank's mass (not the admitted mass)
    assert admitted(mach, 30.0) == pytest.approx(fine, abs=2 * SolverSettings().rtol * y0[0])
    assert admitted(mach._replace(events=np.zeros(0)), 30.0) < 1e-3 * fine


def test_traces_integral_equals_reported_work():
    fl = get_fluid("nitrogen")
    mach, y0, rho, h, dh = piston_machine(fl)   # loss-free: no wall model
    res = solve_cycles(fl.table, mach, y0, [0], [1], dh, rho, abs(h) + dh,
                       SolverSettings(out_step_deg=0.5), traces=True)
    p = res.states[:, 0, 0]
    dV = res.states[:, 0, 7]
    dth = res.cycle_rad / p.size
    assert np.sum(p * dV) * dth == pytest.approx(res.work_J, rel=5e-3)


def test_a_solve_stops_on_its_right_hand_side_budget():
    """A machine whose time scales are too far apart (a chamber of 1e-12 cc stepped for 6 minutes before) stops
    with a solver error naming the budget, at SolverSettings.max_rhs."""
    from expander_sim.api import run_case
    from expander_sim.errors import SolverError

    with pytest.raises(SolverError, match="right-hand sides"):
        run_case(geometry="wankel", fluid="nitrogen", p_supply=10e5, rpm=300.0,
                 settings=SolverSettings(max_rhs=5_000))
