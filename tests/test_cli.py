"""The command line: JSON contract, traces consistent with the reported torque, one-line errors."""
from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from expander_sim.cli import main
from expander_sim.errors import InputError
from expander_sim.units import parse_quantity

JSON_KEYS = ["torque_indicated_Nm", "torque_brake_Nm", "power_indicated_W", "mass_flow_kg_s",
             "isentropic_efficiency", "exhaust_quality", "converged", "cycles", "mass_balance_rel",
             "energy_balance_rel", "displacement_m3", "heat_to_wall_J", "condensate_kg", "leakage_kg",
             "torque_friction_Nm"]


def run_cli(args, capsys):
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize("text,kind,expected", [
    ("10bar", "pressure", 1e6), ("150psi", "pressure", 150 * 6894.757293168361), ("1MPa", "pressure", 1e6),
    ("600rpm", "speed", 600.0), ("180C", "temperature", 453.15), ("453K", "temperature", 453.0),
    ("4.97cc", "volume", 4.97e-6), ("0.5 l", "volume", 5e-4),
])
def test_units(text, kind, expected):
    assert parse_quantity(text, kind, "f") == pytest.approx(expected)


@pytest.mark.parametrize("text,expected", [("1MPa", 1e6), ("1MPA", 1e6), ("5mbar", 500.0), ("10BAR", 1e6),
                                           ("10KPA", 1e4)])
def test_units_case_free_except_the_mega_milli_prefix(text, expected):
    assert parse_quantity(text, "pressure", "p") == pytest.approx(expected)


@pytest.mark.parametrize("text", ["1mPa", "1mpa", "0.01Mbar", "5MBAR"])
def test_units_mega_milli_by_case_else_refused(text):
    """Matched without case, "1mPa" was read as 1 MPa and "0.01Mbar" as 1 Pa (an outside probe): the case of
    M/m is the unit, so a spelling that does not say which is refused, naming the value and both units."""
    with pytest.raises(InputError) as ei:
        parse_quantity(text, "pressure", "p")
    msg = str(ei.value)
    assert ei.value.field == "p" and text in msg and "MPa is mega" in msg and "\n" not in msg


def test_run_json_contract_and_traces(capsys):
    rc, out, err = run_cli(["run", "--geometry", "uniflow", "--inlet", "solenoid", "--fluid", "nitrogen",
                            "--p", "10bar", "--rpm", "300", "--json", "--traces"], capsys)
    assert rc == 0, err
    r = json.loads(out)
    for k in JSON_KEYS:
        assert k in r, k
    assert r["converged"] is True
    theta = np.radians(r["theta_deg"])
    assert math.isclose(r["theta_deg"][-1] + (r["theta_deg"][1] - r["theta_deg"][0]), 360.0, rel_tol=1e-9)
    ch = r["chambers"]
    assert len(ch) == 1 and {"V_m3", "p_Pa", "T_K", "x"} <= set(ch[0])
    # the reported torque is the cycle integral of p dV of the traces (periodic trapezoid on the grid)
    p = np.array(ch[0]["p_Pa"])
    V = np.array(ch[0]["V_m3"])
    work = np.sum(0.5 * (p + np.roll(p, -1)) * (np.roll(V, -1) - V))
    torque = work / (2 * math.pi)
    assert torque == pytest.approx(r["torque_indicated_Nm"], rel=1e-2)
    assert theta.size == p.size
    # the peak chamber pressure is the traces' highest (taken at the steps, the traces on a 1 deg grid)
    assert r["p_peak_Pa"] == pytest.approx(p.max(), rel=5e-3)
    assert r["p_peak_Pa"] < r["p_supply_Pa"]


