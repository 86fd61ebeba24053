"""``expsim validate --cross``: each 10 bar series predicted by a fit that did not see it.

Per machine-and-valve pair with a fit plan (``[calibrate.<inlet>]``), each measured 10 bar series is left
out in turn: the pair is refitted (calibrate.py, from the machine file's starting values, never from the
calibrated ones, which saw the series) on the rest of its plan, and the left-out series is predicted with
those values. Leaving steam out is the "fit on nitrogen only, predict steam" check. Two cases need no
refit: a series the plan never fitted is predicted with the file's calibrated values (that fit did not
see it), and a series whose removal leaves nothing to fit is predicted with the starting values.
"""
from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from ..errors import InputError
from ..machine import load_machine
from . import compare
from . import joint
from .checkpoint import RefitCheckpoint, kept
from .calibrate import calibrate, fit_plan, fit_points, without_series
from .intervals import condition_key, fitted_parameters

CROSS_P_BAR = 10.0  # the measured series; the 15 bar ones are withheld


class _Fixed:
    """The record builders' view of one set of runs: figures by operating point, no intervals."""

    def __init__(self, figs: dict[tuple, dict]):
        self.figs = figs

    def figures(self, row: dict) -> dict:
        return self.figs.get(condition_key(row), {})

    def interval(self, quantity: str, row: dict) -> tuple[None, None]:
        return None, None

    def gauge(self, quantity: str, row: dict) -> None:
        return None


def pair_series(machine: str, inlet: str) -> list[tuple[str, float]]:
    """The measured 10 bar series (fluid, bar) of a pair, in the torque table's order."""
    out: list[tuple[str, float]] = []
    for r in compare.torque_rows([machine]):
        s = (r["fluid"], r["p_supply_bar"])
        if r["inlet"] == inlet and r["status"] == "measured" and r["p_supply_bar"] == CROSS_P_BAR and s not in out:
            out.append(s)
    return out


def _refit(rep: dict, how: str) -> dict:
    """A refit's report as the fit a series is predicted by: its values, how they were obtained, its
    evaluations, why it stopped, its cost and (a joint fit's) the exhaust line's UA."""
    return {"values": rep["parameters"], "how": how, "evaluations": rep["evaluations"], "stopped": rep["stopped"],
            "cost": rep["cost"], "line_ua": rep.get("sqa_line_UA_W_K")}


def cross_fit(machine: str, spec, inlet: str, excluded: tuple[str, float] | None, max_evals: int, jobs: int | None,
              scheduler: str | None, progress: Callable | None, targets: str = "table", executor=None) -> dict:
    """Parameter values that did not see ``excluded`` (None: a refit on the whole plan, the in-sample
    reference at the same budget) and how they were obtained."""
    plan = fit_plan(spec, inlet)
    names = plan["parameters"]
    if excluded is None:
        rep = calibrate(machine, inlet, jobs=jobs, scheduler=scheduler, max_evals=max_evals, progress=progress,
                        write=False, targets=targets, executor=executor)
        return _refit(rep, f"refit on {', '.join(rep['series'])} (in sample)")
    if excluded not in plan["series"] and excluded not in plan["torque_series"]:
        vals = {q["name"]: q["x"] for q in fitted_parameters(spec, inlet)}
        return {"values": vals, "how": "calibrated values (the plan never fitted this series)", "evaluations": 0}
    rest = without_series(plan, [excluded])
    if not fit_points(machine, inlet, rest["series"], rest["mass_flow_weight"], rest["torque_series"], targets):
        cal = spec.calibration_parameters()
        return {"values": {n: cal[n].value for n in names},
                "how": "starting values (nothing left to fit)", "evaluations": 0}
    rep = calibrate(machine, inlet, jobs=jobs, scheduler=scheduler, max_evals=max_evals, progress=progress,
                    write=False, exclude=[excluded], targets=targets, executor=executor)
    return _refit(rep, f"refit on {', '.join(rep['series'])}")


