"""The joint calibration (expander_sim/validation/joint.py): one solenoid valve for every machine that carries
it, one parameter set per machine across its inlet configurations, fitted on what was measured."""
from __future__ import annotations

import shutil

import pytest

from expander_sim.machine import load_machine
from expander_sim.machine.locations import valves_dir
from expander_sim.validation import joint


@pytest.fixture(scope="module")
def plan():
    p = joint.load_plan()
    assert p is not None
    return p


def test_plan_members_and_names(plan):
    assert {m.label for m in plan.members} == {"uniflow/solenoid", "wankel/port", "wankel/solenoid",
                                                "counterflow/solenoid"}
    names = plan.names()
    assert len(names) == len(set(names))
    assert "solenoid.k_close_delay" in names and "wankel.apex_gap_m" in names


def test_one_valve_one_range_and_starting_value(plan):
    # the machines no longer carry their own copies of the valve's parameters: every machine reads the
    # valve file's entry, so the joint parameter is the same Parameter whichever machine it is read from
    valve = {n: load_machine(m).calibration_parameters()[f"solenoid_{n}"]
             for m in ("uniflow", "wankel", "counterflow") for n in plan.valve_parameters["solenoid"]}
    pars = joint.parameters(plan)
    for n in plan.valve_parameters["solenoid"]:
        q = pars[f"solenoid.{n}"]
        assert (q.value, q.min, q.max) == (valve[n].value, valve[n].min, valve[n].max)


def test_run_names_only_where_the_part_acts(plan):
    port = joint.run_names(plan, load_machine("wankel"), "port")
    assert not any(j.startswith("solenoid.") for j in port)           # the port inlet has no solenoid
    assert port["wankel.apex_gap_m"] == "apex_gap_m"
    cf = joint.run_names(plan, load_machine("counterflow"), "solenoid")
    assert cf["solenoid.k_close_delay"] == "solenoid_k_close_delay"    # inlet and exhaust valve
    assert not any(j.startswith("wankel.") for j in cf)


def test_wankel_configurations_share_their_seals(plan):
    spec = load_machine("wankel")
    a = joint.run_names(plan, spec, "port")
    b = joint.run_names(plan, spec, "solenoid")
    shared = {j for j in a if j.startswith("wankel.")}
    assert shared and shared <= set(b)
    for j in shared:  # and the files hold one value for both
        assert spec.calibrated_values("port").get(a[j]) == spec.calibrated_values("solenoid").get(b[j])


def test_fit_points_measured_quantities(plan):
    pts = joint.fit_points(plan)
    kinds = {p["kind"] for p in pts}
    assert {"torque", "mass_flow", "exhaust_quality"} <= kinds
    assert ("torque_brake" in kinds) == plan.fit_brake
    for p in pts:
        if p["kind"] == "torque":   # targets "measured": the p-V torque, never the table's torque
            assert p["meas"] == p["row"]["torque_pv_Nm"]
        if p["kind"] == "exhaust_quality":
            assert p["row"]["fluid"] == "steam" and 0 < p["meas"] <= 1


def test_without_drops_exactly_one_series(plan):
    series = ("wankel", "solenoid", "steam", 10.0)
    rest = plan.without(series)
    left = [p for p in joint.fit_points(rest)
            if (p["row"]["machine"], p["row"]["inlet"], p["row"]["fluid"], float(p["row"]["p_supply_bar"])) == series]
    assert left == []
    assert len(joint.fit_points(rest)) < len(joint.fit_points(plan))
    assert rest.names() == plan.names()


def test_maximum_powers_outside_the_tables_are_fit_points_of_their_series(plan):
    # the Wankel ports' Table 3-10 / App. Table 16 powers at 1500-2000 rpm: the table torque P / omega of the
    # model against them; left out with their series, kept when another series is left out
    from expander_sim.validation import summary

    def powers(p):
        return {(q["row"]["fluid"], float(q["row"]["p_supply_bar"]), q["row"]["rpm"]): q["meas"]
                for q in joint.fit_points(p) if q["kind"] == "torque_table"}

    want = {(f.fluid, f.p_supply_bar, f.rpm): f.torque_Nm for f in summary.outside_powers(["wankel"])}
    assert powers(plan) == want and len(want) == 3
    assert set(powers(plan.without(("wankel", "port", "steam", 10.0)))) == {("steam", 15.0, 2000.0),
                                                                            ("nitrogen", 10.0, 1500.0)}
    assert powers(plan.without(("wankel", "solenoid", "steam", 10.0))) == want
    assert all(q["weight"] == 1.0 and q["scale"] == q["meas"] for q in joint.fit_points(plan)
               if q["kind"] == "torque_table")


