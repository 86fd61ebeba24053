"""The interval method (expander_sim/validation/uncertainty.py) against independent references: an exact
linear least-squares problem, a Monte Carlo of a uniform input, and the data file's sources."""
from __future__ import annotations

import numpy as np
import pytest

from expander_sim.validation import uncertainty
from expander_sim.validation.calibrate import bound_warnings
from expander_sim.machine import load_machine


def test_covariance_is_gauss_newton_when_the_range_is_wide():
    # y = a + b t with noise: the textbook covariance s^2 (X^T X)^-1, the range prior negligible
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 40)
    X = np.column_stack([np.ones_like(t), t])
    y = 1.0 + 2.0 * t + rng.normal(0.0, 0.1, t.size)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = X @ beta - y
    s2 = r @ r / (t.size - 2)
    ref = s2 * np.linalg.inv(X.T @ X)
    C = uncertainty.covariance(X, r, np.array([-1e6, -1e6]), np.array([1e6, 1e6]))
    assert C == pytest.approx(ref, rel=1e-6)


def test_prediction_interval_covers_new_measurements_at_its_confidence():
    # Monte Carlo of the textbook regression prediction interval: y = a + b t + N(0, 0.1^2), 20 points,
    # a new measurement at t = 0.7 falls in y_hat -+ z sqrt(g^T C g + s^2) ~95 % of the time (t-quantile of
    # 18 dof: 93.7 %); the parameters' part alone covers far less
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 20)
    X = np.column_stack([np.ones_like(t), t])
    g = np.array([1.0, 0.7])
    z = 1.959964
    hit, hit_params_only, n = 0, 0, 4000
    for _ in range(n):
        y = 1.0 + 2.0 * t + rng.normal(0.0, 0.1, t.size)
        beta, *_ = np.linalg.lstsq(X, y, rcond=None)
        r = X @ beta - y
        C = uncertainty.covariance(X, r, np.array([-1e6, -1e6]), np.array([1e6, 1e6]))
        s2 = uncertainty.discrepancy_variance(r, t.size, 2)
        y_new = 1.0 + 2.0 * 0.7 + rng.normal(0.0, 0.1)
        y_hat = g @ beta
        hit += abs(y_new - y_hat) <= z * np.sqrt(uncertainty.linear_variance(g, C) + s2)
        hit_params_only += abs(y_new - y_hat) <= z * np.sqrt(uncertainty.linear_variance(g, C))
    assert 0.92 <= hit / n <= 0.96
    assert hit_params_only / n < 0.6


def test_discrepancy_variance_shares_the_degrees_of_freedom():
    # one quantity of 10 points among 40 fitted with 8 parameters: mean square x 40/32
    e = np.full(10, 0.2)
    assert uncertainty.discrepancy_variance(e, 40, 8) == pytest.approx(0.04 * 40 / 32)
    assert uncertainty.discrepancy_variance([], 40, 8) == 0.0


def test_unidentified_parameter_keeps_the_variance_of_its_range():
    # the second parameter does not move any residual: its variance is that of a uniform over [lo, hi]
    J = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    r = np.array([0.01, -0.02, 0.01])
    C = uncertainty.covariance(J, r, np.array([0.0, 2.0]), np.array([1.0, 5.0]))
    assert C[1, 1] == pytest.approx(3.0 ** 2 / 12)
    assert C[0, 0] < 1.0 / 12


def test_linear_variance_matches_monte_carlo():
    rng = np.random.default_rng(2)
    C = np.array([[0.04, 0.01], [0.01, 0.09]])
    g = np.array([1.5, -0.7])
    x = rng.multivariate_normal([0.0, 0.0], C, 200_000)
    assert uncertainty.linear_variance(g, C) == pytest.approx(np.var(x @ g), rel=0.02)


@pytest.mark.parametrize("distribution, draw", [
    ("uniform", lambda rng, n: rng.uniform(8.0, 12.0, n)),
    ("triangular", lambda rng, n: rng.triangular(8.0, 10.0, 12.0, n)),
])
def test_input_variance_matches_monte_carlo(distribution, draw):
    rng = np.random.default_rng(3)
    p = draw(rng, 400_000)
    y = 0.05 * p + 0.1  # a prediction linear in the supply pressure
    var = uncertainty.input_variance(0.05 * 8 + 0.1, 0.05 * 12 + 0.1, distribution)
    assert var == pytest.approx(np.var(y), rel=0.01)