def cross_records(machines: Iterable[str] | None = None, max_evals: int = 20, jobs: int | None = None,
                  scheduler: str | None = None, executor=None, progress: Callable | None = None,
                  targets: str = "table", in_sample: bool = False, fit_fluid: str | None = None,
                  checkpoint: RefitCheckpoint | None = None) -> list[dict]:
    """Torque, mass-flow and exhaust-quality records of every 10 bar series, each from a fit that left it
    out (``excluded_series``, ``cross_fit`` say which and how); ``in_sample``: one refit per pair on its
    whole plan predicts every series (``excluded_series`` "none"), the reference at the same budget;
    ``targets`` the fits' torque targets (calibrate.fit_points). ``fit_fluid`` (issue 10: "fit on nitrogen
    only, predict steam"): one joint refit on that fluid's series alone predicts every series of the other
    fluids (each record's ``excluded_series`` its own series, left out with all of its fluid's). ``checkpoint``:
    every refit taken from it when it holds one of the same inputs, else run and kept in it as it finishes."""
    plan = joint.load_plan()
    out = []
    if fit_fluid is not None:
        return fluid_cross_records(plan, fit_fluid, machines, max_evals, jobs, scheduler, executor, progress,
                                   checkpoint)
    if plan is not None:
        out += joint_cross_records(plan, machines, max_evals, jobs, scheduler, executor, progress, in_sample,
                                   checkpoint)
    for machine, inlet in per_pair_refits(machines, plan):
        spec = load_machine(machine)
        shared = kept(checkpoint, f"{machine}/{inlet} in sample",
                      lambda: cross_fit(machine, spec, inlet, None, max_evals, jobs, scheduler, progress, targets,
                                        executor)) if in_sample else None
        for fluid, p in pair_series(machine, inlet):
            fit = shared or kept(checkpoint, f"{machine}/{inlet} without {fluid}:{p:g}",
                                 lambda: cross_fit(machine, spec, inlet, (fluid, p), max_evals, jobs, scheduler,
                                                   progress, targets, executor))
            out += series_records((machine, inlet, fluid, p), lambda row, f=fit: f["values"], fit, executor, in_sample)
    return out


def per_pair_refits(machines: list[str] | None, plan: joint.JointPlan | None) -> list[tuple[str, str]]:
    """The pairs :func:`cross_records` refits on their own (a calibration plan, no joint membership): the only
    refits whose torque targets ``targets`` chooses (the joint refits take the joint plan's)."""
    out = []
    for machine, inlet in sorted({(r["machine"], r["inlet"]) for r in compare.torque_rows(machines)}):
        spec = load_machine(machine)
        if inlet in (spec.data.get("calibrate") or {}) and not (plan is not None and plan.member(machine, inlet)):
            out.append((machine, inlet))
    return out


def series_records(series: tuple[str, str, str, float], run_params: Callable[[dict], dict], fit: dict, executor,
                   in_sample: bool) -> list[dict]:
    """The torque, mass-flow and dryness records of one series, each row run with ``run_params(row)``."""
    machine, inlet, fluid, p = series

    def in_series(r: dict) -> bool:
        return (r["machine"], r["inlet"], r["fluid"], float(r["p_supply_bar"])) == (machine, inlet, fluid, p)

    rows = [r for r in compare.torque_rows([machine]) + compare.mass_flow_rows([machine])
            + compare.dryness_rows([machine]) if in_series(r)]
    uniq = {condition_key(r): r for r in rows}
    figs = compare.simulate_tasks([(r, run_params(r), None) for r in uniq.values()], executor=executor, catch=True)
    if fit.get("line_ua") is not None:  # the SQA reading through the exhaust line this fit found (sqa_line.py)
        figs = [{**f, "exhaust_quality": compare.with_line(f.get("exhaust_quality_machine"), f.get("sqa_dx_per_ua"),
                                                           fit["line_ua"])} for f in figs]
    pred = _Fixed(dict(zip(uniq, figs)))
    recs = (compare.torque_records([machine], pred=pred) + compare.mass_flow_records(pred=pred, machines=[machine])
            + compare.dryness_records(pred=pred, machines=[machine]))
    label = f"{machine}/{inlet}/{fluid}:{p:g}"
    return [{**r, "excluded_series": "none" if in_sample else label, "series": label,
             "cross_fit": {"how": fit["how"], "evaluations": fit["evaluations"], "stopped": fit.get("stopped"),
                           "parameters": fit["values"],
                           "sqa_line_UA_W_K": fit.get("line_ua")}}
            for r in recs if in_series(r)]


