"""``expsim calibrate``: fit a machine-and-valve pair's few physical parameters to measured series.

Rules (docs/BRIEF section 5): the parameters are the ones the machine file lists under
``[calibrate.<inlet>] parameters``, each moved only inside its ``[calibration.<name>]`` range; the same
values serve every speed and both fluids; operating conditions come from the test series
(``validation_data/operating_conditions.csv``) and the timings from the thesis's tables, never per point.
The fit minimises, by bounded least squares with a soft-L1 loss of 5 % scale (robust: a point the physics
cannot reach does not pull the others out of the +-5 % band) from the file's starting values (deterministic:
rerun it and get the same answer), the relative torque errors (sim - meas) / max(|meas|, 0.1 N m) of the series listed
under ``fit`` (the 0.1 N m floor is the torque transducer's lower limit, thesis Table 3-1: smaller
readings are weighted as absolute errors) and, where ``mass_flow_weight`` > 0, the relative errors of the
measured steam mass flows of the same series (``torque_fit`` may restrict the torque to some of the series,
with the reason in the machine file). The result is written back into the machine file as
``[calibrated.<inlet>]``, with the residuals as comments.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Callable

import numpy as np

from ..durable import replace_files, writable
from ..errors import InputError
from ..executor import Executor
from ..machine import load_machine
from . import data
from . import sqa_line
from .compare import run_figures, simulate_state, with_line, worker_spec

TORQUE_FLOOR_NM = 0.1  # transducer lower limit (thesis Table 3-1: 0.1 N m to 20 N m)
ROBUST_SCALE = 0.05    # soft-L1 loss scale: the +-5 % gate


def calibrated_targets(spec, inlet: str) -> str:
    """The torque targets the file's ``[calibrated.<inlet>]`` values were fitted on (``fit_targets``)."""
    return str(((spec.data.get("calibrated") or {}).get(inlet) or {}).get("fit_targets", "table"))


def fit_plan(spec, inlet: str) -> dict:
    """The machine file's ``[calibrate.<inlet>]``: parameters, fitted series, mass-flow weight."""
    block = (spec.data.get("calibrate") or {}).get(inlet)
    if not block:
        raise InputError(f"{spec.label}: calibrate.{inlet}", "missing",
                         "a table with parameters = [...] and fit = [\"steam:10\", ...]")
    params = list(block.get("parameters", []))
    cal = spec.calibration_parameters()
    for p in params:
        if p not in cal:
            raise InputError(f"calibrate.{inlet}.parameters", p, "names of [calibration.*] entries: "
                             + ", ".join(sorted(cal)))
    series = []
    for s in block.get("fit", []):
        fluid, p = s.split(":")
        series.append((fluid, float(p)))
    # optional: the series whose TORQUE is fitted (default: all of ``fit``); the steam mass flows of every
    # ``fit`` series are still fitted. For a series whose measured torque the physics cannot reach at the
    # stated conditions (reason in the machine file), so that it is reported as a miss, not fitted.
    torque_series = series
    if "torque_fit" in block:
        torque_series = []
        for s in block["torque_fit"]:
            fluid, p = s.split(":")
            torque_series.append((fluid, float(p)))
    return {"parameters": params, "series": series, "torque_series": torque_series,
            "mass_flow_weight": float(block.get("mass_flow_weight", 0.0))}


TARGETS = ("table", "measured", "combined")


def motored_friction_Nm(machine: str) -> float | None:
    """The motored friction torque the thesis added back to the transducer reading (3.5.1: table torque =
    reading + this), from other_measurements.csv; None where the thesis does not give it."""
    for r in data.load_other_measurements():
        if r["quantity"] == "friction_torque_mean" and r["machine"] == machine:
            return -float(r["value"])  # printed as -0.3 N m ('actual torque = recorded - friction')
    return None


def residual_scale(kind: str, value: float) -> float:
    """What a fit point's error is relative to: |value|, for a torque at least the transducer's lower limit
    (``TORQUE_FLOOR_NM``: smaller readings count as absolute errors)."""
    return max(abs(value), TORQUE_FLOOR_NM) if kind.startswith("torque") else abs(value)


