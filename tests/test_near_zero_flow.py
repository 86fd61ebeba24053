"""The exhaust at the supply pressure (issue 13, found by the full fuzz): the isentropic drop dh_s -> 0,
while the heat a condensing wall takes from the steam does not. The energy residual was relative to
m_in dh_s alone, so the cycle had to close to 1e-5 of a few millijoules against ~170 J of heat; the
driver tightened its steps four times over 118 cycles (78 s in the fuzz, over its 60 s limit) to get the
integration noise below that. The residual is now relative to the largest energy the cycle converts
(m_in dh_s, |Q| or |W|), and such a case settles in a few dozen cycles, still balanced."""
from __future__ import annotations

import numpy as np
import pytest

from expander_sim.api import run_case
from expander_sim.losses.wall_balance import REL_TOL, TOL_W
from expander_sim.solver.driver import SolverSettings, _cycle_figures
from expander_sim.solver.state import Layout

PSI = 6894.757293168  # Pa


def _figures(dh_s: float, Q: float, W: float, residual: float) -> dict:
    """One chamber, a supply path (0) and an exhaust path (1): 1 g in and out, an energy residual
    ``residual`` [J] on top of H_in - H_out + Q - W = 0."""
    lay = Layout(1, 2)
    y0, y1 = np.zeros(lay.size), np.zeros(lay.size)
    y1[lay.path_mass] = [1e-3, 1e-3]
    H_in = 2800.0
    y1[lay.path_enthalpy] = [H_in, H_in + Q - W - residual]
    y1[lay.heat] = Q
    y1[lay.work] = W
    return _cycle_figures(y0, y1, lay, [0], [1], dh_s)


def test_energy_residual_relative_to_the_isentropic_work_when_it_is_the_largest():
    # a working expander: 1 g through a 300 kJ/kg drop is 300 J, more than its 150 J of work and 20 J of heat
    f = _figures(dh_s=3e5, Q=-20.0, W=150.0, residual=3e-3)
    assert f["energy_balance_rel"] == pytest.approx(3e-3 / 300.0)


def test_energy_residual_relative_to_the_heat_when_the_drop_vanishes():
    # the exhaust at the supply pressure: 25 J/kg of drop (25 mJ) against 170 J of heat to the wall
    f = _figures(dh_s=25.0, Q=-170.0, W=0.01, residual=1.7e-3)
    assert f["energy_balance_rel"] == pytest.approx(1e-5)
    # and a residual that is large against the heat is still reported as such
    assert _figures(dh_s=25.0, Q=-170.0, W=0.01, residual=1.0)["energy_balance_rel"] == pytest.approx(1.0 / 170.0)


@pytest.mark.parametrize("geometry,p_exhaust,max_cycles", [
    ("wankel", 7.99e5, 60),      # the fuzz's case (118 cycles, 78 s before)
    ("wankel", 7.991e5, 60),     # 3 Pa below the supply
    ("uniflow", 7.99e5, 150),
    ("counterflow", 7.99e5, 150),
])
def test_exhaust_at_the_supply_pressure_settles_balanced(geometry, p_exhaust, max_cycles):
    """``expsim run --geometry=wankel --fluid=steam --p=115.9psi --rpm=50 --p-exhaust=7.99bar --losses=all
    --close=0`` and its like on the piston machines: converged within a bounded number of cycles (not by
    running out of them), with the mass and energy residuals and the wall's heat balance closed. (The
    Wankel's ports took no timing: its ``--close=0`` was ignored then and is an InputError now, so its case
    runs without it, the same run.)"""
    r = run_case(geometry=geometry, fluid="steam", p_supply=115.9 * PSI, rpm=50.0, p_exhaust=p_exhaust,
                 losses="all", close_deg=None if geometry == "wankel" else 0.0)
    s = SolverSettings()
    assert r.converged and r.convergence_reason is None, r.convergence_reason
    assert r.cycles <= max_cycles < s.max_cycles
    assert abs(r.mass_balance_rel) <= s.tol_mass and abs(r.energy_balance_rel) <= s.tol_energy
    q_gas, q_fric = r.wall_heat_gas_W, r.wall_heat_friction_W
    assert abs(q_gas + q_fric - r.wall_heat_ambient_W) <= TOL_W + REL_TOL * (abs(q_gas) + abs(q_fric))
    assert abs(r.wall_balance_residual_W) <= TOL_W + REL_TOL * (abs(q_gas) + abs(q_fric))


def test_a_net_exhaust_flow_small_against_the_flow_drawn_back_has_no_exhaust_state():
    """An outside probe: an adiabatic uni-flow on nitrogen from 303 K at 5 bar and 100 rpm reported a wet exhaust at
    77 K (x 0.89), converged, its chamber never below 221 K: the exhaust port let out 1.7 mg a cycle and drew back
    1.2 mg at the exhaust reservoir's assumed state, and the net flow's mean enthalpy mixed that in. The flow drawn
    back (path_back, an accumulator of the b -> a flow) is the traces' integral of the reversed flow, and more of it
    than EXHAUST_BACKFLOW_MAX per kg of net flow leaves the exhaust with no state, with the note saying why."""
    from expander_sim.result import EXHAUST_BACKFLOW_MAX

    kw = dict(geometry="uniflow", fluid="nitrogen", p_supply=5e5, rpm=100.0, losses="none")
    r = run_case(**kw)
    assert r.converged and r.exhaust_quality is None and r.T_exhaust_K is None and r.exhaust_phase == "none"
    assert "drawn back from the exhaust" in r.exhaust_note and r.h_exhaust_J_kg is not None
    tr = run_case(**kw, traces=True, settings=SolverSettings(out_step_deg=0.1)).traces
    mdot = np.array(next(p["mdot_kg_s"] for p in tr.paths if p["name"] == "exhaust"))
    dt = 0.1 / (6.0 * 100.0)  # s per 0.1 shaft deg at 100 rpm
    back, out = float(np.sum(np.maximum(-mdot, 0.0)) * dt), float(np.sum(np.maximum(mdot, 0.0)) * dt)
    assert back > EXHAUST_BACKFLOW_MAX * (out - back)
    # the same case's figures: the accumulator against the traces' reversed flow (a 0.1 deg rectangle rule)
    from expander_sim.api import run_case_state

    _res, st = run_case_state(**kw)
    assert st.cycle.path_back_kg[1] == pytest.approx(back, rel=0.02)
    assert st.cycle.path_back_kg[0] >= 0.0  # the supply path: what was pushed back into the supply, if anything
