"""The calibration's torque targets (validation/calibrate.py fit_points): which reading each point is
compared with, and at what scale. References are arithmetic on the thesis's own numbers (torque.csv)."""
from __future__ import annotations

import math

import pytest

from expander_sim.validation import calibrate, data

GATE = calibrate.ROBUST_SCALE  # the +-5 % gate the residual scale is built on


def _row(table, pv):
    return {"torque_measured_Nm": table, "torque_pv_Nm": pv, "machine": "wankel", "inlet": "solenoid"}


def test_agreeing_readings_count_as_a_plain_relative_error():
    p = calibrate.combined_torque_point(_row(0.6, 0.6))
    assert p["meas"] == pytest.approx(0.6)
    assert p["scale"] == pytest.approx(0.6)


def test_disagreement_of_twice_the_gate_doubles_the_variance():
    # readings 0.6 -+ 0.03 (half-difference = 5 % of the mean): scale = mean x sqrt(2)
    p = calibrate.combined_torque_point(_row(0.63, 0.57))
    assert p["meas"] == pytest.approx(0.6)
    assert p["scale"] == pytest.approx(0.6 * math.sqrt(2.0))


def test_one_reading_is_that_reading():
    p = calibrate.combined_torque_point(_row(0.45, None))
    assert (p["meas"], p["scale"]) == (pytest.approx(0.45), pytest.approx(0.45))


def test_combined_fit_points_one_torque_per_row_and_no_brake():
    series = [("nitrogen", 10.0), ("steam", 10.0)]
    pts = calibrate.fit_points("uniflow", "solenoid", series, 0.5, targets="combined")
    rows = [r for f, p in series for r in data.load_torque(machine="uniflow", inlet="solenoid", fluid=f,
                                                              p_supply_bar=p, status="measured")]
    torque = [p for p in pts if p["kind"] == "torque"]
    assert len(torque) == len(rows)
    assert not [p for p in pts if p["kind"] == "torque_brake"]
    # the uni-flow steam readings differ by ~40 %: each such point weighs several times less than a
    # consistent one (scale / |target| >> 1)
    steam = [p for p in torque if p["row"]["fluid"] == "steam"]
    assert all(p["scale"] / abs(p["meas"]) > 3.0 for p in steam)


def test_unknown_target_names_the_choices():
    with pytest.raises(Exception, match="combined"):
        calibrate.fit_points("uniflow", "solenoid", [("steam", 10.0)], 0.5, targets="bogus")


def test_a_fit_series_without_measured_torques_is_named(tmp_path, monkeypatch):
    """calibrate.<inlet>.fit = ["nitrogen:99", "stem:10"] ended in one line that the pair had no series to fit,
    naming neither the key nor the entry (an outside probe): the first such entry is named, with those there are."""
    from factories import data_root_copy

    from expander_sim.errors import InputError
    from expander_sim.validation.calibrate import calibrate

    fit = 'fit = ["nitrogen:10", "steam:10"]'
    root = data_root_copy(tmp_path, monkeypatch, {"geometries/uniflow.toml": (fit, 'fit = ["stem:10", "nitrogen:10"]')})
    with pytest.raises(InputError) as ei:
        calibrate("uniflow", "solenoid", write=False, max_evals=1)
    assert ei.value.field == "uniflow.toml: calibrate.solenoid.fit" and "'stem:10'" in str(ei.value)
    assert "nitrogen:10, steam:10" in str(ei.value)
    # the series whose torque is fitted too: a typo there dropped every torque point, the mass flows fitted alone
    f = root / "geometries" / "uniflow.toml"
    f.write_text(f.read_text().replace('fit = ["stem:10", "nitrogen:10"]', fit, 1)
                 .replace('torque_fit = ["nitrogen:10"]', 'torque_fit = ["nitrogn:10"]', 1))
    with pytest.raises(InputError) as ei:
        calibrate("uniflow", "solenoid", write=False, max_evals=1)
    assert ei.value.field == "uniflow.toml: calibrate.solenoid.torque_fit" and "'nitrogn:10'" in str(ei.value)