def torque_point(kind: str, r: dict, meas: float) -> dict:
    """A fit point of a torque ``kind`` of row ``r`` against ``meas`` [N m], at its residual scale, weight 1."""
    return {"kind": kind, "row": r, "meas": meas, "scale": residual_scale(kind, meas), "weight": 1.0}


def combined_torque_point(r: dict) -> dict:
    """The indicated torque against the thesis's two readings of the same work (issue 10 item 3): the p-V
    torque (pressure sensor and crank angle, Eq. 3.1/3.2) and the table torque (transducer plus motored
    friction, 3.5.1), where a point has both. The target is their mean; their disagreement is a
    measurement uncertainty of that mean, half the difference read as one standard deviation, added in
    quadrature to the +-5 % gate: the residual's scale is |mean| sqrt(1 + (d / (2 x 0.05 |mean|))^2). Where
    they agree within the gate the point counts as a plain relative error; where the two readings of
    one work differ by 40 % (uni-flow steam) or 600 % (counter-flow nitrogen) it weighs in proportion less.
    A point with one reading is that reading's relative error."""
    table, pv = r["torque_measured_Nm"], r.get("torque_pv_Nm")
    if pv is None:
        return torque_point("torque", r, table)
    mean = 0.5 * (table + pv)
    base = residual_scale("torque", mean)
    half = 0.5 * abs(pv - table)
    return {"kind": "torque", "row": r, "meas": mean, "weight": 1.0,
            "scale": base * math.sqrt(1.0 + (half / (ROBUST_SCALE * base)) ** 2)}


def fit_points(machine: str, inlet: str, series: list[tuple[str, float]], mass_flow_weight: float,
               torque_series: list[tuple[str, float]] | None = None, targets: str = "table") -> list[dict]:
    """The points a fit compares: ``targets`` "table", the table's torque (transducer + motored friction)
    against the indicated torque, for ``torque_series``; "measured" (issue 10), the indicated torque against
    the thesis's p-V torque and, where the motored friction is known, the brake torque (friction model)
    against the transducer reading, for every ``series`` (the p-V torques are physically reachable, the
    reason ``torque_fit`` excludes some series' table torques does not apply); "combined", the indicated
    torque against both readings of the indicated work, weighted by their agreement
    (:func:`combined_torque_point`), for every ``series``; plus the steam mass flows."""
    if targets not in TARGETS:
        raise InputError("targets", targets, " or ".join(TARGETS))
    pts = []
    friction = motored_friction_Nm(machine) if targets == "measured" else None
    for fluid, p in series:
        if targets == "table" and torque_series is not None and (fluid, p) not in torque_series:
            rows = []
        else:
            rows = data.load_torque(machine=machine, inlet=inlet, fluid=fluid, p_supply_bar=p, status="measured")
        for r in rows:
            if targets == "table":
                pts.append(torque_point("torque", r, r["torque_measured_Nm"]))
                continue
            if targets == "combined":
                pts.append(combined_torque_point(r))
                continue
            if r.get("torque_pv_Nm") is not None:
                pts.append(torque_point("torque", r, r["torque_pv_Nm"]))
            if friction is not None:
                pts.append(torque_point("torque_brake", r, r["torque_measured_Nm"] - friction))
        if mass_flow_weight > 0:
            for r in data.load_mass_flow(machine=machine, inlet=inlet, fluid=fluid, p_supply_bar=p, flag="m"):
                pts.append({"kind": "mass_flow", "row": r, "meas": r["mass_flow_kg_s"],
                            "scale": residual_scale("mass_flow", r["mass_flow_kg_s"]), "weight": mass_flow_weight})
    return pts


