"""Cross-validation (expander_sim/validation/cross.py): a left-out series is never predicted by values that
saw it, and the records keep the validate record form."""
from __future__ import annotations

import pytest

from expander_sim.machine import load_machine
from expander_sim.validation import cross
from expander_sim.validation.calibrate import fit_plan, without_series


def test_without_series_drops_the_series_everywhere():
    plan = fit_plan(load_machine("uniflow"), "solenoid")
    rest = without_series(plan, [("nitrogen", 10.0)])
    assert ("nitrogen", 10.0) not in rest["series"] + rest["torque_series"]
    assert rest["series"] == [s for s in plan["series"] if s != ("nitrogen", 10.0)]
    assert rest["parameters"] == plan["parameters"]


def test_pair_series_are_the_measured_10_bar_series():
    assert sorted(cross.pair_series("uniflow", "solenoid")) == [("nitrogen", 10.0), ("steam", 10.0)]


def test_series_left_with_nothing_to_fit_uses_starting_values():
    # the counter-flow plan fits steam only: leaving steam out leaves no point, so no calibrated value may be used
    spec = load_machine("counterflow")
    fit = cross.cross_fit("counterflow", spec, "solenoid", ("steam", 10.0), 1, 1, None, None)
    cal = spec.calibration_parameters()
    assert fit["evaluations"] == 0
    assert fit["values"] == {n: cal[n].value for n in fit_plan(spec, "solenoid")["parameters"]}
    assert fit["values"] != spec.calibrated_values("solenoid")


def test_cross_records_name_the_excluded_series(monkeypatch):
    from expander_sim.executor import Executor
    from expander_sim.validation import calibrate

    def no_second_executor(*a, **k):
        raise AssertionError("a fit opened its own executor beside the cross-validation's")

    with Executor(jobs=1) as ex:  # the refits and the predictions on the caller's one executor
        monkeypatch.setattr(calibrate, "Executor", no_second_executor)
        recs = cross.cross_records(["counterflow"], max_evals=1, jobs=1, executor=ex)
    torque = [r for r in recs if r["quantity"] == "torque"]
    assert len(torque) == 10  # 5 steam + 5 nitrogen measured 10 bar points
    for r in torque:
        assert r["excluded_series"] == f"counterflow/solenoid/{r['fluid']}:10"
        assert r["cross_fit"]["stopped"] == "budget"  # one evaluation each: said, not passed off as converged
        assert r["status"] == "measured" and r["torque_sim_Nm"] is not None
        assert r["error_sim"] == pytest.approx((r["torque_sim_Nm"] - r["torque_measured_Nm"])
                                               / abs(r["torque_measured_Nm"]))
    s = cross.cross_summary(recs)
    assert s["n"] == 10 and set(s["series"]) == {"counterflow/solenoid/steam:10", "counterflow/solenoid/nitrogen:10"}


def test_a_plan_of_one_fluid_keeps_only_its_series():
    from expander_sim.validation import joint

    plan = joint.load_plan()
    n2 = plan.only_fluid("nitrogen")
    assert [m.label for m in n2.members] == [m.label for m in plan.members]  # every member has nitrogen runs
    assert all(f == "nitrogen" for m in n2.members for f, _p in m.series + m.max_power)
    assert any(m.max_power for m in n2.members)  # the port's 45.3 W in nitrogen stays (App. Table 16)
    assert cross.plan_fluids(plan) == ["nitrogen", "steam"]


def test_fit_on_nitrogen_only_predicts_every_steam_series(monkeypatch):
    """The "fit on nitrogen only, predict steam" check (issue 10): one joint refit on the nitrogen series alone
    (one evaluation here) predicts the steam series, each record naming its series as left out."""
    from expander_sim.executor import Executor

    with Executor(jobs=1) as ex:
        recs = cross.cross_records(["counterflow"], max_evals=1, jobs=1, executor=ex, fit_fluid="nitrogen")
    torque = [r for r in recs if r["quantity"] == "torque"]
    assert len(torque) == 5 and all(r["fluid"] == "steam" for r in torque)
    for r in torque:
        assert r["excluded_series"] == "counterflow/solenoid/steam:10"
        assert r["cross_fit"]["how"] == "joint refit on the nitrogen series only"
        assert r["torque_sim_Nm"] is not None


@pytest.mark.parametrize("argv, flag", [
    (["validate", "--cross", "--fit-fluid", "water"], "fit-fluid: 'water'"),
    (["validate", "--fit-fluid", "nitrogen"], "fit-fluid: 'nitrogen'"),
    (["validate", "--cross", "--in-sample", "--fit-fluid", "nitrogen"], "fit-fluid: 'nitrogen'"),
])
def test_fit_fluid_errors_name_the_flag(argv, flag, capsys):
    from expander_sim.cli import main

    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0], err


def test_cross_refuses_what_it_would_silently_ignore(capsys):
    """--cross took --write-known-misses and --plots and wrote nothing, and took --targets though every refit was a
    joint one on the joint plan's own targets, its header naming the flag's (an outside probe): each is one line."""
    from expander_sim.cli import main

    for extra, flag in ((["--write-known-misses"], "write-known-misses"), (["--plots", "p"], "plots"),
                        (["--targets", "combined"], "targets")):
        assert main(["validate", "--cross", "--machine", "uniflow", "--max-evals", "1", "--quiet"] + extra) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"expsim: error: {flag}:") and err.count("\n") == 1, err
