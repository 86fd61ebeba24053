"""The thesis's maximum powers at speeds outside its torque tables (expander_sim/validation/summary.py): which
figures they are, the torque they imply (against the data file's own derived column), the reading of a power
as table torque x omega where a power falls on a tabulated speed, and that the model runs them."""
from __future__ import annotations

import math

import pytest

from expander_sim.validation import compare, data, summary


def test_the_powers_outside_the_tables_are_the_wankel_ports_at_speed_and_the_injector():
    got = {(f.machine, f.inlet, f.fluid, f.p_supply_bar, f.rpm) for f in summary.outside_powers()}
    assert got == {("wankel", "port", "steam", 10.0, 2000.0), ("wankel", "port", "steam", 15.0, 2000.0),
                   ("wankel", "port", "nitrogen", 10.0, 1500.0), ("uniflow", "injector", "nitrogen", 10.0, 500.0)}
    derived = {(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"], r["rpm"]): r["value"]
               for r in data.load_other_measurements("torque_from_max_power")}
    for f in summary.outside_powers():
        assert f.torque_Nm == pytest.approx(derived[(f.machine, f.inlet, f.fluid, f.p_supply_bar, f.rpm)], rel=2e-4)
    assert {f.machine for f in summary.outside_powers(["uniflow"])} == {"uniflow"}


def test_a_power_on_a_tabulated_speed_is_its_table_torque_times_omega():
    # the reading summary.py relies on: within 5.1 % wherever the two coincide (the Wankel solenoid nitrogen
    # at 600 rpm, -5.02 %, the largest), but the uni-flow's steam row
    # (47.70 W against 0.5062 N m at 600 rpm, validation_data/README item 20)
    table = {(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"], r["rpm"]): r["torque_measured_Nm"]
             for r in data.load_torque(status="measured")}
    n = 0
    for r in data.load_other_measurements("max_power"):
        key = (r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"], r["rpm"])
        if key not in table:
            continue
        e = data.relative_error(r["value"] / (2 * math.pi * r["rpm"] / 60), table[key])
        if key[:3] == ("uniflow", "solenoid", "steam"):
            assert e > 0.4
        else:
            assert abs(e) < 0.051, key
            n += 1
    assert n >= 3


def test_the_model_runs_every_outside_power_to_a_balanced_answer():
    recs = summary.summary_records(compare.load_spec_cache())
    assert len(recs) == 4
    for r in recs:
        assert r["error_message"] is None and math.isfinite(r["sim"]) and r["mass_flow_sim_kg_s"] > 0
        assert r["power_sim_W"] == pytest.approx(r["sim"] * 2 * math.pi * r["rpm"] / 60)