def _evaluate(args) -> dict | None:
    """The figures a fit point can compare, of one row at ``params`` (None: the run failed), and its end
    state (``"state"``). ``start`` (optional fourth item): the point's run at the fit's best values so far
    (an api.RunState): the run starts from its end state, or is that run when its case is the same (a
    finite-difference step of a parameter this point does not use); a run that fails from it is tried
    again from the cold start."""
    machine, row, params, *start = args
    try:
        res, state = simulate_state(row, spec=worker_spec(machine), params=params, calibrated=False,
                                    start=start[0] if start else None, retry_cold=True)
    except Exception:  # noqa: BLE001 - a failed point costs the fit, it must not stop it
        return None
    fig = run_figures(res, row)  # the SQA's reading, the machine's own dryness and the line's k, as validate has them
    return {"torque": res.torque_indicated_Nm, "torque_brake": res.torque_brake_Nm, "mass_flow": res.mass_flow_kg_s,
            "torque_table": fig["torque_table_Nm"],
            **{q: fig[q] for q in ("exhaust_quality", "exhaust_quality_machine", "sqa_dx_per_ua")}, "state": state}


def condition_key(r: dict) -> tuple:
    """The operating point of a table row: machine, inlet, fluid, supply pressure [bar], speed [rpm]."""
    return (r["machine"], r["inlet"], r["fluid"], float(r["p_supply_bar"]), int(r["rpm"]))


def check_measured_series(where: str, machine: str, inlet: str, series) -> None:
    """Each (fluid, supply bar) of ``series`` has measured torques of the pair, else an InputError naming
    ``where`` and the series there are: a typo ("stem:10") or an untested pressure, not a fit on nothing."""
    have = sorted({(r["fluid"], float(r["p_supply_bar"]))
                   for r in data.load_torque(machine=machine, inlet=inlet, status="measured")})
    for fluid, p in series:
        if (fluid, float(p)) not in have:
            raise InputError(where, f"{fluid}:{p:g}", f"a series with measured torques of {machine}/{inlet} in "
                             "validation_data/torque.csv (" + (", ".join(f"{f}:{q:g}" for f, q in have)
                                                               or "it has none") + ")")


def without_series(plan: dict, exclude: list[tuple[str, float]]) -> dict:
    """The fit plan with the series ``exclude`` (``(fluid, p_supply_bar)``) left out of every list."""
    keep = [s for s in plan["series"] if s not in exclude]
    return {**plan, "series": keep, "torque_series": [s for s in plan["torque_series"] if s not in exclude]}


def calibrate(machine: str, inlet: str, jobs: int | None = None, max_evals: int = 60,
              progress: Callable | None = None, write: bool = True, scheduler: str | None = None,
              exclude: list[tuple[str, float]] | None = None, targets: str = "table",
              executor: Executor | None = None) -> dict:
    """Fit the pair, write ``[calibrated.<inlet>]`` into the machine file (if ``write``), return a report.

    ``exclude`` leaves those series out of the fit (cross-validation; never written); ``targets`` chooses
    the measured quantities the torque is compared with (:func:`fit_points`). Each objective
    evaluation runs its points on ``jobs`` worker processes (``None``: all cores) or a dask ``scheduler``,
    the same workers for every evaluation (or on ``executor``, a caller's open one, left open: a
    cross-validation's many fits and its predictions share one pool); the fit is the same whatever runs
    it. The jointly fitted valve values (``[calibrated]`` of the valve files, :mod:`.joint`) are held:
    this fits the pair's own."""
    spec = load_machine(machine)
    inlet = spec._check_inlet(inlet)
    plan = fit_plan(spec, inlet)
    for key, series in (("fit", plan["series"]), ("torque_fit", plan["torque_series"])):
        check_measured_series(f"{spec.label}: calibrate.{inlet}.{key}", machine, inlet, series)
    if exclude:
        plan = without_series(plan, exclude)
        write = False
    names = plan["parameters"]
    cal = spec.calibration_parameters()
    lo = np.array([cal[n].min for n in names])
    hi = np.array([cal[n].max for n in names])
    if write:  # a file the fit could not write back is said now, not after the fit's minutes
        writable("calibrate", spec.path)
    x0 = np.array([cal[n].value for n in names])  # the file's own values, not a previous fit
    pts = fit_points(machine, inlet, plan["series"], plan["mass_flow_weight"], plan["torque_series"], targets)
    if not pts:
        raise InputError("calibrate", f"{machine}/{inlet}", "series with measured points to fit")
    held = {k: v for k, v in spec.valve_calibrated_values().items() if k not in names}
    best = solve(names, lo, hi, x0, pts, lambda row, values: {**held, **values}, jobs=jobs, scheduler=scheduler,
                 max_evals=max_evals, progress=progress, executor=executor)
    values = {n: float(v) for n, v in zip(names, best["x"])}
    report = {"machine": machine, "inlet": inlet, "parameters": values, "evaluations": best["evaluations"],
              "stopped": best["stopped"], "cost": best["cost"], "series": [f"{f}:{p:g}" for f, p in plan["series"]],
              "torque_series": [f"{f}:{p:g}" for f, p in plan["torque_series"]],
              "mass_flow_weight": plan["mass_flow_weight"], "targets": targets,
              "points": report_points(pts, best["sims"])}
    if write:
        write_calibrated(spec.path, inlet, report)
    return report