def test_input_variance_names_an_unknown_distribution():
    with pytest.raises(ValueError, match="'normal': one of uniform, triangular"):
        uncertainty.input_variance(1.0, 2.0, "normal")


def test_supply_pressure_distributions_from_the_settings():
    """The steam series' drift range takes the settings' distribution (triangular: 3.6, '10 bar was held for
    most of the time'), a series without one the sensor's band (uniform); an unknown name is one line."""
    from expander_sim.errors import InputError
    from expander_sim.validation import intervals

    settings = uncertainty.load_settings()
    steam = {"machine": "uniflow", "inlet": "solenoid", "fluid": "steam", "p_supply_bar": 10.0}
    n2 = {**steam, "fluid": "nitrogen"}
    assert intervals.pressure_range(steam, settings) == (8.0, 12.0, "triangular")
    lo, hi, dist = intervals.pressure_range(n2, settings)
    assert (lo, hi, dist) == (pytest.approx(9.5), pytest.approx(10.5), "uniform")



def test_the_settings_file_is_checked_at_load(tmp_path, monkeypatch):
    """A distribution's name (or a typo of its key) and an unknown key in a known section were passed over by
    load_settings, the first failing only later, inside the intervals (an outside review)."""
    import shutil

    from expander_sim.errors import InputError
    from expander_sim.paths import data_root

    d = tmp_path / "vd"
    shutil.copytree(data_root() / "validation_data", d)
    monkeypatch.setenv("EXPSIM_VALIDATION_DATA", str(d))
    f = d / "uncertainty.toml"
    text = f.read_text()
    for old, new, field in (('distribution = "triangular"', 'distribution = "gaussian"', "supply_pressure.distribution"),
                            ('distribution = "triangular"', 'distributon = "triangular"', "supply_pressure.distributon"),
                            ("bound_warning_fraction =", "bound_warning_fracton =", "parameters.bound_warning_fracton")):
        f.write_text(text.replace(old, new, 1))
        with pytest.raises(InputError) as ei:
            uncertainty.load_settings()
        assert ei.value.field == f"uncertainty.toml: {field}", str(ei.value)


def test_interval_adds_independent_variances():
    lo, hi = uncertainty.interval(1.0, [0.03 ** 2, 0.04 ** 2], 1.959964)
    assert (hi - lo) / 2 == pytest.approx(1.959964 * 0.05)
    assert (lo + hi) / 2 == pytest.approx(1.0)


def test_fd_step_stays_inside_the_range():
    assert uncertainty.fd_step(0.5, 0.0, 1.0, 0.03) == pytest.approx(0.03)
    assert uncertainty.fd_step(0.99, 0.0, 1.0, 0.03) == pytest.approx(-0.03)
    g = uncertainty.fd_gradient(1.0, [1.3, 0.8], [0.1, -0.2])
    assert g == pytest.approx([3.0, 1.0])


def test_near_bound():
    assert uncertainty.near_bound(9.998, 0.3, 10.0, 0.02) == "max"
    assert uncertainty.near_bound(0.31, 0.3, 10.0, 0.02) == "min"
    assert uncertainty.near_bound(5.0, 0.3, 10.0, 0.02) is None


def test_bound_warnings_name_the_parameter():
    # a pair's own fitted parameter (the valve's are the joint fit's: tests/test_joint.py)
    spec = load_machine("uniflow")
    cal = spec.calibration_parameters()["ring_gap_m"]
    w = bound_warnings(spec, "solenoid", values={"ring_gap_m": cal.max})
    assert len(w) == 1 and "ring_gap_m" in w[0] and "max" in w[0]
    mid = 0.5 * (cal.min + cal.max)
    assert bound_warnings(spec, "solenoid", values={"ring_gap_m": mid}) == []


def test_settings_have_sources():
    s = uncertainty.load_settings()
    assert 0.9 < s["confidence"]["value"] < 1.0
    for block in ("supply_pressure", "gauge_reading", "parameters"):
        for k, v in s[block].items():
            if isinstance(v, dict):
                assert v.get("source"), f"{block}.{k} has no source"


