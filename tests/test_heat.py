"""Wall heat transfer and condensation against hand-computed values, analytic and independent references.

Tolerances (stated here, not widened to pass):
- correlations against hand-computed values (arithmetic in the comments): 1e-3 relative;
- hook: never NaN over a grid of states, film never driven negative (mdot_cond >= 0 at m_film = 0);
- sealed rigid nitrogen chamber, constant h: T(t) within 0.3 % of |T0 - T_w| of the lumped analytic
  T_w + (T0 - T_w) exp(-h A t / (m c_v)) (c_v from CoolProp at the mean temperature; the real gas's c_v
  varies by about 0.4 % over 300-400 K);
- sealed rigid chamber with the Woschni correlation: T(t) within 0.05 K of a scipy solve_ivp of
  dU/dt = h(p, T) A (T_w - T) with h re-implemented here and the state from the same property table;
- energy closes with wall heat and with condensation: conservation_energy_rel < 1e-9 (round-off);
- condensation and re-evaporation in a sealed steam chamber: water mass (gas + film) constant to 1e-12
  relative, the film grows to > 1 % of the water and re-evaporates to < 5 % of its peak, energy closes
  to 1e-9 of the wall heat;
- losses off (model 0, or any correlation with multiplier 0 on a dry gas): cycle work bit-identical to
  the loss-free solver.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from expander_sim.fluids import get_fluid
from expander_sim.errors import InputError
from expander_sim.fluids.transport import liquid_enthalpy, saturation_fit, transport_fit
from expander_sim.geometry.info import MachineInfo, MachineKind
from expander_sim.losses import correlations as C
from expander_sim.losses import wall as W
from expander_sim.losses.wall_params import MODEL_CONSTANTS, WALL_PARAMS, pack_wall_params, rows_at_wall_temperature
from expander_sim.solver.driver import SolverSettings, solve_cycles
from expander_sim.solver.kernel import MachineArrays
from factories import PISTON_V0, PISTON_VD, machine_arrays, piston_volume
from factories import piston_machine as _piston

CP = pytest.importorskip("CoolProp.CoolProp", reason="CoolProp is a declared dependency")

INFO = MachineInfo(MachineKind.UNIFLOW, 1, 2 * math.pi, 6.3e-6, bore_m=0.02, stroke_m=0.02)
INFO_WANKEL = MachineInfo(MachineKind.WANKEL, 3, 6 * math.pi, 4.97e-6, eccentricity_m=0.0029,
                          generating_radius_m=0.030, rotor_width_m=0.011)


def piston(bore: float, stroke: float) -> MachineInfo:
    return MachineInfo(MachineKind.UNIFLOW, 1, 2 * math.pi, math.pi * bore ** 2 / 4 * stroke, bore_m=bore,
                       stroke_m=stroke)


# ------------------------------------------------------------------------------------ correlations
def test_woschni_hand_value():
    # 3.26 * 0.1^-0.2 * (1000 kPa)^0.8 * 500^-0.55 * 10^0.8
    # = 3.26 * 1.584893 * 251.1886 * 0.0327748 * 6.309573 = 268.40 W/m2/K
    assert C.woschni_h(1e6, 500.0, 0.1, 10.0, 3.26) == pytest.approx(268.40, rel=1e-3)


def test_annand_hand_value():
    # Re = 5 * 1 * 0.02 / 1.5e-5 = 6666.7; Re^0.7 = 475.05; h = 0.49 * 475.05 * 0.03 / 0.02 = 349.16
    assert C.annand_h(5.0, 0.02, 1.0, 1.5e-5, 0.03, 0.49, 0.7) == pytest.approx(349.16, rel=1e-3)


def test_adair_hand_value():
    om = 2 * math.pi * 10.0                    # 600 rpm
    # at TDC (xi = 0): omega_g = 2 omega (1.04 + 1) = 256.354 rad/s
    og = C.adair_swirl(om, 0.0)
    assert og == pytest.approx(256.354, rel=1e-5)
    # at BDC (xi = 1): cos 2 theta = 1 again, half of it
    assert C.adair_swirl(om, 1.0) == pytest.approx(128.177, rel=1e-5)
    # mid-stroke: 1.04 - 1
    assert C.adair_swirl(om, 0.25) == pytest.approx(2 * om * (1.04 + 2 * 0.5 ** 2 - 1), rel=1e-12)
    # Re = 5 * 0.5 * 256.354 * 0.02^2 / 1.5e-5 = 17090.3; Re^0.8 = 2432.7; h = 0.053 * 1.5 * 2432.7 = 193.45
    assert C.adair_h(5.0, 0.02, og, 1.5e-5, 0.03, 1.0, 0.053, 0.8, 0.6) == pytest.approx(193.45, rel=1e-3)


def test_wankel_hand_value():
    # Re = 5 * 2 * 0.011 / 1.5e-5 = 7333.3; Re^0.8 = 1243.3; h = 0.035 * 1243.3 * 0.03 / 0.011 = 118.04
    assert C.wankel_h(5.0, 0.011, 2.0, 1.5e-5, 0.03, 0.035, 0.8) == pytest.approx(118.04, rel=1e-3)


def test_nusselt_film_hand_value_supports_the_condensation_range():
    # steam at 1 atm on a 20 mm wall 10 K colder (Incropera Table A.6 liquid properties at 373 K):
    # h'_fg = 2.257e6 + 0.68 * 4217 * 10 = 2.2857e6;
    # [9.80665 * 958.4 * 957.8 * 0.679^3 * 2.2857e6 / (2.79e-4 * 0.02 * 10)]^0.25 = 18432 -> * 0.943 = 17382
    h = C.nusselt_film_h(958.4, 0.5955, 2.257e6, 0.679, 2.79e-4, 4217.0, 0.02, 10.0)
    assert h == pytest.approx(17382.0, rel=1e-3)
    lo, hi = WALL_PARAMS["h_cond"].range
    assert lo <= h <= hi


def test_constants_table_has_ranges_and_references():
    for model, consts in MODEL_CONSTANTS.items():
        for k, d in consts.items():
            lo, hi = d.range
            assert lo <= d.value <= hi, (model, k)
            assert d.source, (model, k)
    for k, d in WALL_PARAMS.items():
        lo, hi = d.range
        assert d.value is None or lo <= d.value <= hi, k


def test_out_of_range_constants_are_refused():
    fl = get_fluid("nitrogen")
    with pytest.raises(ValueError):
        pack_wall_params("annand", fl, INFO, 350.0, 1.0, constants={"a": 1.5})
    with pytest.raises(ValueError):
        pack_wall_params("woschni", fl, INFO, 350.0, 5.0)
    with pytest.raises(ValueError):
        pack_wall_params("nonsense", fl, INFO, 350.0, 1.0)
    # a model the machine cannot feed is an input error naming the flag, not a KeyError
    with pytest.raises(InputError, match="heat-model.*needs a Wankel machine"):
        pack_wall_params("wankel", fl, INFO, 350.0, 1.0)
    with pytest.raises(InputError, match="heat-model.*bore"):
        pack_wall_params("woschni", fl, MachineInfo(MachineKind.USER, 1, 2 * math.pi, 1e-6), 350.0, 1.0)


# ------------------------------------------------------------------------------------ fits
def test_saturation_and_transport_fits_against_coolprop():
    fl = get_fluid("steam")
    fit = saturation_fit(fl)
    cT = np.asarray(fit["inv_T_sat"])[::-1]
    cH = np.asarray(fit["h_v"])[::-1]
    for p in (0.3e5, 1.2e5, 10e5, 40e5):
        L = math.log(p / 1e5)
        assert 1 / np.polyval(cT, L) == pytest.approx(CP.PropsSI("T", "P", p, "Q", 1, "Water"), abs=0.05)
        assert np.polyval(cH, L) == pytest.approx(CP.PropsSI("H", "P", p, "Q", 1, "Water"), rel=1e-3)
    tr = transport_fit(fl)
    mu = tr["mu"][0] * (450 / tr["T_ref"]) ** tr["mu"][1]
    assert mu == pytest.approx(CP.PropsSI("V", "T", 450, "P", 0.8e5, "Water"), rel=0.05)
    assert liquid_enthalpy(fl, 400.0) == pytest.approx(CP.PropsSI("H", "T", 400, "Q", 0, "Water"), rel=2e-3)


# ------------------------------------------------------------------------------------ hook properties
@pytest.mark.parametrize("model", ["woschni", "annand", "adair", "wankel"])
def test_hook_finite_and_film_nonnegative(model):
    fl = get_fluid("steam")
    info = INFO_WANKEL if model == "wankel" else INFO
    m, par = pack_wall_params(model, fl, info, 410.0, 1.0, V_min=0.4e-6, V_swept=4.3e-6)
    assert par[W.P_COND] == 1.0
    for p in (1e3, 0.3e5, 1.2e5, 3e5, 10e5, 40e5, 1e8):
        for T in (250.0, 373.0, 453.0, 700.0):
            for mf in (0.0, 1e-12, 1e-6):
                for A in (0.0, 1e-3):
                    q, mc, hc, hf = W.wall_exchange(m, par, p, T, -1.0, 2.7e6, p / (461.5 * T), 2e-6, A,
                                                    62.8, mf)
                    assert all(math.isfinite(v) for v in (q, mc, hc, hf))
                    if mf == 0.0:
                        assert mc >= 0.0
    # evaporation goes to zero with the film, smoothly (rate / film bounded by 1 / tau)
    tau = par[W.P_TAU_E] / 62.8
    _, mc, _, _ = W.wall_exchange(m, par, 1.2e5, 400.0, -1.0, 2.7e6, 0.65, 2e-6, 1e-3, 62.8, 1e-15)
    assert -mc <= 1e-15 / tau * (1 + 1e-9) + 1e-15 * 62.8 / par[W.P_TAU_D]


def test_nitrogen_stays_dry():
    m, par = pack_wall_params("woschni", get_fluid("nitrogen"), INFO, 300.0, 1.0)
    assert par[W.P_COND] == 0.0
    q, mc, hc, hf = W.wall_exchange(m, par, 10e5, 250.0, -1.0, 2.5e5, 14.0, 2e-6, 1e-3, 62.8, 0.0)
    assert mc == 0.0 and q > 0.0


# ------------------------------------------------------------------------------------ sealed chambers
def rigid_machine(V: float, A: float, omega: float, model: int, par: np.ndarray, n: int = 720) -> MachineArrays:
    return machine_arrays(n_grid=n, omega=omega, V=V, A_wall=A, heat_model=model, heat_par=par)


def _run_rigid(fl, mach, p0, T0, V):
    """Two cycles from the initial state; the second is recorded (solve_cycles' final traced cycle)."""
    st = fl.state_pT(p0, T0)
    rho0, u0 = float(np.asarray(st["rho"])), float(np.asarray(st["u"]))
    y0 = np.array([rho0 * V, rho0 * V * u0, 0.0])
    res = solve_cycles(fl.table, mach, y0, [], [], 1.0, rho0, abs(u0) + 1e5,
                       SolverSettings(rtol=1e-9, max_cycles=1, out_step_deg=2.0), traces=True)
    return res, rho0, u0


def test_constant_h_relaxes_at_the_lumped_rate():
    fl = get_fluid("nitrogen")
    V, A, h, Tw, T0, p0 = 1e-5, 2e-3, 40.0, 400.0, 300.0, 1e5
    m_, par = pack_wall_params("constant", fl, INFO, Tw, 1.0, h_const=h)
    omega = 2 * math.pi / 0.06         # one "cycle" = 0.06 s, about half the relaxation time
    mach = rigid_machine(V, A, omega, m_, par)
    res, rho0, _ = _run_rigid(fl, mach, p0, T0, V)
    t = res.theta / omega + 2 * math.pi / omega     # the recorded cycle is the second one
    T = res.states[:, 0, 1]
    cv = CP.PropsSI("CVMASS", "T", 350.0, "P", 1.17e5, "Nitrogen")
    T_an = Tw + (T0 - Tw) * np.exp(-h * A * t / (rho0 * V * cv))
    assert T[-1] > T0 + 0.5 * (Tw - T0), "the test must relax the gas well toward the wall"
    assert np.max(np.abs(T - T_an)) < 3e-3 * (Tw - T0)


def test_woschni_rigid_chamber_matches_independent_ode():
    from scipy.integrate import solve_ivp

    fl = get_fluid("nitrogen")
    V, A, Tw, T0, p0 = 1e-5, 1e-2, 400.0, 300.0, 10e5
    mlt = 2.0
    m_, par = pack_wall_params("woschni", fl, INFO, Tw, mlt)
    omega = 40.0
    mach = rigid_machine(V, A, omega, m_, par)
    res, rho0, u0 = _run_rigid(fl, mach, p0, T0, V)
    m = rho0 * V
    w = 2.28 * INFO.stroke_m * omega / math.pi      # C1 * mean piston speed

    def h_ref(p, T):
        return mlt * 3.26 * INFO.bore_m ** -0.2 * (p / 1000.0) ** 0.8 * T ** -0.55 * w ** 0.8

    def f(t, y):
        pr = fl.props(np.array([rho0]), np.array([y[0] / m]))
        p, T = float(pr["p"][0]), float(pr["T"][0])
        return [h_ref(p, T) * A * (Tw - T)]

    t_cyc = 2 * math.pi / omega
    t = res.theta / omega + t_cyc                  # the recorded cycle is the second one
    sol = solve_ivp(f, (0, 2 * t_cyc), [m * u0], t_eval=t, rtol=1e-10, atol=1e-10)
    T_ref = fl.props(np.full(t.size, rho0), sol.y[0] / m)["T"]
    T = res.states[:, 0, 1]
    assert T[-1] - T0 > 0.3 * (Tw - T0)
    assert np.max(np.abs(T - T_ref)) < 0.05
    # the recorded wall heat of that cycle equals the internal energy it gained (rigid: no work)
    s0 = res.states[0, 0]
    U_start = m * (s0[3] - s0[0] / s0[5])
    assert res.heat_J[0] == pytest.approx(res.y_end[1] - U_start, rel=1e-6)


def piston_machine(fl, model: str, T_wall: float, multiplier: float, n: int = 1440, **kw):
    """The factories' piston machine with a 30 mm bore's wall area and the wall model ``model``."""
    _, V, _ = piston_volume(n)
    Vd, V0 = PISTON_VD, PISTON_V0
    bore = 0.03
    Ap = math.pi * bore ** 2 / 4
    A_wall = 2 * Ap + math.pi * bore * V / Ap
    states = {k: kw.pop(k) for k in ("p_sup", "p_ex", "T_sup") if k in kw}
    info = piston(bore, Vd / Ap)
    mdl, par = pack_wall_params(model, fl, info, T_wall, multiplier, V_min=V0, V_swept=Vd, **kw)
    return _piston(fl, n=n, A_wall=A_wall, heat_model=mdl, heat_par=par, **states)


@pytest.mark.parametrize("model", ["woschni", "annand", "adair"])
def test_energy_closes_with_wall_heat(model):
    fl = get_fluid("nitrogen")
    mach, y0, rho, h, dh = piston_machine(fl, model, 330.0, 3.0)
    res = solve_cycles(fl.table, mach, y0, [0], [1], dh, rho, abs(h) + dh,
                       SolverSettings(max_cycles=40), traces=False)
    assert abs(res.heat_J[0]) > 1e-4 * abs(res.work_J), "the wall must exchange heat in this test"
    assert abs(res.conservation_mass_rel) < 1e-9
    assert abs(res.conservation_energy_rel) < 1e-9
    if res.converged:
        assert abs(res.energy_balance_rel) <= SolverSettings().tol_energy


def test_energy_and_water_close_with_condensation_in_a_steam_machine():
    fl = get_fluid("steam")
    p_sup, p_ex = 10e5, 1.2e5
    T_sup = float(np.asarray(fl.T_sat(p_sup))) + 10.0
    mach, y0, rho, h, dh = piston_machine(fl, "woschni", 410.0, 1.0, p_sup=p_sup, p_ex=p_ex, T_sup=T_sup)
    res = solve_cycles(fl.table, mach, y0, [0], [1], dh, rho, abs(h) + dh,
                       SolverSettings(max_cycles=4), traces=False)
    assert res.film_max_kg[0] > 1e-3 * res.m_in_kg, "the cold wall must condense"
    assert abs(res.conservation_mass_rel) < 1e-9
    assert abs(res.conservation_energy_rel) < 1e-9


def test_condensate_conserved_through_condensation_and_reevaporation():
    """Sealed steam chamber from BDC: compressed above p_sat(T_w) (film grows), re-expanded (it boils off)."""
    fl = get_fluid("steam")
    n = 1440
    th = np.arange(n) * 2 * math.pi / n
    V_max, ratio = 20e-6, 3.0
    Vs = V_max * (1 - 1 / ratio)
    V = V_max - Vs / 2 * (1 - np.cos(th))
    dV = -Vs / 2 * np.sin(th)
    bore = 0.03
    Ap = math.pi * bore ** 2 / 4
    A_wall = 2 * Ap + math.pi * bore * V / Ap
    Tw = 415.0
    m_, par = pack_wall_params("woschni", fl, piston(bore, Vs / Ap), Tw, 1.0,
                               tau_drain_deg=0.0)
    mach = machine_arrays(omega=20.0, V=V, dV=dV, A_wall=A_wall, heat_model=m_, heat_par=par)
    p0, T0 = 1.5e5, 400.0                      # T_sat(1.5 bar) = 384 K < T_w: dry start
    st = fl.state_pT(p0, T0)
    rho0, u0 = float(np.asarray(st["rho"])), float(np.asarray(st["u"]))
    m0 = rho0 * V_max
    y0 = np.array([m0, m0 * u0, 0.0])
    settings = SolverSettings(rtol=1e-8, max_cycles=1)
    res = solve_cycles(fl.table, mach, y0, [], [], 1.0, rho0, abs(u0) + 1e5, settings, traces=False)
    y = res.y_end
    film_peak = res.film_max_kg[0]
    assert film_peak > 0.01 * m0, "the film must grow while compressed"
    assert y[2] < 0.05 * film_peak, "the film must re-evaporate during the re-expansion"
    # the boil-off rate -> m / tau_e keeps the film >= 0 in exact arithmetic; a Runge-Kutta step of that decay
    # lands on zero within the film's absolute tolerance (here 5e-18 kg below it at 4 degree steps; an outside review
    # saw -7.8e-14 kg on a counter-flow, against its tolerance there)
    film_atol = settings.atol_scale * settings.rtol * rho0 * V.max()
    assert y[2] >= -film_atol
    assert y[0] + y[2] == pytest.approx(m0, rel=1e-12)
    # energy: heat from the wall - boundary work = change of gas energy + enthalpy put into the film
    work, heat, film_h = y[3], y[4], y[5]
    resid = heat - work - (y[1] - m0 * u0) - film_h
    assert abs(resid) < 1e-9 * max(abs(heat), abs(work))


# ------------------------------------------------------------------------------------ losses off
def test_losses_off_is_bit_identical_to_loss_free_solver():
    fl = get_fluid("nitrogen")
    mach0, y0, rho, h, dh = piston_machine(fl, "none", 330.0, 1.0)
    r0 = solve_cycles(fl.table, mach0, y0, [0], [1], dh, rho, abs(h) + dh, SolverSettings(max_cycles=5),
                      traces=False)
    zero = mach0._replace(heat_model=np.zeros(1, dtype=np.int64), heat_par=np.zeros((1, W.N_PAR)))
    r1 = solve_cycles(fl.table, zero, y0, [0], [1], dh, rho, abs(h) + dh, SolverSettings(max_cycles=5),
                      traces=False)
    mach2, *_ = piston_machine(fl, "woschni", 330.0, 0.0)
    r2 = solve_cycles(fl.table, mach2, y0, [0], [1], dh, rho, abs(h) + dh, SolverSettings(max_cycles=5),
                      traces=False)
    assert r0.work_J == r1.work_J == r2.work_J
    assert r0.m_in_kg == r1.m_in_kg == r2.m_in_kg
    assert np.array_equal(r0.y_end, r2.y_end)
    assert r2.heat_J[0] == 0.0


@pytest.mark.parametrize("geometry,fluid,inlet,losses", [
    ("wankel", "steam", "solenoid", "all"), ("uniflow", "steam", "solenoid", "all"),
    ("uniflow", "nitrogen", "solenoid", "all"), ("counterflow", "steam", None, "all"),
    ("uniflow", "steam", "solenoid", "condensation"), ("uniflow", "steam", "solenoid", "leakage")])
def test_rows_moved_to_another_wall_temperature_are_the_rows_packed_there(geometry, fluid, inlet, losses):
    # the wall balance moves a case's rows to each temperature it tries (assemble.with_wall) instead of packing
    # them again: every number must be what packing at that temperature gives
    from expander_sim.assemble import assemble

    for T_a, T_b in ((393.15, 431.7), (303.15, 288.0)):
        base = assemble(geometry=geometry, fluid=fluid, inlet=inlet, rpm=300.0, T_wall=T_a, losses=losses)
        there = assemble(geometry=geometry, fluid=fluid, inlet=inlet, rpm=300.0, T_wall=T_b, losses=losses)
        moved = rows_at_wall_temperature(base.mach.heat_model, base.mach.heat_par, base.fluid, T_b)
        assert np.array_equal(base.mach.heat_model, there.mach.heat_model)
        assert np.array_equal(moved, there.mach.heat_par)
        assert not np.shares_memory(moved, base.mach.heat_par)
    if losses == "leakage":  # no wall model: nothing depends on the wall, nothing to check (as packing)
        assert not base.mach.heat_par.any()
        return
    with pytest.raises(InputError, match="T-wall"):
        rows_at_wall_temperature(base.mach.heat_model, base.mach.heat_par, base.fluid, -1.0)


def test_a_refused_heat_model_offers_every_model_the_machine_takes():
    """A Wankel takes its own model and Adair's (no dimensions needed): a refused Woschni offered 'wankel' alone,
    though adair runs (an outside probe); a piston machine is offered its three."""
    from expander_sim.api import run_case
    from expander_sim.assemble import assemble
    from expander_sim.errors import InputError
    from expander_sim.losses.wall_params import check_model

    for machine, bad, offered in (("wankel", "woschni", "use wankel or adair"),
                                  ("uniflow", "wankel", "use woschni or annand or adair")):
        with pytest.raises(InputError) as ei:
            run_case(geometry=machine, fluid="nitrogen", heat_model=bad)
        assert ei.value.field == "heat-model" and offered in str(ei.value)
    assert check_model("adair", assemble(geometry="wankel", fluid="nitrogen").sm.info) == "adair"


def test_the_constant_model_takes_its_coefficient_from_the_machine_file(tmp_path, monkeypatch):
    """heat_model = "constant" was offered but its h_const could be given nowhere a run reads (an outside probe:
    'h_const: None is not allowed'): it is the machine file's [calibration.h_const], and without one the message
    says so."""
    from factories import data_root_copy

    from expander_sim.api import run_case
    from expander_sim.errors import InputError

    root = data_root_copy(tmp_path, monkeypatch, {"geometries/uniflow.toml": ('heat_model = "woschni"',
                                                                              'heat_model = "constant"')})
    f = root / "geometries" / "uniflow.toml"
    text = f.read_text()
    kw = dict(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=300.0, T_wall=400.0)
    with pytest.raises(InputError, match=r"\[calibration.h_const\]"):
        run_case(**kw)
    heat = {}
    for h in (300.0, 600.0):
        f.write_text(text.replace("[calibration.h_cond]", f"[calibration.h_const]\nvalue = {h}\nmin = 0.0\n"
                                  "max = 1000.0\nsource = \"test\"\n\n[calibration.h_cond]", 1))
        heat[h] = run_case(**kw).heat_to_wall_J
    # a wall hotter than the gas heats it, the more so the larger h
    assert heat[300.0] < 0.0 and heat[600.0] < heat[300.0]


# ------------------------------------------------------------------------------------ the Wankel's rotor flank
def test_an_adiabatic_part_of_the_wall_takes_its_share_of_the_exchange_and_not_of_the_length_scale():
    """Heat and condensation are linear in the exchanging area A_wall - A_adiabatic; the correlation's hydraulic
    diameter 4V/A stays the whole wetted area's, so h itself is unchanged."""
    fl = get_fluid("steam")
    A, a = 1.7e-3, 0.6e-3
    m, par = pack_wall_params("wankel", fl, INFO_WANKEL, 400.0, 1.0)
    _, par_a = pack_wall_params("wankel", fl, INFO_WANKEL, 400.0, 1.0, A_adiabatic=a)
    assert par_a[W.P_A_ADIA] == a and par[W.P_A_ADIA] == 0.0
    for p, T, x, h in ((10e5, 453.0, -1.0, 2.78e6),      # condensing on the 400 K housing
                       (1.2e5, 420.0, -1.0, 2.76e6)):    # dry, the gas hotter than the wall
        rho = p / (461.5 * T)
        q, mc, _, _ = W.wall_exchange(m, par, p, T, x, h, rho, 4e-6, A, 62.8, 0.0)
        q_a, mc_a, _, _ = W.wall_exchange(m, par_a, p, T, x, h, rho, 4e-6, A, 62.8, 0.0)
        assert q != 0.0
        assert q_a == pytest.approx(q * (A - a) / A, rel=1e-12)
        assert mc_a == pytest.approx(mc * (A - a) / A, rel=1e-12, abs=1e-30)
    # a film boiling off: the boil-off rate is limited by the film (not linear in the area), and less for less area
    q, mc, _, _ = W.wall_exchange(m, par, 1.2e5, 380.0, 0.97, 2.62e6, 0.7, 4e-6, A, 62.8, 1e-7)
    q_a, mc_a, _, _ = W.wall_exchange(m, par_a, 1.2e5, 380.0, 0.97, 2.62e6, 0.7, 4e-6, A, 62.8, 1e-7)
    assert 0.0 < q_a < q and mc < mc_a < 0.0
    assert W.convective_h(m, par_a, 10e5, 453.0, 2.6, 4e-6, A, 62.8) == W.convective_h(m, par, 10e5, 453.0, 2.6,
                                                                                       4e-6, A, 62.8)
    with pytest.raises(InputError, match="A_adiabatic"):
        pack_wall_params("wankel", fl, INFO_WANKEL, 400.0, 1.0, A_adiabatic=-1e-4)


def test_the_wankel_rotor_flank_is_adiabatic_where_its_file_says_so(tmp_path, monkeypatch):
    """losses.rotor_flank = "adiabatic" (the shipped Wankel's; "wall" the housing's node): each chamber's flank (its arc x the rotor width, the part of
    chamber_wall_area that is not housing) exchanges nothing; the cycle still balances, less heat goes to the wall,
    and a value other than wall / adiabatic is refused naming the key."""
    from factories import data_root_copy

    from expander_sim.api import run_case
    from expander_sim.assemble import assemble
    from expander_sim.geometry import wankel as wk

    kw = dict(geometry="wankel", inlet="port", fluid="steam", p_supply=10e5, rpm=600.0, T_wall=400.0)
    case = assemble(**kw)  # the shipped file's flank is adiabatic (since the twenty-third session)
    adiabatic = run_case(**kw)
    root = data_root_copy(tmp_path, monkeypatch, {"geometries/wankel.toml": (
        'rotor_flank = "adiabatic"', 'rotor_flank = "wall"')})
    wall = run_case(**kw)
    assert assemble(**kw).mach.heat_par[0, W.P_A_ADIA] == 0.0
    i = case.sm.info
    e, R, B = i.eccentricity_m, i.generating_radius_m, i.rotor_width_m
    th = np.linspace(0.0, 6 * math.pi, 7)
    housing = np.array([B * (wk.housing_arc(wk.trailing_apex_beta(t, 0) + 2 * math.pi / 3, e, R)
                             - wk.housing_arc(wk.trailing_apex_beta(t, 0), e, R))
                        + 2 * wk.chamber_volume(t, 0, e, R, B) / B for t in th])
    flank = wk.chamber_wall_area(th, 0, e, R, B) - housing
    assert np.allclose(case.mach.heat_par[:, W.P_A_ADIA], flank[0]) and np.allclose(flank, flank[0])
    assert adiabatic.converged
    assert abs(adiabatic.conservation_energy_rel) < 1e-9
    assert abs(adiabatic.heat_to_wall_J) < abs(wall.heat_to_wall_J)
    f = root / "geometries" / "wankel.toml"
    f.write_text(f.read_text().replace('rotor_flank = "wall"', 'rotor_flank = "cold"'))
    with pytest.raises(InputError, match="losses.rotor_flank"):
        run_case(**kw)
    u = root / "geometries" / "uniflow.toml"  # a piston has no rotor
    u.write_text(u.read_text().replace('heat_model = "woschni"', 'heat_model = "woschni"\nrotor_flank = "adiabatic"'))
    with pytest.raises(InputError, match="rotor_flank"):
        run_case(geometry="uniflow", fluid="steam", rpm=300.0)
