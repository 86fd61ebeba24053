"""The runs behind the validation's 95 % intervals, and the intervals themselves.

Every distinct operating point (machine, inlet, fluid, supply pressure, speed) of the torque, mass-flow and
dryness tables runs once at its calibrated values ("base"), once per fitted parameter of its
machine-and-valve pair moved by a finite-difference step, at both ends of its supply-pressure range, and at
p + p_atm (the gauge reading, a separate sensitivity). From these: the sensitivities g = dy/dx of each
prediction, each pair's parameter covariance from its calibration points (the same runs: a calibration
point is a validation point), the model's own misfit variance s^2 on those points per quantity, and the
prediction interval y -+ z sqrt(g^T C g + var_p + s^2 scale^2) (uncertainty.py); for a quantity that is
positive by nature (:data:`LOG_QUANTITIES`) the same terms of ln y, the interval y exp(-+ z s). The numbers
come from ``validation_data/uncertainty.toml``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import data, joint, uncertainty
from .calibrate import calibrated_targets, condition_key, fit_plan, fit_points, residual_scale
from .compare import simulate_tasks

QUANTITY_FIGURE = {"torque": "torque_indicated_Nm", "torque_brake": "torque_brake_Nm", "torque_table": "torque_table_Nm",
                   "mass_flow": "mass_flow_kg_s", "exhaust_quality": "exhaust_quality"}
# the fit quantities whose misfit (Predictions.discrepancy) a prediction's interval carries, first found first:
# the table torque is brake + a constant, so its misfit is the brake torques' where they were fitted (against the
# transducer), else the indicated ones' (against the p-V torque)
MISFIT_OF = {"torque_table": ("torque_brake", "torque")}
# quantities whose interval is log-normal (uncertainty.log_interval): the mass flow is positive and the model's
# misses of it reach -55 % (the uni-flow at 300-400 rpm), where a symmetric interval of that size reaches below
# zero; a torque can be negative (a machine run slower than its friction allows) and the dryness misses by a few
# per cent of a value bounded near 1, so both stay linear
LOG_QUANTITIES = ("mass_flow",)


def fitted_parameters(spec, inlet: str) -> list[dict]:
    """The pair's fitted parameters at their calibrated values: name (the run's), joint (the joint fit's
    name, or the run's), x, lo, hi. A pair the joint fit acts on (:func:`joint.acts_on`) has the joint
    parameters that act on it; another pair its machine file's plan (empty: no fit plan)."""
    cal = spec.calibration_parameters()
    vals = spec.calibrated_values(inlet)
    plan = joint.load_plan()
    if joint.acts_on(plan, spec, inlet):
        names = list(joint.run_names(plan, spec, inlet).items())
    elif inlet in (spec.data.get("calibrate") or {}):
        names = [(n, n) for n in fit_plan(spec, inlet)["parameters"]]
    else:
        return []
    return [{"name": n, "joint": j, "x": vals.get(n, cal[n].value), "lo": cal[n].min, "hi": cal[n].max}
            for j, n in names]


def pressure_range(row: dict, settings: dict) -> tuple[float, float, str]:
    """The supply pressure's range [bar] and its distribution over it (uncertainty.INPUT_DISTRIBUTIONS): the
    series' drift (operating_conditions.csv; ``distribution`` in uncertainty.toml) or, without one, the reading
    -+ the source-pressure sensor's accuracy (``sensor_distribution``); the settings as load_settings checked them."""
    oc = data.operating_conditions(row["machine"], row["inlet"], row["fluid"], row["p_supply_bar"])
    sp = settings["supply_pressure"]
    if oc.get("p_supply_min_bar") is not None and oc.get("p_supply_max_bar") is not None:
        return float(oc["p_supply_min_bar"]), float(oc["p_supply_max_bar"]), sp["distribution"]
    d = sp["sensor_full_scale_bar"]["value"] * sp["sensor_accuracy_fraction_of_full_scale"]["value"]
    return row["p_supply_bar"] - d, row["p_supply_bar"] + d, sp["sensor_distribution"]


@dataclass
class PointRuns:
    """The runs of one operating point: base figures, per-parameter steps and figures, pressure ends."""

    row: dict
    base: dict
    params: list[dict] = field(default_factory=list)       # fitted_parameters() entries + "h", "fig"
    p_range: tuple[float, float] = (0.0, 0.0)
    p_distribution: str = "uniform"  # of the supply pressure over p_range (pressure_range)
    p_lo: dict = field(default_factory=dict)
    p_hi: dict = field(default_factory=dict)
    gauge: dict = field(default_factory=dict)

    def value(self, quantity: str, fig: dict | None = None) -> float | None:
        return (self.base if fig is None else fig).get(QUANTITY_FIGURE[quantity])

    def gradient(self, quantity: str) -> np.ndarray | None:
        y0 = self.value(quantity)
        ys = [self.value(quantity, p["fig"]) for p in self.params]
        if y0 is None or any(y is None for y in ys):
            return None
        return uncertainty.fd_gradient(y0, ys, [p["h"] for p in self.params])


class Predictions:
    """Base figures, intervals and gauge sensitivities of every row run by :func:`run_predictions`."""

    def __init__(self, points: dict[tuple, PointRuns], settings: dict, specs: Callable):
        self.points = points
        self.z = settings["confidence"]["z"]
        self.cov: dict[tuple, np.ndarray | None] = {}
        self.cov_info: dict[tuple, dict] = {}
        # (machine, inlet, fluid, quantity) -> the model's own relative misfit variance on its fit points, and
        # for the LOG_QUANTITIES that of ln(sim / measured)
        self.discrepancy: dict[tuple, float] = {}
        self.log_discrepancy: dict[tuple, float] = {}
        self.joint = joint.load_plan()
        self._joint_cov: tuple[list[str], np.ndarray] | None | bool = False  # not computed yet
        for machine, inlet in sorted({(k[0], k[1]) for k in points}):
            if joint.acts_on(self.joint, specs(machine), inlet):
                self.cov[(machine, inlet)] = self._joint_block(specs, machine, inlet)
            else:
                self.cov[(machine, inlet)] = self._covariance(specs(machine), machine, inlet)

    def figures(self, row: dict) -> dict:
        return self.points[condition_key(row)].base

    def _covariance(self, spec, machine: str, inlet: str) -> np.ndarray | None:
        """C of the pair's calibration fit at its calibrated values (None: no fit plan, or a fit point not
        run or failed)."""
        if inlet not in (spec.data.get("calibrate") or {}):
            return None
        plan = fit_plan(spec, inlet)
        pts = fit_points(machine, inlet, plan["series"], plan["mass_flow_weight"], plan["torque_series"],
                         calibrated_targets(spec, inlet))
        J, r, errors = [], [], []
        for p in pts:
            pr = self.points.get(condition_key(p["row"]))
            if pr is None:
                return None
            y, g = pr.value(p["kind"]), pr.gradient(p["kind"])
            if y is None or g is None:
                return None
            e = (y - p["meas"]) / p["scale"]
            J.append(p["weight"] * g / p["scale"])
            r.append(p["weight"] * (y - p["meas"]) / p["scale"])
            errors.append((p, e))
        pars = fitted_parameters(spec, inlet)
        self._store_discrepancy(errors, len(r), len(pars))
        lo = np.array([q["lo"] for q in pars])
        hi = np.array([q["hi"] for q in pars])
        C = uncertainty.covariance(np.array(J), np.array(r), lo, hi)
        self.cov_info[(machine, inlet)] = {"names": [q["name"] for q in pars], "values": [q["x"] for q in pars],
                                           "sd": np.sqrt(np.diag(C)).tolist(), "m": len(r)}
        return C

    def _joint_block(self, specs: Callable, machine: str, inlet: str) -> np.ndarray | None:
        """The pair's block of the joint fit's covariance (all members' points, all joint parameters)."""
        if self._joint_cov is False:
            self._joint_cov = self._joint_covariance(specs)
        if self._joint_cov is None:
            return None
        names, C = self._joint_cov
        pars = fitted_parameters(specs(machine), inlet)
        idx = [names.index(q["joint"]) for q in pars]
        self.cov_info[(machine, inlet)] = {"names": [q["name"] for q in pars], "values": [q["x"] for q in pars],
                                           "sd": np.sqrt(np.diag(C)[idx]).tolist(), "m": self._joint_m,
                                           "skipped": self._joint_skipped}
        return C[np.ix_(idx, idx)]

    def _joint_covariance(self, specs: Callable) -> tuple[list[str], np.ndarray] | None:
        """C over every joint parameter from the joint fit points (None: a point not run). A point whose
        figure is undefined at the calibrated values or a step from them (no exhaust dryness when the
        exhaust is superheated, a failed run) carries no gradient and is left out of J, counted in
        ``cov_info["skipped"]``."""
        pars = joint.parameters(self.joint, specs)
        names = list(pars)
        J, r, errors = [], [], []
        self._joint_skipped = 0
        for p in joint.fit_points(self.joint):
            pr = self.points.get(condition_key(p["row"]))
            if pr is None:
                return None
            y, g = pr.value(p["kind"]), pr.gradient(p["kind"])
            if y is None or g is None:
                self._joint_skipped += 1
                continue
            row = np.zeros(len(names))
            for q, gj in zip(pr.params, g):
                row[names.index(q["joint"])] = gj
            e = (y - p["meas"]) / p["scale"]
            J.append(p["weight"] * row / p["scale"])
            r.append(p["weight"] * (y - p["meas"]) / p["scale"])
            errors.append((p, e))
        self._joint_m = len(r)
        self._store_discrepancy(errors, len(r), len(names))
        lo = np.array([pars[n].min for n in names])
        hi = np.array([pars[n].max for n in names])
        return names, uncertainty.covariance(np.array(J), np.array(r), lo, hi)

    def _store_discrepancy(self, errors: list[tuple[dict, float]], m: int, n: int) -> None:
        """Each series' and quantity's misfit variance (uncertainty.discrepancy_variance) from the fit points'
        relative errors; the fit's n parameters spent over all its m points. By fluid as well as pair: the
        model's physics differs between steam (condensation, the hot valve seat) and a dry gas, and one
        pair's steam and nitrogen misfits differ by up to ten times (the counter-flow's)."""
        by: dict[tuple, list[float]] = {}
        for p, e in errors:
            r = p["row"]
            by.setdefault((r["machine"], r["inlet"], r["fluid"], p["kind"]), []).append(e)
        for k, es in by.items():
            self.discrepancy[k] = uncertainty.discrepancy_variance(es, m, n)
            # a positive quantity's scale is its measurement, so sim / measured = 1 + e
            if k[3] in LOG_QUANTITIES and all(1.0 + e > 0.0 for e in es):
                self.log_discrepancy[k] = uncertainty.discrepancy_variance(np.log1p(es), m, n)

    def misfit(self, row: dict, kind: str, log: bool = False) -> float | None:
        """The model's misfit variance of ``kind`` (``log``: of its logarithm) for this pair and fluid; for an
        inlet without fit points of its own, the largest of its machine's other inlets on the same fluid: a
        lower bound, since that inlet's own valve was fitted on nothing."""
        table = self.log_discrepancy if log else self.discrepancy
        own = table.get((row["machine"], row["inlet"], row["fluid"], kind))
        if own is not None:
            return own
        other = [v for k, v in table.items() if (k[0], k[2], k[3]) == (row["machine"], row["fluid"], kind)]
        return max(other) if other else None

    def interval(self, quantity: str, row: dict) -> tuple[float | None, float | None]:
        """The 95 % prediction interval (None, None where a run it needs failed): the supply pressure's
        range, the parameters' covariance and the model's own misfit on the fit points of this quantity in
        the same pair and fluid (uncertainty.discrepancy_variance, relative to the scale the fit used,
        calibrate.residual_scale of the prediction). A :data:`LOG_QUANTITIES` figure, where it and its
        pressure ends are positive, takes the same terms in ln y (the misfit of ln(sim / measured), the
        sensitivities g / y) and the log-normal interval; a series with a non-positive fit prediction has no
        log misfit and lends its relative one (the variance of ln y to first order)."""
        pr = self.points[condition_key(row)]
        y = pr.value(quantity)
        ya, yb = pr.value(quantity, pr.p_lo), pr.value(quantity, pr.p_hi)
        if y is None or ya is None or yb is None:
            return None, None
        log = quantity in LOG_QUANTITIES and min(y, ya, yb) > 0.0
        variances = [uncertainty.input_variance(*(np.log([ya, yb]) if log else (ya, yb)), pr.p_distribution)]
        for kind in MISFIT_OF.get(quantity, (quantity,)):
            s2 = self.misfit(row, kind, log=True) if log else None
            if s2 is not None:
                variances.append(s2)
                break
            s2 = self.misfit(row, kind)
            if s2:  # at the scale that fit used
                scale = 1.0 if log else residual_scale(kind, pr.value(kind))
                variances.append(s2 * scale * scale)
                break
        C = self.cov.get((row["machine"], row["inlet"]))
        if pr.params:
            g = pr.gradient(quantity)
            if g is None or C is None:
                return None, None
            variances.append(uncertainty.linear_variance(g / y if log else g, C))
        return uncertainty.log_interval(y, variances, self.z) if log else uncertainty.interval(y, variances, self.z)

    def gauge(self, quantity: str, row: dict) -> float | None:
        """The prediction with the supply pressure read as gauge (p + p_atm): a stated sensitivity."""
        pr = self.points[condition_key(row)]
        return pr.value(quantity, pr.gauge)


def with_joint_rows(rows: list[dict]) -> list[dict]:
    """``rows`` plus every fit point row of the joint fit when one of ``rows`` is a joint member: the joint
    covariance (hence any member's interval) needs the sensitivities of all of them. The rows added are
    marked ``covariance_only``: their parameter steps are run, not their own interval's pressure ends."""
    plan = joint.load_plan()
    if plan is None or not any(plan.member(r["machine"], r["inlet"]) for r in rows):
        return rows
    have = {condition_key(r) for r in rows}
    extra = {}
    for p in joint.fit_points(plan):
        k = condition_key(p["row"])
        if k not in have:
            extra.setdefault(k, {**p["row"], "covariance_only": True})
    return rows + list(extra.values())


def plan_tasks(rows: list[dict], specs: Callable, settings: dict | None = None) -> tuple[list, list, dict]:
    """The runs of every distinct operating point of ``rows``: ``(row, params, p_supply_bar)`` tasks, the
    slot each result fills, and the :class:`PointRuns` (results still empty). A ``covariance_only`` row
    (:func:`with_joint_rows`) gets its base and parameter-step runs only."""
    settings = settings or uncertainty.load_settings()
    frac = settings["parameters"]["fd_step_fraction_of_range"]["value"]
    p_atm = settings["gauge_reading"]["p_atm_bar"]["value"]
    points: dict[tuple, PointRuns] = {}
    tasks, slots = [], []
    for r in rows:
        k = condition_key(r)
        if k in points:
            continue
        lo, hi, dist = pressure_range(r, settings)
        pr = PointRuns(row=r, base={}, p_range=(lo, hi), p_distribution=dist)
        points[k] = pr
        tasks.append((r, None, None))
        slots.append((k, "base", None))
        for i, q in enumerate(fitted_parameters(specs(r["machine"]), r["inlet"])):
            h = uncertainty.fd_step(q["x"], q["lo"], q["hi"], frac)
            pr.params.append({**q, "h": h, "fig": {}})
            tasks.append((r, {q["name"]: q["x"] + h}, None))
            slots.append((k, "param", i))
        if r.get("covariance_only"):
            continue
        for which, p in (("p_lo", pr.p_range[0]), ("p_hi", pr.p_range[1]), ("gauge", r["p_supply_bar"] + p_atm)):
            tasks.append((r, None, p))
            slots.append((k, which, None))
    return tasks, slots, points


def run_predictions(rows: list[dict], specs: Callable, executor=None, progress: Callable | None = None,
                    settings: dict | None = None, warm: bool = True) -> Predictions:
    """Run every distinct operating point of ``rows`` with its perturbations (module docstring).

    Two flat task lists on ``executor``: the base runs (cold-started, as ``expsim run`` would), then every
    step and pressure-end run, each started from its point's converged base state (``warm``; a few cycles
    instead of a cold solve, the same cyclic steady state within the convergence tolerances, so the
    sensitivities within the finite-difference noise: tests/test_intervals_warm.py), the longest points'
    runs first so that no worker idles at the end. ``warm=False``: every run cold-started. A parameter step
    of a point whose wall is solved runs at that point's solved wall temperature (held, not solved again)."""
    settings = settings or uncertainty.load_settings()
    tasks, slots, points = plan_tasks(rows, specs, settings)
    n = len(tasks)
    base = [j for j, s in enumerate(slots) if s[1] == "base"]
    figs = [None] * n
    for j, fig in zip(base, simulate_tasks([tasks[j] for j in base], specs, executor,
                                           progress and (lambda i, _n, r: progress(i, n, r)), catch=True,
                                           keep_state=True)):
        figs[j] = fig
    start = {slots[j][0]: (figs[j].pop("state", None), figs[j].pop("wall_time_s", 0.0)) for j in base}
    wall = {slots[j][0]: figs[j].get("T_wall_K") for j in base}
    rest = sorted((j for j, s in enumerate(slots) if s[1] != "base"), key=lambda j: -start[slots[j][0]][1])

    def step_task(j: int) -> tuple:
        k, which, _i = slots[j]
        r, params, p_bar = tasks[j]
        if which == "param" and wall[k] is not None:
            # a parameter step at the base's solved wall temperature: the step's own wall balance would close
            # anywhere inside its closure band (wall_balance.TOL_W, REL_TOL), whose effect on a 3 % step's
            # response is of the step's own size; the gradient is the one at the point's wall temperature
            r = {**r, "T_wall_hold_K": wall[k]}
        return (r, params, p_bar, start[k][0]) if warm else (r, params, p_bar)

    for j, fig in zip(rest, simulate_tasks([step_task(j) for j in rest], specs, executor,
                                           progress and (lambda i, _n, r: progress(len(base) + i, n, r)),
                                           catch=True)):
        figs[j] = fig
    for (k, which, i), fig in zip(slots, figs):
        pr = points[k]
        if which == "param":
            pr.params[i]["fig"] = fig
        else:
            setattr(pr, which, fig)
    return Predictions(points, settings, specs)


# the keys of a record's measured value and interval, by quantity (the --json contract's)
RECORD_KEYS = {"torque": ("torque_measured_Nm", "torque_sim_lo_Nm", "torque_sim_hi_Nm")}


def coverage(records: list[dict], quantity: str = "torque") -> dict:
    """Share of the measured ``quantity`` values inside their interval and the median relative half-width
    (of |measured|)."""
    meas, lo, hi = RECORD_KEYS.get(quantity, ("measured", "sim_lo", "sim_hi"))
    rs = [r for r in records if r.get("quantity") == quantity and r[meas] is not None and r.get(lo) is not None]
    inside = [r[lo] <= r[meas] <= r[hi] for r in rs]
    hw = [(r[hi] - r[lo]) / 2 / abs(r[meas]) for r in rs]
    return {"n": len(rs), "n_inside": int(sum(inside)), "share_inside": (sum(inside) / len(rs)) if rs else None,
            "median_half_width": float(np.median(hw)) if hw else None}