def test_an_inlet_fitted_on_nothing_carries_its_machines_joint_parameters_and_misfit():
    # the uni-flow's injector has no 10 bar points: its interval spreads the joint fit's uncertainty of the
    # cylinder's ring gap and friction, and at least the misfit its machine shows on the same fluid elsewhere
    from expander_sim.validation import intervals, joint

    plan = joint.load_plan()
    spec = load_machine("uniflow")
    assert joint.acts_on(plan, spec, "injector") and joint.acts_on(plan, spec, "solenoid")
    pars = intervals.fitted_parameters(spec, "injector")
    assert {q["joint"] for q in pars} == {f"uniflow{joint.SEP}{n}" for n in plan.machine_parameters["uniflow"]}
    assert all(q["x"] == spec.calibrated_values("solenoid")[q["name"]] for q in pars)
    pdsim = load_machine("pdsim_piston")
    assert not joint.acts_on(plan, pdsim, pdsim.inlets[0])
    pred = intervals.Predictions.__new__(intervals.Predictions)
    pred.discrepancy = {("uniflow", "solenoid", "nitrogen", "torque"): 0.004,
                        ("uniflow", "solenoid", "steam", "torque"): 0.09}
    row = {"machine": "uniflow", "inlet": "injector", "fluid": "nitrogen"}
    assert pred.misfit(row, "torque") == 0.004
    assert pred.misfit({**row, "inlet": "solenoid"}, "torque") == 0.004
    assert pred.misfit({**row, "fluid": "CO2"}, "torque") is None


def test_log_interval_covers_multiplicative_errors_and_stays_positive():
    # Monte Carlo: measurements scatter about the model by a factor exp(N(0, 0.6^2)) (the size of the
    # uni-flow's steam mass-flow misses, ln 0.46 = -0.78); the log-normal interval with that s holds ~95 % of
    # them and never reaches zero, where the symmetric interval of the same relative size, y (1 -+ z 0.6), does
    rng = np.random.default_rng(7)
    z, s, y = 1.959964, 0.6, 2.0e-4
    lo, hi = uncertainty.log_interval(y, [s * s], z)
    meas = y * np.exp(rng.normal(0.0, s, 20000))
    assert 0.94 <= np.mean((meas >= lo) & (meas <= hi)) <= 0.96
    assert lo > 0.0 and lo * hi == pytest.approx(y * y)
    assert uncertainty.interval(y, [(s * y) ** 2], z)[0] < 0.0
    with pytest.raises(ValueError):
        uncertainty.log_interval(0.0, [s * s], z)


def test_a_mass_flow_interval_is_log_normal_about_the_prediction():
    # the prediction's interval takes the misfit of ln(sim / measured) of its series' fit points, the
    # pressure ends in ln y and the parameters' sensitivities relative to y; a torque stays linear
    from expander_sim.validation import intervals
    from expander_sim.validation.calibrate import condition_key

    row = {"machine": "uniflow", "inlet": "solenoid", "fluid": "steam", "p_supply_bar": 10, "rpm": 300}
    pr = intervals.PointRuns(row=row, base={"mass_flow_kg_s": 2e-4, "torque_indicated_Nm": 0.4},
                             p_lo={"mass_flow_kg_s": 1.8e-4, "torque_indicated_Nm": 0.36},
                             p_hi={"mass_flow_kg_s": 2.2e-4, "torque_indicated_Nm": 0.44})
    pred = intervals.Predictions.__new__(intervals.Predictions)
    pred.points, pred.z, pred.cov = {condition_key(row): pr}, 1.959964, {}
    pred.discrepancy, pred.log_discrepancy = {}, {}
    errors = [({"row": row, "kind": "mass_flow"}, e) for e in (-0.54, -0.52, -0.08, 0.02)]
    errors += [({"row": row, "kind": "torque"}, e) for e in (-0.54, -0.52, -0.08, 0.02)]
    pred._store_discrepancy(errors, 8, 0)
    s2 = np.mean(np.log1p([-0.54, -0.52, -0.08, 0.02]) ** 2)
    assert pred.log_discrepancy[("uniflow", "solenoid", "steam", "mass_flow")] == pytest.approx(s2)
    assert ("uniflow", "solenoid", "steam", "torque") not in pred.log_discrepancy
    lo, hi = pred.interval("mass_flow", row)
    s = np.sqrt(s2 + (np.log(2.2e-4) - np.log(1.8e-4)) ** 2 / 12)
    assert (lo, hi) == pytest.approx((2e-4 * np.exp(-1.959964 * s), 2e-4 * np.exp(1.959964 * s)))
    tlo, thi = pred.interval("torque", row)
    hw = 1.959964 * np.sqrt(np.mean(np.square([-0.54, -0.52, -0.08, 0.02])) * 0.4 ** 2 + 0.08 ** 2 / 12)
    assert (tlo, thi) == pytest.approx((0.4 - hw, 0.4 + hw))