def test_sweep_writes_csv_rows(capsys, tmp_path):
    out = tmp_path / "s.csv"
    rc, _, err = run_cli(["sweep", "--geometry", "uniflow", "--inlet", "solenoid", "--fluid", "nitrogen",
                          "--p", "10bar", "--rpm", "200,400", "--out", str(out)], capsys)
    assert rc == 0, err
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert [float(r["rpm"]) for r in rows] == [200.0, 400.0]
    assert all(r["converged"] == "True" for r in rows)
    assert err == ""  # the progress bar is silent when stderr is not a terminal (issue 12)


@pytest.mark.parametrize("args,field", [
    (["run", "--geometry", "nonesuch"], "geometry"),
    (["run", "--fluid", "unobtainium"], "fluid"),
    (["run", "--p", "10"], "p"),
    (["run", "--p", "10parsec"], "p"),
    (["run", "--rpm", "-5"], "rpm"),
    (["run", "--rpm", "0"], "rpm"),
    (["run", "--p", "1bar", "--p-exhaust", "1.2bar"], "p"),
    (["run", "--p", "500bar"], "p"),
    (["run", "--geometry", "uniflow", "--inlet", "solenoid", "--open", "400"], "open"),
    (["run", "--geometry", "uniflow", "--inlet", "warp"], "inlet"),
    (["run", "--losses", "magic"], "losses"),
    # a timing override where the inlet is ports or area laws would be silently ignored
    (["run", "--geometry", "wankel", "--inlet", "port", "--open", "30"], "open"),
    (["run", "--geometry", "pdsim_piston", "--fluid", "nitrogen", "--p", "5bar", "--close", "30"], "close"),
    # output paths and names checked before the runs, not after them
    (["sweep", "--geometry", "uniflow", "--fluid", "nitrogen", "--out", "/nonexistent/dir/t.csv"], "out"),
    (["validate", "--machine", "nonesuch"], "machine"),
    (["validate", "--plots", "/proc/no/such"], "plots"),
    (["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--jobs", "0"], "jobs"),
    # found by a CLI probe (seventeenth session): tracebacks, points run before a later one is refused, flags
    # silently ignored or clipped
    (["sweep", "--geometry", "wankel", "--rpm=100:1e999:100"], "rpm"),
    (["sweep", "--geometry", "wankel", "--rpm=,"], "rpm"),
    (["sweep", "--geometry", "wankel", "--rpm=300,,400"], "rpm"),
    (["sweep", "--geometry", "wankel", "--rpm=100:30000:0.001"], "rpm"),
    (["sweep", "--geometry", "wankel", "--rpm=300,40000"], "rpm"),
    (["sweep", "--geometry", "wankel", "--fluid", "steam", "--fluid", "bogus", "--rpm=300"], "fluid"),
    (["sweep", "--geometry", "wankel", "--p", "10bar", "--p", "60bar", "--rpm=300"], "p"),
    (["sweep", "--geometry", "wankel", "--rpm=300,400", "--jobs", "99999"], "jobs"),
    (["sweep", "--geometry", "wankel", "--rpm=300,400", "--scheduler", "foo"], "scheduler"),
    (["sweep", "--geometry", "wankel", "--rpm=300,400", "--scheduler", "http://127.0.0.1:8786"], "scheduler"),
    (["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "400", "--flatness", "nan"], "flatness"),
    (["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "400", "--flatness", "-5"], "flatness"),
    (["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "400", "--open", "500"], "open"),
    (["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "400", "--scheduler", "foo"],
     "scheduler"),
    (["run", "--geometry", "uniflow", "--losses", "leakage", "--heat-model", "bogus"], "heat-model"),
    (["validate", "--in-sample"], "in-sample"),
    (["calibrate", "--joint", "--geometry", "wankel"], "geometry"),
    (["scale", "--geometry", "uniflow", "--sizes", "0.1l", "--write-only"], "write-only"),
    (["scale", "--geometry", "uniflow", "--sizes", "0.1l", "--p", "10", "--write-machine", "x.toml", "--write-only"],
     "p"),
    (["sweep", "--geometry", "uniflow", "--out", ""], "out"),
    (["scale", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "20000", "--sizes", "0.1cc"], "rpm"),
    # argparse reads "--flag=--" as an empty list: it passed for "not given" (no losses; the table on stdout)
    (["run", "--losses=--"], "losses"),
    (["run", "--heat-model=--"], "heat-model"),
    (["sweep", "--out=--"], "out"),
])
def test_bad_input_one_line_error(args, field, capsys):
    rc, out, err = run_cli(args, capsys)
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert field in lines[0]
    assert "Traceback" not in err


def test_bad_input_in_a_real_process_has_no_traceback():
    p = subprocess.run([sys.executable, "-m", "expander_sim.cli", "run", "--p", "10"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_console_script_exits_through_entry(capsys):
    """The installed command and ``python -m`` both end in ``entry``: main's exit code, its output flushed,
    the interpreter's last collection skipped (gc.freeze; undone here for the rest of the session)."""
    import gc
    import tomllib
    from pathlib import Path

    from expander_sim.cli import entry

    scripts = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["expsim"] == "expander_sim.cli:entry"
    try:
        assert entry(["run", "--p", "10"]) == 2
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert "p: '10' is not allowed" in capsys.readouterr().err


@pytest.mark.slow  # every uni-flow point of the thesis, end to end, with its interval runs
def test_validate_json_contract(capsys):
    rc, out, err = run_cli(["validate", "--json", "--machine", "uniflow"], capsys)
    assert rc == 0, err
    recs = json.loads(out)
    assert isinstance(recs, list)
    torque = [r for r in recs if r["quantity"] == "torque"]
    keys = {"machine", "inlet", "fluid", "p_supply_bar", "rpm", "torque_measured_Nm", "torque_sim_Nm",
            "torque_gt_Nm", "error_sim", "error_gt", "torque_brake_sim_Nm", "mass_flow_sim_kg_s",
            "exhaust_quality_sim", "converged", "status", "source", "error_message", "torque_pv_Nm", "error_pv",
            "error_sim_vs_pv", "torque_sim_lo_Nm", "torque_sim_hi_Nm", "T_wall_K"}
    assert torque and all(keys <= set(r) for r in torque)
    assert {r["machine"] for r in recs} == {"uniflow"}
    blind = [r for r in torque if r["p_supply_bar"] == 15 and r["inlet"] == "solenoid"]
    assert sorted(r["rpm"] for r in blind) == [200, 300, 400, 500, 600]
    assert all(r["status"] == "withheld" and r["torque_measured_Nm"] is None and r["torque_sim_Nm"] is not None
               for r in blind)
    for r in torque:
        assert r["T_wall_K"] > 0
        if r["torque_sim_lo_Nm"] is not None:
            assert r["torque_sim_lo_Nm"] <= r["torque_sim_Nm"] <= r["torque_sim_hi_Nm"]
        if r["torque_measured_Nm"] is not None and r["torque_sim_Nm"] is not None:
            e = (r["torque_sim_Nm"] - r["torque_measured_Nm"]) / abs(r["torque_measured_Nm"])
            assert r["error_sim"] == pytest.approx(e)
    qkeys = {"machine", "inlet", "fluid", "p_supply_bar", "rpm", "measured", "sim", "sim_lo", "sim_hi"}
    for q in ("mass_flow", "exhaust_quality"):
        rs = [r for r in recs if r["quantity"] == q]
        assert len(rs) == 4 and all(qkeys <= set(r) for r in rs)  # uni-flow steam 300-600 rpm
        assert all(r["sim_lo"] <= r["sim"] <= r["sim_hi"] for r in rs)
    # the dryness with the model's own flow through the exhaust line: wetter where the model's flow is below the
    # rig's weighed one (the line's loss per kilogram grows), drier where above
    flow = {r["rpm"]: r for r in recs if r["quantity"] == "mass_flow"}
    for r in (r for r in recs if r["quantity"] == "exhaust_quality"):
        m = flow[r["rpm"]]
        assert (r["sim_model_flow"] - r["sim"]) * (m["sim"] - m["measured"]) > 0


def _one_line(err: str) -> str:
    """The one answer line of stderr, past the first-run notices (a table built, a kernel compiled)."""
    from fuzz_cases import _answer_lines

    lines = [ln for ln in _answer_lines(err) if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_machine_file_that_is_not_text_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe\x00name = 1")
    rc, out, err = run_cli(["run", "--geometry", str(bad)], capsys)
    assert rc == 2 and "UTF-8" in _one_line(err)


@pytest.mark.slow  # two steam runs at 10 000 rpm
def test_a_wall_that_cannot_balance_stops_in_one_line_in_range(capsys):
    """At 10 000 rpm the friction heat has the wall balance search above the wall model's range (600 K): a
    solver error naming the range, not a CoolProp traceback from a film above water's critical point."""
    rc, out, err = run_cli(["run", "--geometry", "wankel", "--p", "10bar", "--rpm", "10000"], capsys)
    line = _one_line(err)
    assert rc == 3 and "wall balance" in line and "600.0 K" in line


def test_hot_supply_is_not_refused_for_a_wall_guess(capsys):
    """A supply hotter than the table's saturation range: the wall's latent heat comes from CoolProp's saturation
    line instead of an error naming a wall temperature the user never gave as the T flag."""
    from expander_sim.fluids import get_fluid
    from expander_sim.fluids.transport import latent_heat

    import CoolProp.CoolProp as CP

    water = get_fluid("steam")
    for T in (575.54, 400.0):  # above the 10 bar table's saturation range, and inside it
        ref = CP.PropsSI("H", "T", T, "Q", 1, "Water") - CP.PropsSI("H", "T", T, "Q", 0, "Water")
        assert latent_heat(water, T) == pytest.approx(ref, rel=1e-5)


def test_user_valve_file_named_by_path_is_the_valve_it_declares(tmp_path):
    """A machine listing a path to its own copy of a valve uses it (it declares ``name = "solenoid"``); a listed
    valve the machine does not use is refused, naming the entry."""
    from expander_sim.errors import InputError
    from expander_sim.machine import load_machine
    from expander_sim.machine.locations import geometries_dir, valves_dir

    text = (valves_dir() / "solenoid.toml").read_text()
    slow = tmp_path / "slow_solenoid.toml"
    slow.write_text(text.replace("t_ms = [6.0, 8.0, 9.0]", "t_ms = [16.0, 18.0, 19.0]"))
    machine = (geometries_dir() / "uniflow.toml").read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(machine.replace('valve_files = ["solenoid", "injector"]',
                                    'valve_files = ["slow_solenoid.toml", "injector"]'))
    spec = load_machine(str(mine))
    assert spec.source_files[1] == slow
    assert spec.valves["solenoid"]["delay"]["t_ms"] == [16.0, 18.0, 19.0]
    assert spec.valves["injector"]["reference_valve"] == "solenoid"  # the injector's reference is the user's too
    other = tmp_path / "other.toml"
    other.write_text(text.replace('name = "solenoid"', 'name = "gate"'))
    mine.write_text(machine.replace('valve_files = ["solenoid", "injector"]',
                                    'valve_files = ["solenoid", "injector", "other.toml"]'))
    with pytest.raises(InputError, match=r"valve_files\[2\]"):
        load_machine(str(mine))


def test_resumed_sweep_of_an_edited_machine_runs_its_points_again(tmp_path, capsys):
    from expander_sim.machine.locations import geometries_dir

    mine = tmp_path / "mine.toml"
    mine.write_text((geometries_dir() / "uniflow.toml").read_text())
    out = tmp_path / "t.csv"
    args = ["sweep", "--geometry", str(mine), "--fluid", "nitrogen", "--p", "10bar", "--rpm", "300", "--jobs", "1",
            "--quiet", "--out", str(out)]
    assert run_cli(args, capsys)[0] == 0
    first = list(csv.DictReader(io.StringIO(out.read_text())))
    mine.write_text(mine.read_text().replace("stroke_mm", "stroke_mm", 1) + "\n# an edit\n")
    rc, _o, err = run_cli(args, capsys)
    assert rc == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    # the old machine's row is not taken for the new one's: the point runs again, and its row replaces the old one
    # (kept beside it, the table held two answers to one point: an outside probe), which stderr says
    assert len(rows) == 1 and rows[0]["case_key"] != first[0]["case_key"]
    assert "machine_sha256=" in rows[0]["case_key"] and "1 row(s) of the same points on an earlier version" in err


def test_friction_alone_runs_at_the_given_wall_temperature(capsys):
    """Without heat, --T-wall is the oil's temperature of the running friction (it was dropped: T_wall_K null)."""
    out = {}
    for t in ("20C", "120C"):
        rc, o, err = run_cli(["run", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--rpm", "300",
                              "--losses", "friction", "--T-wall", t, "--json"], capsys)
        assert rc == 0, err
        out[t] = json.loads(o)
    assert out["20C"]["T_wall_K"] == pytest.approx(293.15) and out["120C"]["T_wall_K"] == pytest.approx(393.15)
    # thinner oil on the hotter wall: less running friction
    assert out["120C"]["torque_friction_Nm"] < out["20C"]["torque_friction_Nm"]


def test_friction_alone_runs_at_the_default_wall_temperature(capsys):
    """Without heat and without --T-wall, the running friction's oil is at the wall temperature a heat model would
    take (steam: between the exhaust saturation and the supply temperatures), not the motored test's 303 K (an
    outside probe: a 10 bar uni-flow's friction 2.6 times the one of --losses all)."""
    from expander_sim.fluids import get_fluid
    from expander_sim.losses.wall_params import default_wall_temperature

    rc, o, err = run_cli(["run", "--geometry", "uniflow", "--fluid", "steam", "--p", "10bar", "--rpm", "600",
                          "--losses", "friction", "--json"], capsys)
    assert rc == 0, err
    r = json.loads(o)
    fl = get_fluid("steam")
    T_expected = default_wall_temperature(fl, 10e5, r["p_exhaust_Pa"], r["T_supply_K"])
    assert 373.0 < T_expected < 453.0 and r["T_wall_K"] == pytest.approx(T_expected)
    rc, o, err = run_cli(["run", "--geometry", "uniflow", "--fluid", "steam", "--p", "10bar", "--rpm", "600",
                          "--losses", "friction", "--T-wall", f"{T_expected}K", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(o)["torque_friction_Nm"] == pytest.approx(r["torque_friction_Nm"], rel=1e-12)


@pytest.mark.parametrize("grid", [
    ["--fluid", "nitrogen", "--p", "10bar", "--p", "1MPa", "--rpm", "300,300"],
    # steam, water and Water are one CoolProp fluid: one row, under the first name (an outside probe had three)
    ["--fluid", "steam", "--fluid", "water", "--fluid", "Water", "--rpm", "600"],
], ids=["pressure and speed twice", "fluid aliases"])
def test_sweep_runs_a_repeated_point_once(grid, tmp_path, capsys):
    out = tmp_path / "d.csv"
    rc, _o, err = run_cli(["sweep", "--geometry", "uniflow", *grid, "--jobs", "1", "--quiet", "--out", str(out)], capsys)
    assert rc == 0, err
    assert len(out.read_text().splitlines()) == 2


@pytest.mark.parametrize("args,fragment", [
    # read only with --optimise: silently no-ops before (an outside probe)
    (["scale", "--geometry", "uniflow", "--p", "10bar", "--rpm", "600", "--sizes", "0.1l", "--objective",
      "efficiency"], "objective: 'efficiency' is not allowed; expected a value only with --optimise"),
    (["scale", "--geometry", "uniflow", "--p", "10bar", "--rpm", "600", "--sizes", "0.1l", "--max-evaluations", "4"],
     "max-evaluations: 4 is not allowed; expected a value only with --optimise"),
    # a machine without a commanded exhaust valve optimises its inlet alone anyway
    (["optimise", "--geometry", "uniflow", "--p", "10bar", "--rpm", "600", "--inlet-only"],
     "inlet-only: True is not allowed; expected only on a machine with a commanded exhaust valve"),
    # the joint fit compares what its plan's `targets` says (a second probe: --targets was ignored)
    (["calibrate", "--joint", "--targets", "combined", "--dry-run", "--max-evals", "1"],
     "targets: 'combined' is not allowed; expected no --targets with --joint"),
    # an empty name is no model (it ran as the machine's default)
    (["run", "--geometry", "uniflow", "--p", "10bar", "--rpm", "600", "--heat-model", ""],
     "heat-model: '' is not allowed; expected one of"),
])
def test_a_flag_that_would_change_nothing_is_refused(args, fragment, capsys):
    rc, _o, err = run_cli(args, capsys)
    assert rc == 2 and fragment in _one_line(err), err


def test_a_resumed_row_whose_key_names_no_point_is_refused(tmp_path, capsys):
    """A case_key edited to 'garbage' was kept as another sweep's row and its point ran again beside it."""
    out = tmp_path / "g.csv"
    args = ["sweep", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "300", "--jobs", "1", "--quiet",
            "--out", str(out)]
    assert run_cli(args, capsys)[0] == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    rows[0]["case_key"] = "garbage"
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    out.write_text(buf.getvalue())
    rc, _o, err = run_cli(args, capsys)
    assert rc == 2 and "its case_key 'garbage' names no rpm" in _one_line(err)


@pytest.mark.parametrize("args,fragment", [
    # the Wankel has no bore and stroke for the PNH terms: it ran fmep and its file said pnh
    (["scale", "--geometry", "wankel", "--sizes", "0.2l", "--rpm", "400", "--friction-rule", "pnh"],
     "friction-rule: 'pnh' is not allowed; expected fmep for wankel"),
    # --write-only runs nothing: the runs' outputs asked beside it were silently not made
    (["scale", "--geometry", "uniflow", "--sizes", "0.2l", "--rpm", "400", "--write-machine", "WRITE",
      "--write-only", "--json"], "json: True is not allowed; expected no outputs of the runs with --write-only"),
])
def test_scale_refuses_what_it_would_not_do(args, fragment, tmp_path, capsys):
    args = [str(tmp_path / "m.toml") if a == "WRITE" else a for a in args]
    rc, _o, err = run_cli(args, capsys)
    assert rc == 2 and fragment in _one_line(err), err


def test_a_scale_optimisation_starts_from_the_timing_given(capsys):
    """scale --optimise dropped --open/--close: 4 evaluations from the thesis timing ended 40 % below the timing
    given; it is the search's start now, as in `expsim optimise`, whose budget counts that start too."""
    rc, o, err = run_cli(["scale", "--geometry", "uniflow", "--sizes", "0.2l", "--rpm", "400", "--fluid", "nitrogen",
                          "--jobs", "1", "--json", "--optimise", "--max-evaluations", "4", "--open", "20",
                          "--close", "20"], capsys)
    assert rc == 0, err
    row = json.loads(o)[0]
    rc, o2, err = run_cli(["scale", "--geometry", "uniflow", "--sizes", "0.2l", "--rpm", "400", "--fluid", "nitrogen",
                           "--jobs", "1", "--json", "--open", "20", "--close", "20"], capsys)
    assert row["torque_brake_Nm"] >= json.loads(o2)[0]["torque_brake_Nm"] - 1e-12
    rc, o3, err = run_cli(["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "400",
                           "--max-evaluations", "4", "--open", "21", "--close", "23", "--jobs", "1", "--json"], capsys)
    assert rc == 0 and json.loads(o3)["evaluations"] <= 4


def test_sweep_out_with_a_trailing_slash_is_refused(tmp_path, capsys):
    """``--out t.csv/`` names a directory; it was written as the file t.csv."""
    target = tmp_path / "t.csv"
    rc, _o, err = run_cli(["sweep", "--geometry", "uniflow", "--rpm", "600", "--out", f"{target}/"], capsys)
    assert rc == 2 and "a trailing slash names a directory" in _one_line(err)
    assert not target.exists()


def test_a_negative_value_with_a_unit_is_a_value_not_an_option(capsys):
    rc, out, err = run_cli(["run", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "300", "--open", "-10deg",
                            "--json"], capsys)
    assert rc == 0, err
    rc, out, err = run_cli(["run", "--fluid", "R1234yf", "--p", "3bar", "--T", "-10C"], capsys)
    assert rc == 2 and "T: '263.15K'" in _one_line(err)  # read as -10 C (below its saturation: refused)


def test_a_sweep_refuses_its_jobs_before_printing_its_header(capsys):
    rc, out, err = run_cli(["sweep", "--geometry", "uniflow", "--fluid", "nitrogen", "--rpm", "300", "--jobs", "999"],
                           capsys)
    assert rc == 2 and out == "" and "jobs" in _one_line(err)


@pytest.mark.parametrize("args,field", [
    (["run", "--p", "1e400bar"], "p"), (["run", "--rpm", "1e400"], "rpm"),
    (["scale", "--geometry", "uniflow", "--sizes", "1e400l"], "sizes"),
    (["scale", "--geometry", "uniflow", "--sizes", "4.3cc,,1l"], "sizes"),
    (["validate", "--max-evals", "5"], "max-evals"), (["validate", "--targets", "measured"], "targets"),
])
def test_a_flag_that_would_be_read_wrong_or_ignored_is_one_error_naming_it(args, field, capsys):
    # an overflow to inf, an empty list item dropped, a --cross flag on a run that has no refits
    rc, out, err = run_cli(args, capsys)
    assert rc == 2 and out == ""
    assert err.startswith(f"expsim: error: {field}: ") and len(err.strip().splitlines()) == 1, err


def test_a_wall_flag_the_losses_never_read_is_a_warning(capsys):
    rc, out, err = run_cli(["run", "--geometry", "pdsim_piston", "--fluid", "nitrogen", "--p", "5bar",
                            "--rpm", "3600", "--losses", "none", "--heat-model", "adair", "--T-wall", "300K",
                            "--json"], capsys)
    from fuzz_cases import _answer_lines  # past the first-run notices of a cold cache

    assert rc == 0 and json.loads(out)["converged"] is True
    assert _answer_lines(err) == [
        "expsim: warning: --heat-model adair has no effect with --losses none (no wall heat transfer)",
        "expsim: warning: --T-wall 300K has no effect with --losses none (no wall heat transfer, no friction)"]
    rc, out, err = run_cli(["run", "--geometry", "pdsim_piston", "--fluid", "nitrogen", "--p", "5bar",
                            "--rpm", "3600", "--losses", "heat", "--T-wall", "300K", "--json"], capsys)
    assert rc == 0 and _answer_lines(err) == []


@pytest.mark.parametrize("args,field", [
    (["validate", "--machine", "uniflow", "--plots", ""], "plots"),
    (["scale", "--geometry", "uniflow", "--sizes", "0.1l", "--write-machine", "", "--write-only"], "write-machine"),
    (["scale", "--geometry", "uniflow", "--sizes", "1e-9cc", "--write-machine", "{tmp}", "--write-only"],
     "uniflow_x0.0006149.toml: geometry.bore_mm"),
    (["run", "--fluid", "3"], "fluid"),
])
def test_an_empty_output_path_a_machine_run_would_refuse_and_a_fragment_alias_are_refused(args, field, capsys,
                                                                                        tmp_path):
    rc, out, err = run_cli([a.replace("{tmp}", str(tmp_path)) for a in args], capsys)
    assert rc == 2 and _one_line(err).startswith(f"expsim: error: {field}: ")
    assert not list(tmp_path.iterdir())  # nothing written that the loader refuses


def test_data_directories_that_do_not_exist_are_named(tmp_path, monkeypatch, capsys):
    """An outside CLI probe (twenty-first session): EXPSIM_VALIDATION_DATA=/nonexistent ended in a
    FileNotFoundError traceback, and EXPSIM_DATA=/nonexistent in 'expected one of  or a path'."""
    from expander_sim.cli import main

    for env, argv in (("EXPSIM_DATA", ["run", "--geometry", "uniflow"]),
                      ("EXPSIM_VALIDATION_DATA", ["validate", "--machine", "uniflow", "--quiet"])):
        monkeypatch.setenv(env, str(tmp_path / "nowhere"))
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"expsim: error: {env}:") and err.count("\n") == 1
        monkeypatch.delenv(env)
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(tmp_path))  # a directory without the tables
    assert main(["validate", "--machine", "uniflow", "--quiet"]) == 2
    assert "torque.csv" in capsys.readouterr().err
    monkeypatch.delenv("EXPSIM_VALIDATION_DATA")
    monkeypatch.setenv("EXPSIM_DATA", str(tmp_path))  # a directory without machines: say so, not "one of  or"
    assert main(["run", "--geometry", "uniflow"]) == 2
    err = capsys.readouterr().err
    assert "geometries (it holds none)" in err and "one of  or" not in err


def test_a_flag_that_takes_one_value_given_twice_is_one_line(capsys):
    """An outside CLI probe (twenty-first session): the last value won silently (`sweep --rpm 200 --rpm 300`
    ran 300 alone, `scale --sizes 4.3cc --sizes 1l` 1 l alone), where a repeated --p makes a grid."""
    for argv in (["sweep", "--geometry", "uniflow", "--rpm", "200", "--rpm", "300"],
                 ["run", "--p", "10bar", "--p", "12bar"],
                 ["scale", "--geometry", "uniflow", "--sizes", "4.3cc", "--sizes", "1l"]):
        with pytest.raises(SystemExit) as e:  # argparse's exit, as for any flag it refuses
            main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert "given twice" in err and err.count("\n") == 1


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_ctrl_c_inside_a_cycle_kernel_is_an_interrupt_not_a_traceback():
    """An outside probe (twenty-first session): a SIGINT while a compiled cycle kernel ran came back from Numba
    as `SystemError: CPUDispatcher(...) returned a result with an exception set`, a traceback and exit 1."""
    import os
    import signal
    import time

    # a slow single run, about 4 s of cycles after ~1 s of start-up: the interrupt lands inside a cycle kernel. (The
    # Wankel solenoid case at 5 rpm this used to run now ends with a solver error 3.3 s after its start, and a
    # fixed 3 s wait raced it.) The signal goes once the child has spent 1.5 s of CPU, past its imports
    cmd = [sys.executable, "-m", "expander_sim.cli", "run", "--geometry", "pdsim_piston", "--fluid", "air", "--p",
           "10bar", "--rpm", "1"]
    # a suite started in the background inherits SIGINT ignored, and so would the child: give it the default,
    # so that Python installs its KeyboardInterrupt handler as in a terminal
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         env={**os.environ}, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    tick = os.sysconf("SC_CLK_TCK")
    t0 = time.monotonic()
    while p.poll() is None and time.monotonic() - t0 < 60.0:
        with open(f"/proc/{p.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        if (int(fields[11]) + int(fields[12])) / tick >= 1.5:  # utime + stime
            break
        time.sleep(0.05)
    assert p.poll() is None, "the run ended before it could be interrupted: the case is too fast for this test"
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "interrupted" in err and "Traceback" not in err