def test_an_inlet_without_fit_points_carries_its_machines_fitted_parts(plan):
    # the uni-flow's injector (no 10 bar points) is the same cylinder and crank as its solenoid configuration
    for machine, names in plan.machine_parameters.items():
        spec = load_machine(machine)
        fitted = [m.inlet for m in plan.members if m.machine == machine]
        for inlet in spec.inlets:
            for n in names:
                assert spec.calibrated_values(inlet)[n] == spec.calibrated_values(fitted[0])[n], (machine, inlet, n)


def test_valve_calibrated_values_apply_to_every_machine_carrying_the_valve():
    for m in ("uniflow", "wankel", "counterflow"):
        spec = load_machine(m)
        vals = spec.valve_calibrated_values()
        for k, v in vals.items():
            assert spec.calibrated_values("solenoid")[k] == v
    assert load_machine("uniflow").valve_calibrated_values() == load_machine("counterflow").valve_calibrated_values()


def test_write_valve_calibrated_replaces_its_block(tmp_path):
    p = tmp_path / "solenoid.toml"
    shutil.copy(valves_dir() / "solenoid.toml", p)
    joint.write_valve_calibrated(p, {"k_close_delay": 4.0}, "first")
    joint.write_valve_calibrated(p, {"k_close_delay": 5.0}, "second")
    text = p.read_text()
    assert text.count("[calibrated]") == 1 and "k_close_delay = 5" in text and "second" in text


def test_bound_warning_names_the_joint_parameter(plan):
    q = joint.parameters(plan)["solenoid.k_close_delay"]
    w = joint.joint_bound_warnings(plan, {"solenoid.k_close_delay": q.max}, 0.02)
    assert len(w) == 1 and "solenoid.k_close_delay" in w[0] and "max" in w[0]
    assert joint.joint_bound_warnings(plan, {"solenoid.k_close_delay": 0.5 * (q.min + q.max)}, 0.02) == []


_MEMBER = '[[members]]\npair = "uniflow/solenoid"\nfit = ["steam:10"]\n'


def test_plan_errors_name_the_key(tmp_path):
    from expander_sim.errors import InputError

    p = tmp_path / "joint_fit.toml"
    p.write_text('targets = "measured"\n[[members]]\npair = "uniflow"\nfit = ["steam:10"]\n')
    with pytest.raises(InputError, match="members\\[0\\].pair"):
        joint.load_plan(p)
    p.write_text('targets = "guess"\n')
    with pytest.raises(InputError, match="targets"):
        joint.load_plan(p)
    p.write_text('targets = "measured"\n[[members]]\npair = "wankel/port"\nfit = ["steam:10"]\n'
                 'max_power = ["steam:12"]\n')
    with pytest.raises(InputError, match="wankel/port max_power.*steam:12.*nitrogen:10, steam:10, steam:15"):
        joint.fit_points(joint.load_plan(p))
    # an outside review: a typo'd weight turned the dryness fit off, NaN and negative weights passed, a series
    # without measured torques passed, a bad TOML line was a traceback
    for text, field in (('dryness_wieght = 2.5\n', "joint_fit.toml: dryness_wieght"),
                        ('mass_flow_weight = nan\n', "joint_fit.toml: mass_flow_weight"),
                        ('mass_flow_weight = -3\n', "joint_fit.toml: mass_flow_weight"),
                        ('prior_weight = -1\n', "joint_fit.toml: prior_weight"),
                        ('prior_weight = "yes"\n', "joint_fit.toml: prior_weight"),
                        ('fit_brake = "yes"\n', "joint_fit.toml: fit_brake"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfit = ["stem:10"]\n', "joint_fit.toml: members[0].fit"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfitt = ["steam:10"]\n', "joint_fit.toml: members[0].fitt"),
                        ('targets = \n', "joint_fit.toml"),
                        ('targets = "measured"\n', "joint_fit.toml: members"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfit = []\n', "joint_fit.toml: members[0].fit"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfit = "steam:10"\n', "joint_fit.toml: members[0].fit"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfit = ["steam:10", "steam:10.0"]\n',
                         "joint_fit.toml: members[0].fit"),
                        ('[[members]]\npair = "uniflow/solenoid"\nfit = ["steam:10"]\n'
                         '[[members]]\npair = "uniflow/solenoid"\nfit = ["nitrogen:10"]\n', "joint_fit.toml: members[1].pair"),
                        # a second outside probe: a block's typo dropped its parameters from the fit silently, a name
                        # nothing declares was a KeyError deep in validate's intervals
                        (_MEMBER + '[machines.uniflow]\nparamters = ["ring_gap_m"]\n',
                         "joint_fit.toml: machines.uniflow.paramters"),
                        (_MEMBER + '[machines.uniflow]\nparameters = ["bogus_m"]\n',
                         "joint_fit.toml: machines.uniflow.parameters"),
                        (_MEMBER + '[machines.uniflow]\nparameters = ["ring_gap_m", "ring_gap_m"]\n',
                         "joint_fit.toml: machines.uniflow.parameters"),
                        (_MEMBER + '[valves.solenoid]\nparameters = ["bogus_mm"]\n',
                         "joint_fit.toml: valves.solenoid.parameters"),
                        (_MEMBER + '[machines.nosuch]\nparameters = ["ring_gap_m"]\n', "joint_fit.toml: machines.nosuch"),
                        (_MEMBER + '[valves.nosuch]\nparameters = ["Cd"]\n', "joint_fit.toml: valves.nosuch")):
        p.write_text(text)
        with pytest.raises(InputError) as ei:
            joint.load_plan(p)
        assert ei.value.field == field, str(ei.value)


