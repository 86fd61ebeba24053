"""The chambers' rotational symmetry (solver/symmetry.py): found where the sampled arrays have it and only
there, and the steady state settled on windows of cycle / n is the full cycle's (the reference: the same case
integrated over whole cycles), balanced as tightly.

Tolerances: torque and mass flow within 0.1 % of the full-cycle solve (issue 12's accuracy for a kernel
change at the same tolerance; both solves stop at a cycle-to-cycle change of 1e-4 and a wall balance
closed to its own tolerance, so they agree to about that, not to round-off); mass and energy residuals
within the solver's tol_mass / tol_energy."""
from __future__ import annotations

import numpy as np
import pytest

from expander_sim.api import run_case
from expander_sim.assemble import assemble
from expander_sim.solver.driver import SolverSettings
from expander_sim.solver.state import Layout
from expander_sim.solver.symmetry import rotational_symmetry

WANKEL = dict(geometry="wankel", fluid="steam", p_supply=10e5, rpm=300.0, inlet="solenoid")


def _case(**kw):
    return assemble(**kw)


def test_the_wankel_repeats_every_360_shaft_degrees():
    case = _case(**WANKEL)
    sym = rotational_symmetry(case.mach, case.supply_paths, case.exhaust_paths)
    assert sym is not None and sym.n == 3
    m = case.mach
    for j in range(m.CA.shape[0]):
        orbit = sym.orbit[j]
        assert len(set(orbit.tolist())) == 3  # every path has its two images on the other chambers
        # the image connects the next chambers and carries the same area 360 deg later
        nxt = sym.path_next[j]
        shift = m.CA.shape[1] // 3
        assert np.allclose(m.CA[nxt], np.roll(m.CA[j], shift), rtol=0, atol=1e-12 * m.CA.max())
    assert np.isclose(sym.window(m).span, m.cycle / 3)


def test_no_symmetry_where_the_arrays_do_not_have_it():
    uni = _case(geometry="uniflow", fluid="steam", p_supply=10e5, rpm=300.0, inlet="solenoid")
    assert rotational_symmetry(uni.mach, uni.supply_paths, uni.exhaust_paths) is None  # one chamber
    case = _case(**WANKEL)
    m = case.mach
    CA = m.CA.copy()
    CA[0] *= 1.001  # one chamber's inlet 0.1 % larger: a machine with one odd port
    assert rotational_symmetry(m._replace(CA=CA), case.supply_paths, case.exhaust_paths) is None
    wall = m.A_wall.copy()
    wall[1] *= 1.01
    assert rotational_symmetry(m._replace(A_wall=wall), case.supply_paths, case.exhaust_paths) is None
    # the mass in counted on one chamber's inlet only: not a set the shift keeps
    assert rotational_symmetry(m, case.supply_paths[:1], case.exhaust_paths) is None


def test_unfold_sums_each_path_over_its_orbit_and_each_chamber_over_all():
    case = _case(**WANKEL)
    m = case.mach
    sym = rotational_symmetry(m, case.supply_paths, case.exhaust_paths)
    k = m.CA.shape[0]
    lay = Layout(3, k)
    rng = np.random.default_rng(1)
    figs = {"work_J": 2.0, "m_in_kg": 1.0, "m_out_kg": 1.0, "m_back_kg": 0.0, "H_in_J": 3.0, "H_out_J": 2.5, "film_change_kg": 0.0,
            "work_chamber_J": np.array([0.5, 1.0, 0.5]), "heat_J": np.array([-1.0, 0.0, -2.0]),
            "path_mass_kg": rng.random(k), "path_enthalpy_J": rng.random(k), "path_back_kg": rng.random(k),
            "mass_balance_rel": 1e-9}
    full = sym.unfold(figs, lay)
    assert full["work_J"] == 6.0 and full["m_in_kg"] == 3.0 and full["mass_balance_rel"] == 1e-9
    assert np.all(full["work_chamber_J"] == 2.0) and np.all(full["heat_J"] == -3.0)
    for j in range(k):
        assert np.isclose(full["path_mass_kg"][j], figs["path_mass_kg"][sym.orbit[j]].sum())
        assert np.isclose(full["path_back_kg"][j], figs["path_back_kg"][sym.orbit[j]].sum())
    # a path's images share its full-cycle total
    assert np.allclose(full["path_mass_kg"], full["path_mass_kg"][sym.path_next])


@pytest.mark.parametrize("kw", [
    WANKEL,
    dict(geometry="wankel", fluid="nitrogen", p_supply=10e5, rpm=1500.0, inlet="port"),
])
def test_windows_settle_to_the_full_cycle_steady_state(kw):
    full = run_case(**kw, settings=SolverSettings(symmetric=False))
    win = run_case(**kw, settings=SolverSettings(symmetric=True))
    assert full.converged and win.converged
    assert abs(win.torque_indicated_Nm - full.torque_indicated_Nm) <= 1e-3 * abs(full.torque_indicated_Nm)
    assert abs(win.mass_flow_kg_s - full.mass_flow_kg_s) <= 1e-3 * full.mass_flow_kg_s
    tol = SolverSettings()
    assert abs(win.mass_balance_rel) <= tol.tol_mass and abs(win.energy_balance_rel) <= tol.tol_energy
    assert win.cycles < full.cycles  # fewer cycles' worth of integration


def test_recorded_traces_are_a_whole_cycle_of_every_chamber():
    """With traces the reported cycle is integrated whole from the window-settled state, so every chamber's
    trace is its own and the three are the same trace 360 deg apart."""
    res = run_case(**WANKEL, traces=True)
    th = np.asarray(res.traces.theta_deg)
    assert th[-1] > 1070.0
    p = np.array([c["p_Pa"] for c in res.traces.chambers]).T  # (n_out, 3)
    shifted = np.roll(p[:, 0], p.shape[0] // 3)  # chamber 1 = chamber 0 360 deg later
    assert np.max(np.abs(p[:, 1] - shifted)) <= 0.02 * p.max()


def test_a_new_wall_temperature_keeps_the_symmetry_read_before():
    """The driver re-reads the symmetry for a machine with new wall rows (its wall heat balance): the
    geometry arrays are the same objects, so only the wall rows are checked."""
    case = _case(**WANKEL)
    m = case.mach
    sym = rotational_symmetry(m, case.supply_paths, case.exhaust_paths)
    warmer = m._replace(heat_par=m.heat_par * 1.01)
    assert rotational_symmetry(warmer, case.supply_paths, case.exhaust_paths, known=(m, sym)) is sym
    odd = m.heat_par.copy()
    odd[2] *= 1.01
    assert rotational_symmetry(m._replace(heat_par=odd), case.supply_paths, case.exhaust_paths,
                               known=(m, sym)) is None
