"""``expsim validate`` on the counter-flow (its points are fast): the text report says what is gated, the
interval coverage and the model-form warnings; ``--cross --json`` keeps the record form."""
from __future__ import annotations

import json

from expander_sim.cli import main
from expander_sim.validation import compare
from expander_sim.validation.known_misses import load_known_misses


def _run(args, capsys):
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_text_report_counts_gates_and_known_misses(capsys):
    rc, out, err = _run(["validate", "--machine", "counterflow", "--jobs", "1", "--quiet"], capsys)
    assert rc == 0, err
    n_torque = sum(r["status"] == "measured" for r in compare.torque_rows())
    n_known = sum(k[0] == "torque" for k in load_known_misses())
    assert f"{n_torque} torque points (+-5 %)" in out
    assert f"{n_known} torque" in out.split("known misses")[-1]
    assert "measured torques inside" in out and "median half-width" in out


def test_json_intervals_and_records(capsys):
    rc, out, err = _run(["validate", "--json", "--machine", "counterflow", "--jobs", "1", "--quiet"], capsys)
    assert rc == 0, err
    recs = json.loads(out)
    torque = [r for r in recs if r["quantity"] == "torque"]
    blind = sorted(r["rpm"] for r in torque if r["status"] == "withheld")
    assert blind == [200, 300, 400, 500, 600]  # with 600: the withheld table's own speeds (issue 10)
    for r in torque:
        assert r["torque_sim_lo_Nm"] < r["torque_sim_Nm"] < r["torque_sim_hi_Nm"]
        if r["fluid"] == "steam":  # solved from the wall's heat balance (operating_conditions.csv wall = balance):
            # above the exhaust's saturation (~385 K at 1.31 bar), below the supply's 453 K
            assert 380.0 < r["T_wall_K"] < 453.0
        else:
            assert r["T_wall_K"] == 303.0  # imposed (wall = fixed)
    # a prediction interval: at least z x the series' own rms misfit against the p-V torques it was fitted on
    # (the joint fit's targets), whatever the parameters' and the supply pressure's parts add
    for fluid in ("steam", "nitrogen"):
        rs = [r for r in torque if r["fluid"] == fluid and r["status"] == "measured"]
        rms = (sum(r["error_sim_vs_pv"] ** 2 for r in rs) / len(rs)) ** 0.5
        for r in torque:
            if r["fluid"] == fluid:
                half = (r["torque_sim_hi_Nm"] - r["torque_sim_lo_Nm"]) / 2
                assert half >= 1.959964 * rms * max(abs(r["torque_sim_Nm"]), 0.1) * (1 - 1e-9)


def test_cross_json_names_the_excluded_series(capsys):
    rc, out, err = _run(["validate", "--cross", "--json", "--machine", "counterflow", "--max-evals", "2", "--jobs",
                         "1", "--quiet"], capsys)
    assert rc == 0, err
    recs = json.loads(out)
    assert recs and all(r["excluded_series"].startswith("counterflow/solenoid/") for r in recs)
    assert {r["quantity"] for r in recs} == {"torque"}  # no counter-flow mass flow or dryness was measured