def solve(names: list[str], lo: np.ndarray, hi: np.ndarray, x0: np.ndarray, pts: list[dict],
          run_params: Callable[[dict, dict], dict], jobs: int | None = None, scheduler: str | None = None,
          max_evals: int = 60, progress: Callable | None = None, fit_line: bool = False,
          executor: Executor | None = None, prior: tuple[np.ndarray, float] | None = None) -> dict:
    """Bounded soft-L1 least squares of the points ``pts`` over the parameters ``names`` (module docstring).

    ``run_params(row, values)`` gives the calibration overrides a point's run takes from the parameter
    values ``{name: value}`` (the joint fit maps its shared names onto each machine's). Each objective
    evaluation runs every distinct operating point once, on ``jobs`` workers or a dask ``scheduler``.
    ``fit_line``: the exhaust line's UA (:mod:`.sqa_line`) is fitted too, profiled out of the dryness points
    in closed form at each evaluation (it enters nothing else), and returned as ``line_ua``.
    ``prior``: (centre, weight), a Gaussian prior on each parameter about its a priori value (``centre``, the
    files' values) with the variance (hi - lo)^2 / 12 of the uniform prior over its range that the prediction
    intervals assume (uncertainty.covariance), so that the fit and its covariance come from one posterior: one
    residual per parameter, ROBUST_SCALE sqrt(12 weight) (x - centre) / (hi - lo), at the fit's robust scale.
    A direction the points do not fix (two leaks that trade) then stays near the a priori values instead of
    wandering wherever the optimiser's path leaves it; a parameter the points do fix hardly feels it (moved
    across its whole range it costs what one point missing its +-5 % gate by 3.5 times does).
    Returns the best values seen (``x``), their cost, simulated figures (``sims``), the evaluations and why
    the fit stopped (``stopped``: "tolerance", least_squares' own test, or "budget", ``max_evals`` spent:
    then the values depend on the path the fit took, not only on the data)."""
    from scipy.optimize import least_squares  # noqa: PLC0415 - only the calibration needs it

    own = executor is None
    ex = Executor(jobs=jobs, scheduler=scheduler, fluids=[p["row"]["fluid"] for p in pts]) if own else executor
    n_eval = [0]
    best = {"cost": math.inf, "x": x0, "sims": None, "line_ua": None, "stopped": "tolerance"}

    def to_values(z):
        x = lo + np.clip(z, 0.0, 1.0) * (hi - lo)
        return {n: float(v) for n, v in zip(names, x)}, x

    # one run per operating point: a point's p-V and brake torques, mass flow and dryness share it
    uniq = list({condition_key(p["row"]): p["row"] for p in pts}.items())
    slot = {k: i for i, (k, _r) in enumerate(uniq)}
    # each point's run at the best values so far: every later evaluation starts there. A trust-region
    # step and the finite-difference columns are taken about the best point, so a point settles from a
    # nearby cyclic state in a few cycles, and a column of a parameter it does not use is that same run
    # (api.case_digest) at no cost. Carried with the tasks, so the fit is the same whatever runs it.
    starts: list = [None] * len(uniq)

    def residuals(z):
        values, x = to_values(z)
        runs = ex.map(_evaluate, [(r["machine"], r, run_params(r, values), starts[i])
                                  for i, (_k, r) in enumerate(uniq)])
        states = [None if run is None else run.pop("state") for run in runs]
        ua = line_ua(runs) if fit_line else None
        sims = []
        for p in pts:
            run = runs[slot[condition_key(p["row"])]]
            if run is not None and ua is not None and p["kind"] == "exhaust_quality":
                sims.append(with_line(run["exhaust_quality_machine"], run["sqa_dx_per_ua"], ua))
            else:
                sims.append(None if run is None else run[p["kind"]])
        r = np.array([p["weight"] * ((s - p["meas"]) / p["scale"] if s is not None else 10.0)
                      for p, s in zip(pts, sims)])
        if prior_w:
            r = np.concatenate([r, prior_w * (np.clip(z, 0.0, 1.0) - z_prior)])
        n_eval[0] += 1
        f2 = ROBUST_SCALE ** 2  # the soft-L1 cost least_squares minimises (reported and kept as "best")
        cost = float(np.sum(2.0 * f2 * (np.sqrt(1.0 + r ** 2 / f2) - 1.0)))
        if cost < best["cost"]:
            best.update(cost=cost, x=x, sims=sims, line_ua=ua)
            starts[:] = [s if s is not None else old for s, old in zip(states, starts)]
        if progress:
            progress(n_eval[0], cost, values)
        if n_eval[0] >= max_evals:
            raise _Budget()
        return r

    dry = [p for p in pts if p["kind"] == "exhaust_quality"]
    ua_lo, ua_hi = sqa_line.bounds()

    def line_ua(runs) -> float | None:
        got = [(runs[slot[condition_key(p["row"])]], p) for p in dry]
        got = [(r, p) for r, p in got if r is not None and r["exhaust_quality_machine"] is not None
               and r["sqa_dx_per_ua"] is not None]
        if not got:
            return None
        return sqa_line.profile_ua([r["exhaust_quality_machine"] for r, _p in got], [r["sqa_dx_per_ua"] for r, _p in got],
                                   [p["meas"] for _r, p in got], [p["weight"] / p["scale"] for _r, p in got],
                                   ua_lo, ua_hi)

    z0 = (x0 - lo) / (hi - lo)
    prior_w, z_prior = 0.0, None  # no prior residuals without a prior or at weight 0
    if prior is not None and prior[1] > 0:
        prior_w = ROBUST_SCALE * math.sqrt(12.0 * prior[1])
        z_prior = (np.asarray(prior[0], float) - lo) / (hi - lo)
    try:
        # robust loss: a point the physics cannot reach (an outlier of tens of percent) must not drag
        # every other point out of the +-5 % band; residuals below ~5 % count as plain least squares
        least_squares(residuals, z0, bounds=(0.0, 1.0), diff_step=0.03, x_scale=1.0, xtol=1e-3,
                      ftol=1e-4, max_nfev=max_evals, loss="soft_l1", f_scale=ROBUST_SCALE)
    except _Budget:
        best["stopped"] = "budget"
    finally:
        if own:
            ex.close()
    return {**best, "evaluations": n_eval[0]}


