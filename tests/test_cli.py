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