@pytest.mark.slow
def test_small_joint_fit_moves_inside_the_ranges(tmp_path):
    p = tmp_path / "joint_fit.toml"
    p.write_text('targets = "measured"\n[valves.solenoid]\nparameters = ["k_close_delay"]\n'
                 '[machines.counterflow]\nparameters = ["clearance_cc"]\n'
                 '[[members]]\npair = "counterflow/solenoid"\nfit = ["steam:10"]\n')
    rep = joint.calibrate_joint(joint.load_plan(p), jobs=1, max_evals=4, write=False)
    pars = joint.parameters(joint.load_plan(p))
    assert rep["evaluations"] == 4 and len(rep["points"]) == 5
    for n, v in rep["parameters"].items():
        assert pars[n].min <= v <= pars[n].max


def _row(machine, fluid, rpm):
    from expander_sim.validation import data

    return next(r for r in data.load_torque(machine=machine, fluid=fluid, p_supply_bar=10.0, status="measured")
                if r["rpm"] == rpm)


def test_fit_evaluation_reuses_the_run_of_a_parameter_the_point_does_not_use():
    # a nitrogen point's wall is imposed: the condensation coefficient does not enter its case, so its
    # finite-difference column is the start's run itself (no solve); a parameter it uses is solved again
    from expander_sim.validation.calibrate import _evaluate

    row = _row("wankel", "nitrogen", 300)
    base = _evaluate(("wankel", row, {"h_cond": 12000.0}))
    again = _evaluate(("wankel", row, {"h_cond": 15000.0}, base["state"]))
    assert again["state"].result is base["state"].result
    moved = _evaluate(("wankel", row, {"h_cond": 12000.0, "side_gap_m": 3e-5}, base["state"]))
    assert moved["state"].result is not base["state"].result and moved["torque"] != base["torque"]


def test_warm_started_evaluation_settles_sooner_at_the_same_state():
    # a steam point with its wall solved: from the run at nearby values it settles in fewer cycles than
    # from the cold start, to the same cyclic state within the convergence tolerances. Nearby: the side gap half
    # as wide again as the file's starting 8 um (the 24 um this test once took moves the wall's root by 8 K since
    # the twenty-third session's adiabatic rotor flank, whose housing balance is flatter, -3.8 W/K: from 8 K away a
    # start is no help)
    from expander_sim.validation.calibrate import _evaluate

    row = _row("wankel", "steam", 300)
    base = _evaluate(("wankel", row, {}))
    moved = _evaluate(("wankel", row, {"side_gap_m": 1.2e-5}, base["state"]))
    cold = _evaluate(("wankel", row, {"side_gap_m": 1.2e-5}))
    assert moved["torque"] != base["torque"]
    assert moved["torque"] == pytest.approx(cold["torque"], rel=2e-3)
    assert moved["mass_flow"] == pytest.approx(cold["mass_flow"], rel=2e-3)
    # fewer right-hand sides: the Wankel settles on 120-rotor-degree windows (solver/symmetry.py), so whole
    # cycles are too coarse a count (2.33 against 2.67 here)
    assert moved["state"].result.n_rhs < cold["state"].result.n_rhs