def report_points(pts: list[dict], sims: list) -> list[dict]:
    """Each fit point with its simulated figure and relative error (the report and the file comments)."""
    out = []
    for p, s in zip(pts, sims):
        r = p["row"]
        out.append({"kind": p["kind"], "machine": r["machine"], "inlet": r["inlet"], "fluid": r["fluid"],
                    "p_supply_bar": r["p_supply_bar"], "rpm": r["rpm"], "measured": p["meas"], "sim": s,
                    "error": None if s is None else data.relative_error(s, p["meas"])})
    return out


def bound_warning(label: str, x: float, lo: float, hi: float, fraction: float) -> str | None:
    """The model-form warning for a fitted value ``x`` within ``fraction`` of its range [lo, hi] from a
    bound (issue 10: the fit is bending the form), or None."""
    from .uncertainty import near_bound  # noqa: PLC0415 - keeps this module's imports light

    side = near_bound(x, lo, hi, fraction)
    if not side:
        return None
    return (f"model-form warning: {label} = {x:.6g} is within {100 * fraction:g} % of its {side} "
            f"({lo:g} .. {hi:g}): the fit is bending the model")


def bound_warnings(spec, inlet: str, values: dict[str, float] | None = None, fraction: float = 0.02) -> list[str]:
    """Model-form warnings: each fitted parameter of the pair (``values``, default the file's calibrated
    ones) that lies within ``fraction`` of its range from a bound (issue 10: the fit is bending the form)."""
    if inlet not in (spec.data.get("calibrate") or {}):
        return []
    cal = spec.calibration_parameters()
    values = spec.calibrated_values(inlet) if values is None else values
    out = []
    for n in fit_plan(spec, inlet)["parameters"]:
        if n not in values:
            continue
        lo, hi = cal[n].min, cal[n].max
        w = bound_warning(f"{spec.name}/{inlet} {n}", values[n], lo, hi, fraction)
        if w:
            out.append(w)
    return out


