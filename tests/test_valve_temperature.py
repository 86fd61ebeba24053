"""A solenoid valve holding fluid hotter than its rating (valves/solenoid.toml: rated 100 C, thesis 3.4):
its closed seat leaks (hot_seat_gap_um) and its drop-out delay grows (hot_close_per_100K); below the
rating neither. References: the seat leak is an orifice Cd_seat x gap x pi x d_orifice (the valve's own
seat circumference); the delay law is the linear one of machine/builders/common.py, checked against its
arithmetic at the saturation temperature of 10 bar steam from CoolProp (179.88 C)."""
from __future__ import annotations

import math

import pytest

from expander_sim.machine import load_machine
from expander_sim.machine.builders.common import hot_close_factor, hot_seat_leak_CA, timed_valve
from expander_sim.machine.sampled import OperatingPoint

T_SAT_10BAR = 453.028  # [K] CoolProp, water at 1e6 Pa


def _op(fluid: str, **kw) -> OperatingPoint:
    return OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet="solenoid", fluid_name=fluid, **kw)


def test_the_seat_of_a_hot_valve_leaks_as_an_orifice_around_its_seat_and_a_cold_one_is_tight():
    spec = load_machine("uniflow").with_params(solenoid_hot_seat_gap_um=12.0, solenoid_d_orifice_mm=2.0)
    CA, info = hot_seat_leak_CA(spec, "solenoid", _op("Water"))
    assert info["fluid_T_K"] == pytest.approx(T_SAT_10BAR, abs=0.01)
    assert CA == pytest.approx(0.6 * 12e-6 * math.pi * 2e-3, rel=1e-12)
    assert hot_seat_leak_CA(spec, "solenoid", _op("Nitrogen"))[0] == 0.0
    assert hot_seat_leak_CA(spec, "solenoid", _op("Water", leakage=False))[0] == 0.0


@pytest.mark.parametrize("c", [0.0, 0.7, 2.0])
def test_the_drop_out_delay_grows_linearly_above_the_rating_and_not_below(c):
    spec = load_machine("uniflow").with_params(solenoid_hot_close_per_100K=c)
    hot = hot_close_factor(spec, "solenoid", _op("Water"))
    assert hot == pytest.approx(1.0 + c * (T_SAT_10BAR - 373.15) / 100.0, rel=1e-6)
    assert hot_close_factor(spec, "solenoid", _op("Nitrogen")) == 1.0
    assert hot_close_factor(spec, "solenoid", _op("Nitrogen", T_supply=373.0)) == 1.0  # just below 100 C
    # the valve the builders use carries it, the cold valve (no operating point) does not
    k_cold = spec.calibration["solenoid_k_close_delay"].value
    assert timed_valve(spec, "solenoid").k_close == pytest.approx(k_cold)
    assert timed_valve(spec, "solenoid", _op("Water")).k_close == pytest.approx(k_cold * hot)
