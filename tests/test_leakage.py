"""Leakage paths: effective areas by hand, and two chambers equalising through a seal gap.

Tolerances (stated here, not widened to pass):
- effective areas Cd * gap * length: 1e-12 relative to the hand product;
- mass flow at t = 0 through the gap (choked nitrogen, 5 bar / 300 K into 1 bar) within 0.5 % of the
  ideal-gas nozzle formula CA p0 sqrt(k / (R T0)) (2 / (k + 1))^((k + 1) / (2 (k - 1))) (real-gas
  nitrogen at 5 bar deviates from the ideal gas by ~0.2 %);
- pressures of both chambers along the equalisation within 0.5 % of a scipy solve_ivp of the adiabatic
  ideal-gas orifice equations (k from CoolProp at 300 K);
- mass through the path equals the mass the upstream chamber lost: 1e-9 relative.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from expander_sim.fluids import get_fluid
from expander_sim.errors import InputError
from expander_sim.geometry.info import MachineInfo, MachineKind
from expander_sim.losses.leakage import LEAKAGE_PARAMS, leakage_paths, seat_leakage_area, viscous_gap_cd
from expander_sim.losses.wall import N_PAR
from expander_sim.solver.driver import SolverSettings, solve_cycles
from factories import machine_arrays

CP = pytest.importorskip("CoolProp.CoolProp", reason="CoolProp is a declared dependency")

WANKEL = MachineInfo(MachineKind.WANKEL, 3, 6 * math.pi, 4.97e-6, eccentricity_m=0.0029, generating_radius_m=0.030,
                     rotor_width_m=0.011)


def piston(kind: MachineKind, bore: float) -> MachineInfo:
    return MachineInfo(kind, 1, 2 * math.pi, 4.3e-6, bore_m=bore, stroke_m=0.0169)


def test_wankel_paths_by_hand():
    from expander_sim.geometry.wankel import flank_arc_length

    paths = leakage_paths(WANKEL, {"apex_gap_m": 20e-6, "Cd_apex": 0.8})
    names = [p[0] for p in paths]
    assert names == ["apex_seal_01", "apex_seal_12", "apex_seal_20", "side_seal_0", "side_seal_1",
                     "side_seal_2"]
    assert {(p[1], p[2]) for p in paths[:3]} == {(0, 1), (1, 2), (2, 0)}
    assert paths[0][3] == pytest.approx(0.8 * 20e-6 * 0.011, rel=1e-12)
    side = LEAKAGE_PARAMS["Cd_side"].value * LEAKAGE_PARAMS["side_gap_m"].value * 2 * \
        flank_arc_length(0.0029, 0.030)
    assert paths[3][3] == pytest.approx(side, rel=1e-12)
    assert all(p[2] == "exhaust" for p in paths[3:])


def test_hot_seal_gaps_close_by_hand():
    """The apex and side gaps close with the seal temperature, each by its own coefficient, floored at 5 %."""
    from dataclasses import replace

    from expander_sim.geometry.wankel import flank_arc_length

    flank = flank_arc_length(0.0029, 0.030)
    params = {"apex_gap_m": 20e-6, "side_gap_m": 30e-6, "Cd_apex": 0.7, "Cd_side": 0.5,
              "apex_closure_per_100K": 0.4, "side_closure_per_100K": 0.2}
    cold = leakage_paths(replace(WANKEL, seal_temperature_K=303.15), params)
    hot = leakage_paths(replace(WANKEL, seal_temperature_K=453.15), params)
    assert cold[0][3] == pytest.approx(0.7 * 20e-6 * 0.011, rel=1e-12)
    assert cold[3][3] == pytest.approx(0.5 * 30e-6 * 2 * flank, rel=1e-12)
    assert hot[0][3] == pytest.approx(0.7 * 20e-6 * (1 - 0.4 * 1.5) * 0.011, rel=1e-12)
    assert hot[3][3] == pytest.approx(0.5 * 30e-6 * (1 - 0.2 * 1.5) * 2 * flank, rel=1e-12)
    # no closure without a seal temperature (a cold machine), and never below 5 % of the cold gap
    assert leakage_paths(WANKEL, params)[3][3] == pytest.approx(cold[3][3], rel=1e-12)
    shut = leakage_paths(replace(WANKEL, seal_temperature_K=453.15), {**params, "side_closure_per_100K": 0.6,
                                                                     "side_gap_m": 30e-6})
    assert shut[3][3] == pytest.approx(0.5 * 30e-6 * 0.1 * 2 * flank, rel=1e-12)
    very_hot = leakage_paths(replace(WANKEL, seal_temperature_K=700.0), {**params, "side_closure_per_100K": 0.6})
    assert very_hot[3][3] == pytest.approx(0.5 * 30e-6 * 0.05 * 2 * flank, rel=1e-12)


def test_piston_paths_by_hand():
    d = LEAKAGE_PARAMS
    uni = leakage_paths(piston(MachineKind.UNIFLOW, 0.0165))
    assert [p[0] for p in uni] == ["blowby", "inlet_seat_leak"]
    assert uni[0][1:3] == (0, "exhaust")
    assert uni[0][3] == pytest.approx(d["Cd_ring"].value * d["ring_gap_m"].value * math.pi * 0.0165,
                                      rel=1e-12)
    assert uni[1][1:3] == ("supply", 0)
    assert uni[1][3] == pytest.approx(seat_leakage_area({}), rel=1e-12)
    cf = leakage_paths(piston(MachineKind.COUNTERFLOW, 0.019), {"ring_gap_m": 10e-6})
    assert [p[0] for p in cf] == ["blowby", "inlet_seat_leak", "exhaust_seat_leak"]
    # a port inlet has no seat; a zero seat gap drops the path
    assert [p[0] for p in leakage_paths(piston(MachineKind.UNIFLOW, 0.0165), {"inlet": "port"})] == ["blowby"]
    assert [p[0] for p in leakage_paths(piston(MachineKind.UNIFLOW, 0.0165), {"seat_gap_m": 0.0})] == ["blowby"]


def test_out_of_range_and_unknown_refused():
    with pytest.raises(InputError, match="apex_gap_m"):
        leakage_paths(WANKEL, {"apex_gap_m": 1e-3})
    with pytest.raises(InputError, match="apex_gap"):
        leakage_paths(WANKEL, {"apex_gap": 1e-5})
    # a user machine lists its own paths; a piston machine without a bore cannot have blow-by
    assert leakage_paths(MachineInfo(MachineKind.USER, 1, 2 * math.pi, 1e-6)) == []
    with pytest.raises(InputError, match="leakage"):
        leakage_paths(MachineInfo(MachineKind.UNIFLOW, 1, 2 * math.pi, 1e-6))


def test_viscous_gap_cd_is_small_for_long_tight_gaps():
    # 5 um gap, 8 mm land, 10 bar -> 1.2 bar steam-like gas: Poiseuille flow is a few % of the orifice's
    cd = viscous_gap_cd(5e-6, 8e-3, 10e5, 1.2e5, 453.0, 461.5, 1.5e-5)
    assert 0.0 < cd < 0.2
    assert viscous_gap_cd(200e-6, 1e-4, 10e5, 1.2e5, 453.0, 461.5, 1.5e-5) == 1.0
    assert viscous_gap_cd(5e-6, 8e-3, 1e5, 2e5, 453.0, 461.5, 1.5e-5) == 0.0


@pytest.mark.slow  # ~20 s: the scipy reference steps slowly through the sqrt(dp) flow near equilibrium
def test_two_chambers_equalise_at_the_orifice_rate():
    from scipy.integrate import solve_ivp

    fl = get_fluid("nitrogen")
    CA = leakage_paths(WANKEL)[0][3]          # one apex seal, 0.7 * 15 um * 11 mm
    V = 0.2e-6
    p0a, p0b, T0 = 5e5, 1e5, 300.0
    R = 8.314462618 / 0.0280134
    k = CP.PropsSI("CP0MASS", "P", p0a, "T", T0, "Nitrogen") / CP.PropsSI("CVMASS", "P", 1e2, "T", T0, "Nitrogen")
    cv = R / (k - 1)
    n = 720
    G_star = math.sqrt(k / R) * (2 / (k + 1)) ** ((k + 1) / (2 * (k - 1)))
    tau = V / (CA * math.sqrt(R * T0) * G_star * math.sqrt(R))   # ~ m / mdot
    # choked most of the way, the flow equalises the chambers in about half of tau: one cycle of 0.3 tau ends
    # inside the transient, the traced second cycle runs through the equalisation (and the reference
    # integrator does not crawl along the sqrt(dp) equilibrium for tens of seconds)
    t_end = 0.3 * tau
    omega = 2 * math.pi / t_end
    mach = machine_arrays(n_ch=2, n_grid=n, omega=omega, V=V, paths=[(0, 1)], CA=CA)
    sa, sb = fl.state_pT(p0a, T0), fl.state_pT(p0b, T0)
    f = lambda d: float(np.asarray(d))  # noqa: E731
    ma, mb = f(sa["rho"]) * V, f(sb["rho"]) * V
    y0 = np.array([ma, mb, ma * f(sa["u"]), mb * f(sb["u"]), 0.0, 0.0])
    # one untraced cycle (t = 0 .. t_end); with traces solve_cycles records a second cycle (below)
    res = solve_cycles(fl.table, mach, y0, [], [], 1.0, f(sa["rho"]), abs(f(sa["u"])) + 1e5,
                       SolverSettings(rtol=1e-9, max_cycles=1), traces=False)
    y1 = res.y_end
    # mass bookkeeping: what left a went through the path into b
    assert res.path_mass_kg[0] == pytest.approx(ma - y1[0], rel=1e-9)
    assert y1[0] + y1[1] == pytest.approx(ma + mb, rel=1e-12)

    def rhs(t, y):
        m1, U1, m2, U2 = y
        T1, T2 = U1 / (m1 * cv), U2 / (m2 * cv)
        p1, p2 = m1 * R * T1 / V, m2 * R * T2 / V
        if p1 >= p2:
            up_p, up_T, dn, sgn = p1, T1, p2, 1.0
        else:
            up_p, up_T, dn, sgn = p2, T2, p1, -1.0
        pr = max(dn / up_p, (2 / (k + 1)) ** (k / (k - 1)))
        G = up_p / math.sqrt(R * up_T) * math.sqrt(2 * k / (k - 1) * (pr ** (2 / k) - pr ** ((k + 1) / k)))
        md = sgn * CA * G
        h_up = k * cv * up_T
        return [-md, -md * h_up, md, md * h_up]

    sol = solve_ivp(rhs, (0, t_end), [ma, ma * cv * T0, mb, mb * cv * T0], rtol=1e-10, atol=1e-14,
                    dense_output=True)
    # end state of the solver's cycle vs the reference
    ref = sol.sol(t_end)
    pa_ref = ref[0] * R * (ref[1] / (ref[0] * cv)) / V
    pb_ref = ref[2] * R * (ref[3] / (ref[2] * cv)) / V
    pa, _, _ = fl.pTx(np.array([y1[0] / V]), np.array([y1[2] / y1[0]]))
    pb, _, _ = fl.pTx(np.array([y1[1] / V]), np.array([y1[3] / y1[1]]))
    assert pa_ref / p0a < 0.8, "the test must move the pressures substantially"
    assert pb_ref / pa_ref < 0.9, "the first cycle must end inside the transient"
    assert pa[0] == pytest.approx(pa_ref, rel=5e-3)
    assert pb[0] == pytest.approx(pb_ref, rel=5e-3)
    # the traced run: initial mass flow against the nozzle formula, pressure histories against scipy
    res2 = solve_cycles(fl.table, mach, y0, [], [], 1.0, f(sa["rho"]), abs(f(sa["u"])) + 1e5,
                        SolverSettings(rtol=1e-9, max_cycles=1, out_step_deg=3.0), traces=True)
    t = res2.theta / omega + t_end        # recorded = second cycle
    sol2 = solve_ivp(rhs, (0, 2 * t_end), [ma, ma * cv * T0, mb, mb * cv * T0], rtol=1e-10, atol=1e-14,
                     t_eval=t)
    pa_r = sol2.y[0] * R * (sol2.y[1] / (sol2.y[0] * cv)) / V
    pb_r = sol2.y[2] * R * (sol2.y[3] / (sol2.y[2] * cv)) / V
    assert np.max(np.abs(res2.states[:, 0, 0] / pa_r - 1)) < 5e-3
    assert np.max(np.abs(res2.states[:, 1, 0] / pb_r - 1)) < 5e-3
    # t = 0 flow of the first cycle: choked nozzle formula
    md0 = CA * p0a * math.sqrt(k / (R * T0)) * (2 / (k + 1)) ** ((k + 1) / (2 * (k - 1)))
    md_ref0 = -rhs(0.0, [ma, ma * cv * T0, mb, mb * cv * T0])[0]
    assert md_ref0 == pytest.approx(md0, rel=2e-3)   # the reference starts from the real-gas mass (Z ~ 0.999)
    # the solver's flow at t = 0: the mass through the path in a cycle 2000 times shorter (0.015 % of
    # the relaxation time: the choked flow falls by < 0.01 % in it) against the formula
    res3 = solve_cycles(fl.table, mach._replace(omega=omega * 2000.0), y0, [], [], 1.0, f(sa["rho"]),
                        abs(f(sa["u"])) + 1e5, SolverSettings(rtol=1e-9, max_cycles=1), traces=False)
    dt = 2 * math.pi / (omega * 2000.0)
    assert res3.path_mass_kg[0] / dt == pytest.approx(md0, rel=5e-3)
