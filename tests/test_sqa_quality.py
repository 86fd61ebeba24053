"""The validation's exhaust dryness as the SQA defines it (compare.exhaust_dryness) against CoolProp: x = (h - h_f) /
(h_g - h_f) at the exhaust pressure, continuous through x = 1 (tolerance: the property table's 1e-6 relative)."""
from __future__ import annotations

from types import SimpleNamespace

import CoolProp.CoolProp as CP
import pytest

from expander_sim.validation.compare import exhaust_dryness

P = 1.14e5  # the Wankel solenoid series' SQA pressure [Pa]


def _res(h, fluid="steam", p=P):
    return SimpleNamespace(h_exhaust_J_kg=h, fluid=fluid, p_exhaust_Pa=p)


@pytest.mark.parametrize("x", [0.85, 0.976, 1.0])
def test_wet_exhaust_is_the_equilibrium_quality(x):
    h = CP.PropsSI("H", "P", P, "Q", x, "Water")
    assert exhaust_dryness(_res(h)) == pytest.approx(x, abs=2e-5)


def test_superheated_exhaust_is_above_one_by_its_enthalpy():
    h_f, h_g = (CP.PropsSI("H", "P", P, "Q", q, "Water") for q in (0.0, 1.0))
    h = CP.PropsSI("H", "P", P, "T", CP.PropsSI("T", "P", P, "Q", 1.0, "Water") + 20.0, "Water")
    assert exhaust_dryness(_res(h)) == pytest.approx((h - h_f) / (h_g - h_f), rel=1e-5)
    assert exhaust_dryness(_res(h)) > 1.0


def test_no_enthalpy_no_quality():
    assert exhaust_dryness(_res(None)) is None


def test_a_fluid_the_model_keeps_dry_has_no_sqa_dryness():
    """An outside probe (twenty-first session): validate --json gave nitrogen records an exhaust_quality_sim of
    2.3-2.8, (h - h_f)/(h_g - h_f) of a gas 200 K above its dome, where `run` reports none."""
    from expander_sim.api import run_case
    from expander_sim.validation.compare import exhaust_dryness, run_figures

    gas = run_case(geometry="uniflow", inlet="solenoid", fluid="nitrogen", p_supply=10e5, rpm=300.0)
    assert exhaust_dryness(gas) is None and run_figures(gas)["exhaust_quality"] is None
    steam = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", p_supply=10e5, rpm=300.0)
    assert 0.5 < exhaust_dryness(steam) < 1.1