def test_warm_started_fit_is_the_same_whatever_runs_it(tmp_path):
    # each evaluation starts from the best evaluation's end states, carried with the tasks: one process
    # or two give the same fit, bit for bit
    p = tmp_path / "joint_fit.toml"
    p.write_text('targets = "measured"\n[valves.solenoid]\nparameters = ["k_close_delay"]\n'
                 '[machines.counterflow]\nparameters = ["clearance_cc"]\n'
                 '[[members]]\npair = "counterflow/solenoid"\nfit = ["steam:10"]\n')
    plan = joint.load_plan(p)
    one = joint.calibrate_joint(plan, jobs=1, max_evals=5, write=False)
    two = joint.calibrate_joint(plan, jobs=2, max_evals=5, write=False)
    assert one["parameters"] == two["parameters"] and one["cost"] == two["cost"]


def test_fit_says_whether_it_converged_or_spent_its_budget(monkeypatch):
    import numpy as np

    from expander_sim.validation import calibrate

    row = {"machine": "m", "inlet": "i", "fluid": "nitrogen", "p_supply_bar": 10.0, "rpm": 300}

    def linear_point(args):  # a point whose torque is 0.2 + a: the fit's answer is a = 0.3
        _machine, _row, params, *_start = args
        return {"torque": 0.2 + params["a"], "state": None}

    monkeypatch.setattr(calibrate, "_evaluate", linear_point)
    pts = [{"kind": "torque", "row": row, "meas": 0.5, "scale": 0.5, "weight": 1.0}]
    lo, hi, x0 = np.array([0.0]), np.array([1.0]), np.array([0.1])
    done = calibrate.solve(["a"], lo, hi, x0, pts, lambda r, v: v, jobs=1, max_evals=50)
    assert done["stopped"] == "tolerance" and done["evaluations"] < 50
    assert done["x"][0] == pytest.approx(0.3, abs=1e-3)
    short = calibrate.solve(["a"], lo, hi, x0, pts, lambda r, v: v, jobs=1, max_evals=2)
    assert short["stopped"] == "budget" and short["evaluations"] == 2


def test_prior_holds_a_direction_the_points_do_not_fix_at_the_a_priori_values(monkeypatch):
    # one point whose torque is 0.2 + a + b fixes a + b = 0.7 and nothing else. Without a prior the fit ends where
    # its path leaves it (from the start (0.6, 0), about (0.63, 0.07)); with the prior about (0.2, 0.3)
    # it ends at the point of the line nearest the a priori values, (0.3, 0.4): both parameters have one range,
    # so one prior variance, and the prior's pull on a + b is small against the point's
    import numpy as np

    from expander_sim.validation import calibrate

    row = {"machine": "m", "inlet": "i", "fluid": "nitrogen", "p_supply_bar": 10.0, "rpm": 300}

    def point(args):
        _machine, _row, params, *_start = args
        return {"torque": 0.2 + params["a"] + params["b"], "state": None}

    monkeypatch.setattr(calibrate, "_evaluate", point)
    pts = [{"kind": "torque", "row": row, "meas": 0.9, "scale": 0.9, "weight": 1.0}]
    lo, hi, x0 = np.zeros(2), np.ones(2), np.array([0.6, 0.0])
    free = calibrate.solve(["a", "b"], lo, hi, x0, pts, lambda r, v: v, jobs=1, max_evals=60)
    held = calibrate.solve(["a", "b"], lo, hi, x0, pts, lambda r, v: v, jobs=1, max_evals=60,
                           prior=(np.array([0.2, 0.3]), 1.0))
    assert free["x"][0] > 0.5 and sum(free["x"]) == pytest.approx(0.7, abs=1e-3)
    assert held["x"] == pytest.approx([0.3, 0.4], abs=0.02)
    assert sum(held["x"]) == pytest.approx(0.7, abs=5e-3)


def test_plan_reads_the_prior_weight(tmp_path):
    p = tmp_path / "joint_fit.toml"
    p.write_text('prior_weight = 0.5\n[[members]]\npair = "uniflow/solenoid"\nfit = ["steam:10"]\n')
    got = joint.load_plan(p)
    assert got.prior_weight == 0.5 and got.without(("uniflow", "solenoid", "steam", 10.0)).prior_weight == 0.5