def joint_cross_records(plan: "joint.JointPlan", machines: Iterable[str] | None, max_evals: int, jobs: int | None,
                        scheduler: str | None, executor, progress: Callable | None, in_sample: bool,
                        checkpoint: RefitCheckpoint | None = None) -> list[dict]:
    """Each series of the joint plan predicted by a joint fit that left it out (or, ``in_sample``, by one
    joint refit on every series at the same budget)."""
    run_params = joint.run_params_for(plan)
    shared = None
    if in_sample:
        shared = kept(checkpoint, "joint in sample", lambda: _refit(joint.calibrate_joint(
            plan, jobs=jobs, scheduler=scheduler, max_evals=max_evals, progress=progress, write=False,
            executor=executor), "joint refit on every series (in sample)"))
    out = []
    for m in plan.members:
        if machines and m.machine not in machines:
            continue
        for fluid, p in m.series:
            series = (m.machine, m.inlet, fluid, p)
            label = f"{m.label}/{fluid}:{p:g}"
            fit = shared or kept(checkpoint, f"joint without {label}", lambda: _refit(joint.calibrate_joint(
                plan, jobs=jobs, scheduler=scheduler, max_evals=max_evals, progress=progress, exclude=series,
                executor=executor), f"joint refit without {label}"))
            out += series_records(series, lambda row, f=fit: run_params(row, f["values"]), fit, executor, in_sample)
    return out


def plan_fluids(plan: "joint.JointPlan") -> list[str]:
    """The fluids the joint plan's series are measured in."""
    return sorted({f for m in plan.members for f, _p in m.series})


def check_fit_fluid(plan: "joint.JointPlan | None", fit_fluid: str, machines: Iterable[str] | None = None) -> None:
    """``fit_fluid`` is one of the joint plan's fluids and another is left to predict, and ``machines`` (None:
    all) hold a member of the plan to predict, else InputError."""
    if plan is None:
        raise InputError("fit-fluid", fit_fluid, "a joint calibration plan (validation_data/joint_fit.toml)")
    fluids = plan_fluids(plan)
    if fit_fluid not in fluids or len(fluids) < 2:
        raise InputError("fit-fluid", fit_fluid, "one of the joint plan's fluids (" + ", ".join(fluids)
                         + ") with another fluid left to predict")
    members = sorted({m.machine for m in plan.members})
    if machines and not set(machines) & set(members):  # nothing to predict: an empty report, said in one line
        raise InputError("machine", ", ".join(machines), "a machine of the joint plan's members (" + ", ".join(members)
                         + ") for --fit-fluid")


def fluid_cross_records(plan: "joint.JointPlan", fit_fluid: str, machines: Iterable[str] | None, max_evals: int,
                        jobs: int | None, scheduler: str | None, executor, progress: Callable | None,
                        checkpoint: RefitCheckpoint | None = None) -> list[dict]:
    """Every series of the other fluids predicted by one joint fit on ``fit_fluid``'s series alone. A
    parameter only the other fluids' points see (the steam condensation coefficient, the apex seals'
    thermal closure, the valve's hot-seat gap) keeps its starting value: the prediction is then a priori."""
    check_fit_fluid(plan, fit_fluid)
    fit = kept(checkpoint, f"joint on {fit_fluid} only", lambda: _refit(joint.calibrate_joint(
        plan.only_fluid(fit_fluid), jobs=jobs, scheduler=scheduler, max_evals=max_evals, progress=progress,
        write=False, executor=executor), f"joint refit on the {fit_fluid} series only"))
    run_params = joint.run_params_for(plan)
    out = []
    for m in plan.members:
        if machines and m.machine not in machines:
            continue
        for fluid, p in m.series:
            if fluid != fit_fluid:
                out += series_records((m.machine, m.inlet, fluid, p), lambda row, f=fit: run_params(row, f["values"]),
                                      fit, executor, False)
    return out


def cross_summary(records: list[dict]) -> dict:
    """Per excluded series and overall: torque points within +-5 % and median |error| (out of sample)."""
    tq = [r for r in records if r["quantity"] == "torque" and r["error_sim"] is not None]
    series = {}
    for r in tq:
        series.setdefault(r["series"], []).append(abs(r["error_sim"]))
    per = {k: {"n": len(v), "within": int(sum(e <= compare.TOL for e in v)), "median_abs": float(np.median(v))}
           for k, v in series.items()}
    all_e = [abs(r["error_sim"]) for r in tq]
    gt_e = [abs(r["error_sim"]) for r in tq if r["torque_gt_Nm"] is not None]
    return {"series": per, "n": len(all_e), "median_abs": float(np.median(all_e)) if all_e else None,
            "n_gt": len(gt_e), "median_abs_gt_points": float(np.median(gt_e)) if gt_e else None,
            "within": int(sum(e <= compare.TOL for e in all_e))}
