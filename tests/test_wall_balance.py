"""Wall thermal balance (expander_sim/losses/wall_balance.py) against independent references."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from expander_sim.losses import wall_balance as wb

# Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, 6th ed., Example 9.3: horizontal steam
# pipe, D = 0.1 m, surface 165 C, room air and walls 23 C, emissivity 0.85. Film 367 K; published
# Nu_D = 23.3, h = 7.29 W/m2/K, q'_conv = 325 W/m, q'_rad = 441 W/m, q' = 766 W/m.
EX93 = {"D": 0.1, "T_s": 438.15, "T_inf": 296.15, "eps": 0.85}


def test_churchill_chu_against_incropera_example_9_3():
    h = float(wb.h_natural_convection(EX93["T_s"], EX93["T_inf"], EX93["D"]))
    dT = EX93["T_s"] - EX93["T_inf"]
    q_conv = h * math.pi * EX93["D"] * dT
    assert h == pytest.approx(7.29, rel=0.02)
    assert q_conv == pytest.approx(325.0, rel=0.02)


def test_radiation_against_incropera_example_9_3():
    h_r = float(wb.h_radiation(EX93["T_s"], EX93["T_inf"], EX93["eps"]))
    q_rad = h_r * math.pi * EX93["D"] * (EX93["T_s"] - EX93["T_inf"])
    assert q_rad == pytest.approx(441.0, rel=0.01)
    # the linearised coefficient is exact: eps sigma (T_s^4 - T_inf^4) per unit area
    assert h_r * (EX93["T_s"] - EX93["T_inf"]) == pytest.approx(
        EX93["eps"] * 5.670374419e-8 * (EX93["T_s"] ** 4 - EX93["T_inf"] ** 4), rel=1e-12)


def test_churchill_chu_conduction_limit():
    # Ra -> 0: Nu -> 0.60^2 (the correlation's pure-conduction floor)
    assert float(wb.nusselt_churchill_chu(0.0, 0.7)) == pytest.approx(0.36, rel=1e-12)


def test_air_properties_against_coolprop():
    CP = pytest.importorskip("CoolProp.CoolProp")
    for T in (250.0, 300.0, 350.0, 400.0, 450.0, 500.0):
        nu, k, pr = (float(v) for v in wb.air_properties(T))
        rho = CP.PropsSI("D", "T", T, "P", 101325.0, "Air")
        assert nu == pytest.approx(CP.PropsSI("V", "T", T, "P", 101325.0, "Air") / rho, rel=0.02)
        assert k == pytest.approx(CP.PropsSI("L", "T", T, "P", 101325.0, "Air"), rel=0.025)
        assert pr == pytest.approx(CP.PropsSI("PRANDTL", "T", T, "P", 101325.0, "Air"), rel=0.03)


def test_ambient_loss_sign_and_growth():
    outer = {"outer_area_m2": 0.02, "outer_diameter_m": 0.036, "emissivity": 0.2, "UA_mount_W_K": 0.1}
    T = np.array([273.15, 293.15, 333.15, 393.15, 453.15])
    q = wb.ambient_loss_W(T, 293.15, outer)
    assert q[0] < 0 and q[1] == 0.0
    assert np.all(np.diff(q) > 0)
    # the effective conductance grows with the temperature difference (free convection ~ dT^1/4, radiation ~ T^3)
    assert q[4] / (T[4] - 293.15) > q[2] / (T[2] - 293.15)


def test_solver_closes_an_analytic_balance():
    # a fake machine whose gas-side heat is linear in the wall temperature: Q_gas = G (T_g - T_w); the
    # ambient loss is linear too: the root is T_w = (G T_g + Q_f + UA T_a) / (G + UA)
    G, T_g, Q_f, UA, T_a = 8.0, 430.0, 10.0, 0.3, 293.15
    calls = []

    def simulate(T_w, warm):
        calls.append(warm)
        return SimpleNamespace(q=G * (T_g - T_w))

    sol = wb.solve_wall_balance(simulate, lambda r, T: (r.q, Q_f, None), lambda T: UA * (T - T_a),
                                T_guess=393.0, T_lo=253.0, T_hi=493.0, tol_W=1e-6, rel_tol=0.0)
    assert sol.T_wall_K == pytest.approx((G * T_g + Q_f + UA * T_a) / (G + UA), abs=1e-6)
    assert abs(sol.residual_W) <= 1e-6
    assert calls[0] is None and all(c is not None for c in calls[1:])  # warm start from the previous solve


def test_solver_finds_a_root_outside_the_first_range():
    sol = wb.solve_wall_balance(lambda T, w: SimpleNamespace(q=5.0 * (250.0 - T)),
                                lambda r, T: (r.q, 0.0, None), lambda T: 0.2 * (T - 293.15),
                                T_guess=300.0, T_lo=280.0, T_hi=340.0, tol_W=1e-6, rel_tol=0.0)
    assert sol.T_wall_K == pytest.approx((5.0 * 250.0 + 0.2 * 293.15) / 5.2, abs=1e-5)


def test_machine_files_carry_the_outer_surface():
    from expander_sim.machine import load_machine

    for name in ("uniflow", "counterflow", "wankel"):
        outer = wb.outer_surface(load_machine(name).data)
        assert 0.005 < outer["outer_area_m2"] < 0.05
        assert 0.0 < outer["emissivity"] <= 1.0


def test_run_case_balance_closes_and_T_wall_still_imposes():
    from expander_sim.api import run_case

    kw = dict(geometry="uniflow", fluid="steam", p_supply=10e5, rpm=300.0, inlet="solenoid", p_exhaust=1.48e5)
    r = run_case(**kw).to_dict()
    t_cycle = 2 * math.pi / (300.0 * 2 * math.pi / 60.0)
    q_gas = r["heat_to_wall_J"] / t_cycle
    q_fric = r["torque_friction_Nm"] * 300.0 * 2 * math.pi / 60.0
    from expander_sim.machine import load_machine

    q_amb = float(wb.ambient_loss_W(r["T_wall_K"], wb.T_AMBIENT_DEFAULT_K,
                                    wb.outer_surface(load_machine("uniflow").data)))
    assert r["wall_heat_gas_W"] == pytest.approx(q_gas, rel=1e-9)
    assert r["wall_heat_friction_W"] == pytest.approx(q_fric, rel=1e-9)
    assert r["wall_heat_ambient_W"] == pytest.approx(q_amb, rel=1e-9)
    assert abs(q_gas + q_fric - q_amb) <= 0.3 + 0.005 * (abs(q_gas) + q_fric)
    # a hot uninsulated wall loses heat to the room, so it sits between the room and the supply steam
    assert wb.T_AMBIENT_DEFAULT_K < r["T_wall_K"] < 453.03
    fixed = run_case(T_wall=393.0, **kw)
    assert fixed.T_wall_K == 393.0 and fixed.wall_heat_gas_W is None
    from expander_sim.fluids import get_fluid
    from expander_sim.losses.wall_params import default_wall_temperature

    steam = get_fluid("steam")
    T_default = default_wall_temperature(steam, 10e5, 1.48e5, float(steam.T_sat(10e5)))
    assert run_case(wall="fixed", **kw).T_wall_K == pytest.approx(T_default, rel=1e-9)


def test_latent_heat_of_the_film_against_the_steam_tables():
    # the price of a cycle's film change in the between-cycles wall balance: h_fg of water at 100 C is
    # 2256.4 kJ/kg and at 150 C 2113.8 kJ/kg (IAPWS-IF97 saturation tables); nitrogen has no film
    from expander_sim.fluids import get_fluid
    from expander_sim.fluids.transport import latent_heat

    steam = get_fluid("steam")
    assert latent_heat(steam, 373.15) == pytest.approx(2256.4e3, rel=3e-3)
    assert latent_heat(steam, 423.15) == pytest.approx(2113.8e3, rel=3e-3)
    assert latent_heat(get_fluid("nitrogen"), 300.0) == 0.0


def test_a_zero_outer_diameter_is_refused_and_a_zero_area_is_an_insulated_surface():
    """The diameter is the natural-convection correlation's length: 0 divided by zero and ended in a T-wall
    error the user never typed (an API probe, twenty-first session)."""
    import pytest

    from expander_sim.errors import InputError

    sec = {"outer_area_m2": 0.02, "outer_diameter_m": 0.036, "emissivity": 0.2, "UA_mount_W_K": 0.1}
    for d in (0.0, -0.0):
        with pytest.raises(InputError) as e:
            wb.outer_surface({"wall_balance": {**sec, "outer_diameter_m": d}})
        assert e.value.field.endswith("wall_balance.outer_diameter_m")
    outer = wb.outer_surface({"wall_balance": {**sec, "outer_area_m2": 0.0}})
    assert wb.ambient_loss_W(400.0, 300.0, outer) == pytest.approx(0.1 * 100.0)  # the mount's conductance alone
