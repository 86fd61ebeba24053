"""Bad cells in the data files a user edits are one line naming the file, its line, the column and what is
allowed (the project's rule for bad input): the measured tables of validation_data/ (validation/table_schema.py),
uncertainty.toml and sqa_line.toml, and the valve timing tables (valves/timing.py). Each case is one an outside
probe found ending in a traceback, a NaN in every interval, or a row silently dropped, counted twice or misread."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from expander_sim.errors import InputError
from expander_sim.paths import data_root
from expander_sim.valves.timing import TimingTable

SRC = data_root() / "validation_data"


def _edit(tmp_path: Path, name: str, old: str, new: str, count: int = 1) -> Path:
    d = tmp_path / "vd"
    if not d.exists():
        shutil.copytree(SRC, d)
    f = d / name
    text = f.read_text(encoding="utf-8")
    assert old in text, old
    f.write_text(text.replace(old, new, count), encoding="utf-8")
    return d


def _load_all(monkeypatch, d: Path) -> None:
    from expander_sim.validation import data, sqa_line, uncertainty

    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(d))
    sqa_line.reset_cache()
    try:
        for k in ("torque", "mass_flow", "dryness", "operating_conditions", "known_misses", "other_measurements"):
            data.read_csv(k)
        uncertainty.load_settings()
        sqa_line.calibrated_ua()
    finally:
        sqa_line.reset_cache()


UNIFLOW_STEAM_300 = "uniflow,solenoid,steam,10,300,0.5376,"


@pytest.mark.parametrize("file, old, new, field, words", [
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10,300,0.53x,", "torque.csv line 3: torque_measured_Nm",
     ["0.53x", "finite number"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10,300,nan,", "torque.csv line 3: torque_measured_Nm",
     ["nan"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10,300,0,", "torque.csv line 3: torque_measured_Nm",
     ["non-zero"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10,300,,", "torque.csv line 3: torque_measured_Nm",
     ["empty", "measured row"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10bar,300,0.5376,", "torque.csv line 3: p_supply_bar",
     ["10bar"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflw,solenoid,steam,10,300,0.5376,", "torque.csv line 3: machine",
     ["uniflw", "counterflow, pdsim_piston, uniflow, wankel"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,Steam,10,300,0.5376,", "torque.csv line 3: fluid", ["Steam"]),
    ("torque.csv", UNIFLOW_STEAM_300, "uniflow,solenoid,steam,10,-300,0.5376,", "torque.csv line 3: rpm",
     ["-300", "integer"]),
    ("torque.csv", "torque_measured_Nm,", "torque_measurd_Nm,", "torque.csv: header", ["lacking", "torque_measured_Nm"]),
    ("torque.csv", ",measured,App. Table 2", ",measurd,App. Table 2", "torque.csv line 56: status", ["measurd"]),
    ("mass_flow.csv", "uniflow,solenoid,steam,10,300,0.000435,", "uniflow,solenoid,steam,10,300,0,",
     "mass_flow.csv line 2: mass_flow_kg_s", ["(0, 1]"]),
    ("dryness.csv", "uniflow,solenoid,steam,10,300,0.9148,", "uniflow,solenoid,steam,10,300,91.48,",
     "dryness.csv line 2: x_exhaust", ["91.48"]),
    ("operating_conditions.csv", ",balance,", ",Balance,", "operating_conditions.csv line 2: wall", ["Balance"]),
    ("operating_conditions.csv", "uniflow,solenoid,nitrogen,10,,,303,", "uniflow,solenoid,nitrogen,10,,,303K,",
     "operating_conditions.csv line 3: T_supply_K", ["303K"]),
    ("operating_conditions.csv", "uniflow,solenoid,steam,10,8,12,", "uniflow,solenoid,steam,10,12,8,",
     "operating_conditions.csv line 2: p_supply_min_bar", ["low end"]),
    ("operating_conditions.csv", "uniflow,solenoid,steam,10,8,12,", "uniflow,solenoid,steam,10,8,9,",
     "operating_conditions.csv line 2: p_supply_max_bar", ["high end"]),
    ("operating_conditions.csv", ",303,283,313,imposed", ",,283,313,imposed",
     "operating_conditions.csv line 3: T_wall_K", ["wall = fixed"]),
    ("mass_flow.csv", "uniflow,solenoid,steam,10,300,0.000435,", "uniflow,solenoid,steam,10,300,0.435,",
     "mass_flow.csv line 2: mass_flow_kg_s", ["0.435 g/s"]),
    ("known_misses.csv", "torque,uniflow,solenoid,steam,10.0,500,", "torque,uniflow,solenoid,steam,10.0,500,abc",
     "known_misses.csv line 6: error_pct", ["abc"]),
    ("other_measurements.csv", "friction_torque_mean,uniflow,,,,,-0.3,", "friction_torque_mean,uniflow,,,,,nan,",
     "other_measurements.csv line 4: value", ["nan", "friction_torque_mean"]),
    ("other_measurements.csv", "friction_torque_mean,uniflow,,,,,-0.3,", "friction_torque_mean,uniflow,,,,,-0.3Nm,",
     "other_measurements.csv line 4: value", ["-0.3Nm"]),
    # a second outside probe: the unit was never read, a value in N mm ran as N m
    ("other_measurements.csv", "friction_torque_mean,uniflow,,,,,-0.3,N m,", "friction_torque_mean,uniflow,,,,,-0.3,kN m,",
     "other_measurements.csv line 4: unit", ["'kN m'", "'N m'"]),
    ("other_measurements.csv", "friction_torque_mean,uniflow,,,,,-0.3,N m,", "friction_torque_mean,uniflow,,,,,-300,N m,",
     "other_measurements.csv line 4: value", ["-300", "[-20, 20] N m"]),
    ("sqa_line.toml", "\nUA_W_K = ", "\nUA_W_K = nan # ", "sqa_line.toml: calibrated.UA_W_K", ["nan"]),
    ("sqa_line.toml", "min = 0.1", "min = 5.0", "sqa_line.toml: calibration.UA_W_K.min", ["low end"]),
    ("sqa_line.toml", "\nUA_W_K = ", "\nUA_WK = ", "sqa_line.toml: calibrated.UA_WK", ["UA_W_K"]),
    ("uncertainty.toml", "z = 1.959964", "z = -1.96", "uncertainty.toml: confidence.z", ["1.959964"]),
    ("uncertainty.toml", "[parameters]", "[parameter]", "uncertainty.toml: parameter", ["unknown"]),
])
def test_a_bad_cell_is_one_line_naming_it(tmp_path, monkeypatch, file, old, new, field, words):
    d = _edit(tmp_path, file, old, new)
    with pytest.raises(InputError) as ei:
        _load_all(monkeypatch, d)
    msg = str(ei.value)
    assert ei.value.field == field, msg
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_a_repeated_point_is_refused_not_counted_twice(tmp_path, monkeypatch):
    row = next(ln for ln in (SRC / "torque.csv").read_text().splitlines() if ln.startswith(UNIFLOW_STEAM_300))
    d = _edit(tmp_path, "torque.csv", row, row + "\n" + row)
    with pytest.raises(InputError, match="one row per point"):
        _load_all(monkeypatch, d)


def test_a_byte_order_mark_and_a_non_utf8_byte(tmp_path, monkeypatch):
    d = _edit(tmp_path, "torque.csv", "machine,", "\ufeffmachine,")
    _load_all(monkeypatch, d)  # a BOM is not data
    (d / "torque.csv").write_bytes((d / "torque.csv").read_bytes().replace(b"App. Table 2", b"App. T\xe8ble 2", 1))
    with pytest.raises(InputError, match="torque.csv.*byte .*UTF-8"):
        _load_all(monkeypatch, d)


def test_the_shipped_files_pass(monkeypatch):
    _load_all(monkeypatch, SRC)


def test_rows_of_other_machines_and_fluids_and_indented_comments_load(tmp_path, monkeypatch):
    """A user's measurements of another machine of the data root or another fluid expsim knows are rows like the
    thesis's, and an indented comment is a comment (an outside review: the first schema refused the first two and
    read the last as a row)."""
    from expander_sim.validation import data

    d = _edit(tmp_path, "torque.csv", UNIFLOW_STEAM_300, "  # an indented comment\n" + UNIFLOW_STEAM_300)
    f = d / "torque.csv"
    f.write_text(f.read_text() + "pdsim_piston,port,nitrogen,5,3600,0.29,,,,,measured,a user's run,\n"
                 "uniflow,solenoid,r245fa,10,300,0.31,,,,,measured,a user's run,\n")
    _load_all(monkeypatch, d)
    rows = data.read_csv("torque")
    assert {r["machine"] for r in rows} >= {"pdsim_piston"} and {r["fluid"] for r in rows} >= {"r245fa"}
    assert not any(str(r["machine"]).startswith("#") for r in rows)


# ---------------------------------------------------------------------------------- valve timing tables
TIMINGS = data_root() / "valves" / "timings" / "uniflow_solenoid.csv"


def _table(tmp_path: Path, old: str | None, new: str = "", raw: bytes | None = None) -> Path:
    f = tmp_path / "uniflow_solenoid.csv"
    text = TIMINGS.read_text(encoding="utf-8")
    if old is not None:
        assert old in text, old
        text = text.replace(old, new, 1)
    f.write_bytes(raw if raw is not None else text.encode("utf-8"))
    return f


NITROGEN_300 = next(ln for ln in TIMINGS.read_text().splitlines() if ln.startswith("300,nitrogen,10,"))


@pytest.mark.parametrize("new, words", [
    (NITROGEN_300.replace("300,nitrogen,10,", "300,nitrogen,nan,"), ["p_supply_bar", "'nan'", "> 0"]),
    (NITROGEN_300.replace("300,nitrogen,", "inf,nitrogen,"), ["rpm", "'inf'"]),
    (NITROGEN_300.replace("300,nitrogen,", "-300,nitrogen,"), ["rpm", "'-300'"]),
    (NITROGEN_300.replace("300,nitrogen,", "300,N2,"), ["fluid", "'N2'", "steam, nitrogen"]),
    (NITROGEN_300 + "\n" + NITROGEN_300, ["one row per fluid, pressure and speed"]),
    (NITROGEN_300.replace("300,nitrogen,10,", "300,nitrogen,10,,"), ["cells of the header"]),
])
def test_a_bad_timing_row_is_one_line_naming_it(tmp_path, new, words):
    with pytest.raises(InputError) as ei:
        TimingTable.from_csv(_table(tmp_path, NITROGEN_300, new))
    msg = str(ei.value)
    assert "uniflow_solenoid.csv line" in msg and "\n" not in msg and all(w in msg for w in words), msg


def test_timing_table_encoding(tmp_path):
    t0 = TimingTable.from_csv(TIMINGS)
    bom = TimingTable.from_csv(_table(tmp_path, None, raw=b"\xef\xbb\xbf" + TIMINGS.read_bytes()))
    assert bom.rows == t0.rows
    spaced = TimingTable.from_csv(_table(tmp_path, None, raw=TIMINGS.read_bytes().replace(b",", b", ")))
    assert [r["open"] for r in spaced.rows] == [r["open"] for r in t0.rows]
    with pytest.raises(InputError, match="uniflow_solenoid.csv.*byte .*UTF-8"):
        TimingTable.from_csv(_table(tmp_path, None, raw=TIMINGS.read_bytes().replace(b"Table", b"T\xe8ble", 1)))


def test_a_known_miss_that_names_no_measured_point_is_refused(tmp_path, monkeypatch):
    """A known_misses.csv row at a speed no table measured (or a fluid never validated) loaded and gated nothing
    (an outside review)."""
    from expander_sim.validation.known_misses import load_known_misses

    d = _edit(tmp_path, "known_misses.csv", "torque,uniflow,solenoid,steam,10.0,500,", "torque,uniflow,solenoid,steam,10.0,550,")
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(d))
    with pytest.raises(InputError) as ei:
        load_known_misses()
    assert ei.value.field == "known_misses.csv" and "550 rpm" in str(ei.value) and "torque.csv" in str(ei.value)


def test_a_series_whose_conditions_cannot_run_is_named_before_the_runs(tmp_path, monkeypatch, capsys):
    """A nitrogen series at 60 K (inside the column's range, below the gas table) failed every point of the series
    with the flag's name, `T`, and validate went on (an outside probe): one line naming the file and the series."""
    from expander_sim.cli import main

    d = _edit(tmp_path, "operating_conditions.csv", "uniflow,solenoid,nitrogen,10,,,303,",
              "uniflow,solenoid,nitrogen,10,,,60,")
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(d))
    assert main(["validate", "--machine", "uniflow", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "operating_conditions.csv: the uniflow solenoid nitrogen 10 bar series: T_supply_K" in err


@pytest.mark.parametrize("old, new, field, words", [
    # a steam series runs as dry saturated vapour: a table saying otherwise was read by nothing (an outside probe)
    ("uniflow,solenoid,steam,10,8,12,453.03,1.0,", "uniflow,solenoid,steam,10,8,12,500,1.0,",
     "operating_conditions.csv: the uniflow solenoid steam 10 bar series: T_supply_K", ["500.0", "453.03 K"]),
    ("uniflow,solenoid,steam,10,8,12,453.03,1.0,", "uniflow,solenoid,steam,10,8,12,453.03,0.5,",
     "operating_conditions.csv: the uniflow solenoid steam 10 bar series: x_supply", ["0.5", "dry saturated"]),
])
def test_a_steam_supply_the_runs_would_not_use_is_refused(tmp_path, monkeypatch, capsys, old, new, field, words):
    from expander_sim.cli import main

    d = _edit(tmp_path, "operating_conditions.csv", old, new)
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(d))
    assert main(["validate", "--machine", "uniflow", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err and all(w in err for w in words), err


def test_a_timing_cell_no_point_can_run_stops_validate_before_the_runs(tmp_path, monkeypatch, capsys):
    """A timing table's open angle of 1e6 deg (finite, so the table loads) made its point a failed record in a report
    that exited 0 (an outside probe): every point is assembled first, and the cell is one line naming it and the
    point."""
    from expander_sim.cli import main

    root = tmp_path / "root"
    for sub in ("geometries", "valves"):
        shutil.copytree(data_root() / sub, root / sub)
    f = root / "valves" / "timings" / "uniflow_solenoid.csv"
    f.write_text(f.read_text().replace("\n200,steam,10,6,28,", "\n200,steam,10,1e6,28,"))
    monkeypatch.setenv("EXPSIM_DATA", str(root))
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(SRC))
    assert main(["validate", "--machine", "uniflow", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "timings/uniflow_solenoid.csv: open: 1000000.0 is not allowed" in err and "200 rpm point" in err, err

