"""The exhaust line between expander and SQA (validation/sqa_line.py, compare.sqa_quality) against an energy balance
computed here with CoolProp: h1 = h_exhaust - UA (T_sat(p) - T_amb) / mdot, x = (h1 - h_f) / (h_g - h_f) at p.
Tolerance: the property table's 1e-6 relative on h (2e-5 on x, as tests/test_sqa_quality.py)."""
from __future__ import annotations

from types import SimpleNamespace

import CoolProp.CoolProp as CP
import pytest

from expander_sim.validation import data, sqa_line
from expander_sim.validation.compare import exhaust_dryness, sqa_quality

P = 1.14e5     # the Wankel solenoid series' exhaust pressure [Pa]
T_AMB = 293.0  # operating_conditions.csv T_ambient_K


def _res(h, mdot=1.0e-3, p=P, T_amb=T_AMB):
    return SimpleNamespace(h_exhaust_J_kg=h, fluid="steam", p_exhaust_Pa=p, mass_flow_kg_s=mdot, T_ambient_K=T_amb)


@pytest.mark.parametrize("ua,mdot,x_exh", [(0.5, 0.8e-3, 0.99), (1.0, 1.37e-3, 1.02), (2.0, 0.435e-3, 0.95)])
def test_sqa_reading_is_the_energy_balance_of_the_line(ua, mdot, x_exh):
    h_f, h_g = (CP.PropsSI("H", "P", P, "Q", q, "Water") for q in (0.0, 1.0))
    T_sat = CP.PropsSI("T", "P", P, "Q", 1.0, "Water")
    h = h_f + x_exh * (h_g - h_f)  # above 1: superheated by its enthalpy
    h1 = h - ua * (T_sat - T_AMB) / mdot
    assert sqa_quality(_res(h, mdot), ua) == pytest.approx((h1 - h_f) / (h_g - h_f), abs=2e-5)


def test_no_line_is_the_exhaust_and_no_flow_no_reading():
    h = CP.PropsSI("H", "P", P, "Q", 0.97, "Water")
    assert sqa_quality(_res(h), 0.0) == pytest.approx(exhaust_dryness(_res(h)), abs=1e-12)
    assert sqa_quality(_res(h, mdot=0.0), 1.0) is None
    assert sqa_quality(_res(None), 1.0) is None


def test_profiled_ua_is_the_least_squares_one_and_stays_in_its_range():
    k = [0.010, 0.020, 0.015, 0.008]
    x = [0.99, 1.01, 1.00, 0.985]
    ua_true = 1.3
    meas = [xi - ua_true * ki for xi, ki in zip(x, k)]
    w = [1.0, 2.0, 0.5, 1.0]
    assert sqa_line.profile_ua(x, k, meas, w, 0.1, 3.0) == pytest.approx(ua_true, rel=1e-12)
    # noisy: the weighted normal equation's solution, checked against a brute-force minimum
    meas = [m + d for m, d in zip(meas, (0.004, -0.003, 0.002, -0.001))]
    ua = sqa_line.profile_ua(x, k, meas, w, 0.1, 3.0)
    cost = lambda u: sum((wi * (xi - u * ki - mi)) ** 2 for xi, ki, mi, wi in zip(x, k, meas, w))  # noqa: E731
    assert all(cost(ua) <= cost(ua + d) for d in (-1e-3, 1e-3))
    assert sqa_line.profile_ua(x, k, [xi - 9.0 * ki for xi, ki in zip(x, k)], w, 0.1, 3.0) == 3.0
    assert sqa_line.profile_ua(x, k, [xi + 9.0 * ki for xi, ki in zip(x, k)], w, 0.1, 3.0) == 0.1


def test_calibrated_ua_is_inside_its_range():
    lo, hi = sqa_line.bounds()
    assert lo < sqa_line.calibrated_ua() < hi


def test_the_line_carries_the_flow_it_is_given():
    # the same energy balance with the rig's weighed flow through the line in place of the run's own
    h_f, h_g = (CP.PropsSI("H", "P", P, "Q", q, "Water") for q in (0.0, 1.0))
    T_sat = CP.PropsSI("T", "P", P, "Q", 1.0, "Water")
    h, ua, rig = h_f + 1.01 * (h_g - h_f), 1.2, 0.9e-3
    h1 = h - ua * (T_sat - T_AMB) / rig
    assert sqa_quality(_res(h, mdot=0.45e-3), ua, line_flow=rig) == pytest.approx((h1 - h_f) / (h_g - h_f), abs=2e-5)


def test_rig_flow_is_the_sqa_runs_weighed_flow():
    rows = data.load_dryness()
    assert rows and all(r["mass_flow_g_s"] > 0 for r in rows)
    for r in rows:
        assert sqa_line.rig_flow({**r, "fluid": "steam", "p_supply_bar": 10}) == pytest.approx(1e-3 * r["mass_flow_g_s"])
    # the condenser-weighed flows of mass_flow.csv are the same runs' (App. Tables 2 and 4)
    for m in data.load_mass_flow(flag="m"):
        assert sqa_line.rig_flow(m) == pytest.approx(m["mass_flow_kg_s"], rel=1e-9)
    assert sqa_line.rig_flow({"machine": "wankel", "inlet": "port", "fluid": "steam", "p_supply_bar": 10, "rpm": 200}) is None