class _Budget(Exception):
    pass


def write_calibrated(path: Path, inlet: str, report: dict, edits: dict | None = None) -> None:
    """Replace (or append) the ``[calibrated.<inlet>]`` block of a machine file, between markers (into
    ``edits``, see :func:`replace_block`)."""
    writer = report.get("writer") or f"expsim calibrate --geometry {report['machine']} --inlet {inlet}"
    begin = f"# >>> calibrated.{inlet} (written by `{writer}`; do not edit by hand)"
    end = f"# <<< calibrated.{inlet}"
    if report.get("shared_from"):  # the machine's own hardware, fitted on another inlet's points (joint.py)
        lines = [begin, f"# the machine's parts this inlet shares with {report['shared_from']}, fitted there; "
                        f"no point of this inlet was fitted"]
    else:
        lines = [begin,
                 f"# fitted on {', '.join(report['series'])} (torque of {', '.join(report.get('torque_series', report['series']))}; "
                 f"steam mass flow weight {report['mass_flow_weight']:g}; torque targets {report.get('targets', 'table')}); "
                 f"{report['evaluations']} evaluations, "
                 f"soft-L1 cost {report['cost']:.4g}"]
    if report.get("note"):
        lines.append(f"# {report['note']}")
    if report["points"]:
        lines.append("# residuals (sim - measured) / |measured|:")
    for p in report["points"]:
        e = "failed" if p["error"] is None else f"{100 * p['error']:+.1f} %"
        lines.append(f"#   {p['kind']:<9} {p['fluid']:<8} {p['p_supply_bar']:g} bar {p['rpm']:>5} rpm: {e}")
    lines.append(f"[calibrated.{inlet}]")
    if report.get("targets", "table") != "table":  # read by the validation's interval (its fit points)
        lines.append(f'fit_targets = "{report["targets"]}"')
    for n, v in report["parameters"].items():
        lines.append(f"{n} = {v:.6g}")
    lines.append(end)
    block = "\n".join(lines) + "\n"
    replace_block(path, begin.split(" (")[0], end, block, edits)


def replace_block(path: Path, begin: str, end: str, block: str, edits: dict | None = None) -> None:
    """Replace the text from a line starting ``begin`` to the line ``end`` in the file by ``block`` (or
    append ``block`` when there is none): the generated blocks of the machine and valve files. With
    ``edits`` (path -> new text) the new text goes there, over an earlier edit of the same file, for the
    caller to write all at once (durable.replace_files); without, the file is rewritten now, atomically."""
    text = edits[path] if edits is not None and path in edits else path.read_text()
    pat = re.compile(re.escape(begin) + r".*?" + re.escape(end) + r"\n", re.S)
    text = pat.sub(lambda _m: block, text) if pat.search(text) else text.rstrip("\n") + "\n\n" + block
    if edits is not None:
        edits[path] = text
    else:
        replace_files({path: text}, "calibrate")
