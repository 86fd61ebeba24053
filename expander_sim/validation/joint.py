"""``expsim calibrate --joint``: shared physical parts fitted once, on every machine that carries them.

Issue 10, "shared physical parts": the three machines carry one type of solenoid valve (thesis 3.3.3: the
same 6/8/9 ms valve on the uni-flow, the Wankel and both ends of the counter-flow) and the Wankel is one
machine whatever its inlet (ports or solenoids: one rotor, one set of apex and side seals). A parameter that
only one series sees cannot be checked by the others; a shared one is constrained by all of them. The plan
(``validation_data/joint_fit.toml``) names

* the shared valve parameters (``[valves.<valve>] parameters``: names of that valve file's
  ``[calibration]`` entries), one value for every member that carries the valve;
* each machine's own parameters (``[machines.<machine>] parameters``: its ``[calibration]`` entries), one
  value for every inlet configuration of that machine;
* the members (``[[members]]``: machine-and-inlet pairs with the series they contribute).

The fit (calibrate.solve) compares what was measured (calibrate.fit_points, ``targets``): indicated torque
with the p-V torque, brake torque with the transducer where the motored friction is known, steam mass flow
and exhaust dryness, each as a relative error. The valve values go to the valve file's ``[calibrated]``
block, each machine's to its members' ``[calibrated.<inlet>]`` blocks (calibrate.write_calibrated).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..durable import replace_files, writable
from ..errors import InputError
from ..machine import load_machine
from ..machine.locations import valves_dir
from ..parameter import Parameter, check_range
from . import data, sqa_line, summary
from .calibrate import (TARGETS, bound_warning, check_measured_series, replace_block, report_points, residual_scale,
                        solve, torque_point, write_calibrated)
from .calibrate import fit_points as pair_fit_points

PLAN_FILE = "joint_fit.toml"
SEP = "."  # joint names: "solenoid.k_close_delay" (valve), "wankel.apex_gap_m" (machine)


@dataclass(frozen=True)
class Member:
    """One machine-and-inlet pair of the joint fit and the series (fluid, supply bar) it contributes."""

    machine: str
    inlet: str
    series: tuple[tuple[str, float], ...]
    # the series (fluid, supply bar) whose maximum power at a speed outside the torque tables is fitted too
    # (validation/summary.py: the only torque measured there)
    max_power: tuple[tuple[str, float], ...] = ()

    @property
    def label(self) -> str:
        return f"{self.machine}/{self.inlet}"


@dataclass(frozen=True)
class JointPlan:
    """The joint calibration plan (module docstring)."""

    members: tuple[Member, ...]
    valve_parameters: dict[str, tuple[str, ...]]    # valve -> its shared parameter names
    machine_parameters: dict[str, tuple[str, ...]]  # machine -> its own parameter names
    targets: str
    mass_flow_weight: float
    dryness_weight: float
    path: Path
    fit_brake: bool = True
    # the weight of the parameters' prior in the fit (calibrate.solve, ``prior``): 0 none, 1 the intervals' own
    prior_weight: float = 0.0

    def names(self) -> list[str]:
        """The joint parameter names, valves first: ``<valve>.<name>``, ``<machine>.<name>``."""
        out = [f"{v}{SEP}{n}" for v, ns in self.valve_parameters.items() for n in ns]
        return out + [f"{m}{SEP}{n}" for m, ns in self.machine_parameters.items() for n in ns]

    def member(self, machine: str, inlet: str) -> Member | None:
        return next((m for m in self.members if (m.machine, m.inlet) == (machine, inlet)), None)

    def keeping(self, keep: Callable[[str, str, str, float], bool]) -> "JointPlan":
        """The plan with only the series (and maximum powers) ``keep(machine, inlet, fluid, bar)`` is true of; a
        member with no series left is dropped (cross-validation)."""
        ms = []
        for m in self.members:
            series = tuple(s for s in m.series if keep(m.machine, m.inlet, *s))
            if series:
                powers = tuple(s for s in m.max_power if keep(m.machine, m.inlet, *s))
                ms.append(Member(m.machine, m.inlet, series, powers))
        return replace(self, members=tuple(ms))

    def only_fluid(self, fluid: str) -> "JointPlan":
        """The plan with only the series of ``fluid`` (cross-validation: fit on nitrogen only, predict steam)."""
        return self.keeping(lambda _m, _i, f, _p: f == fluid)

    def without(self, excluded: tuple[str, str, str, float]) -> "JointPlan":
        """The plan with one series (machine, inlet, fluid, bar) left out (cross-validation)."""
        return self.keeping(lambda *series: series != tuple(excluded))


def _series(where: str, items) -> tuple[tuple[str, float], ...]:
    """The series of a list of "<fluid>:<supply bar>" entries, each once (a series listed twice weighs twice)."""
    if items is not None and not isinstance(items, list):  # a string would be read a character at a time
        raise InputError(where, items, 'a list of "<fluid>:<supply bar>" entries such as ["steam:10"]')
    out = []
    for s in items or []:
        fluid, _, p = str(s).partition(":")
        try:
            series = (fluid, float(p))
        except ValueError:
            raise InputError(where, s, 'entries "<fluid>:<supply bar>" such as "steam:10"') from None
        if series in out:
            raise InputError(where, s, "each series once")
        out.append(series)
    return tuple(out)


def load_plan(path: str | Path | None = None) -> JointPlan | None:
    """The joint plan (default ``validation_data/joint_fit.toml``; None when there is none)."""
    path = Path(path) if path is not None else data.data_dir() / PLAN_FILE
    if not path.exists():
        return None
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _PLANS:  # asked for once per validation point (intervals.fitted_parameters)
        _PLANS[key] = _read_plan(path)
    return _PLANS[key]


_PLANS: dict[tuple[str, int, int], JointPlan] = {}


#: the keys of joint_fit.toml, and of each [[members]] entry
PLAN_KEYS = ("targets", "fit_brake", "mass_flow_weight", "dryness_weight", "prior_weight", "valves", "machines",
             "members")
MEMBER_KEYS = ("pair", "fit", "max_power")


def _read_plan(path: Path) -> JointPlan:
    """The plan of a joint_fit.toml, checked: known keys only (a typo such as dryness_wieght turned a weight off),
    finite weights >= 0, a boolean fit_brake, lists of parameter names, each member's series measured."""
    label = path.name
    d = data.read_toml_file(path, label)
    for k in d:
        if k not in PLAN_KEYS:
            raise InputError(f"{label}: {k}", "an unknown key", "one of " + ", ".join(PLAN_KEYS))
    targets = str(d.get("targets", "measured"))
    if targets not in TARGETS:
        raise InputError(f"{label}: targets", targets, " or ".join(TARGETS))
    weights = [check_range(f"{label}: {k}", d.get(k, 0.0), 0.0, 100.0)
               for k in ("mass_flow_weight", "dryness_weight", "prior_weight")]
    fit_brake = d.get("fit_brake", True)
    if not isinstance(fit_brake, bool):
        raise InputError(f"{label}: fit_brake", fit_brake, "true or false")
    members = []
    listed = d.get("members")
    if not (isinstance(listed, list) and listed):
        raise InputError(f"{label}: members", "missing" if listed is None else listed,
                         "[[members]] tables, at least one (pair = \"<machine>/<inlet>\", fit = [series])")
    for i, m in enumerate(listed):
        where = f"{label}: members[{i}]"
        if not isinstance(m, dict):
            raise InputError(where, m, "a [[members]] table")
        for k in m:
            if k not in MEMBER_KEYS:
                raise InputError(f"{where}.{k}", "an unknown key", "one of " + ", ".join(MEMBER_KEYS))
        machine, _, inlet = str(m.get("pair", "")).partition("/")
        if not (machine and inlet):
            raise InputError(f"{where}.pair", m.get("pair", "missing"), '"<machine>/<inlet>"')
        if any((x.machine, x.inlet) == (machine, inlet) for x in members):  # its series would count twice
            raise InputError(f"{where}.pair", m["pair"], "a pair no other member names")
        fit = _series(f"{where}.fit", m.get("fit"))
        if not fit:  # its parameters would be written back at their starting values, fitted on nothing
            raise InputError(f"{where}.fit", m.get("fit", "missing"), 'a non-empty list of series such as ["steam:10"]')
        check_measured_series(f"{where}.fit", machine, inlet, fit)
        members.append(Member(machine, inlet, fit, _series(f"{where}.max_power", m.get("max_power"))))
    params = []
    for sec in ("valves", "machines"):
        blocks = d.get(sec) or {}
        if not isinstance(blocks, dict):
            raise InputError(f"{label}: {sec}", blocks, f"[{sec}.<name>] tables with parameters = [...]")
        for name, b in blocks.items():
            where = f"{label}: {sec}.{name}"
            if not isinstance(b, dict):
                raise InputError(where, b, "a table with parameters = [names]")
            for k in b:  # a typo (paramters) dropped the block's parameters from the fit, silently
                if k != "parameters":
                    raise InputError(f"{where}.{k}", "an unknown key", "parameters")
            ps = b.get("parameters", [])
            if not (isinstance(ps, list) and all(isinstance(x, str) and x for x in ps)):
                raise InputError(f"{where}.parameters", ps, "a list of calibration parameter names")
            twice = [x for i, x in enumerate(ps) if x in ps[:i]]
            if twice:
                raise InputError(f"{where}.parameters", twice[0], "each parameter once")
            known = _declared(sec, name, where)
            for x in ps:  # a name nothing declares failed later, deep in a validation's intervals (a KeyError)
                if x not in known:
                    raise InputError(f"{where}.parameters", x, "a [calibration] entry of "
                                     + (f"valves/{name}.toml" if sec == "valves" else f"{name}.toml") + ": "
                                     + (", ".join(known) or "it has none"))
        params.append({n: tuple(b.get("parameters", [])) for n, b in blocks.items()})
    return JointPlan(tuple(members), params[0], params[1], targets, weights[0], weights[1], path, fit_brake, weights[2])


def _declared(sec: str, name: str, where: str) -> list[str]:
    """The calibration entries a plan's [valves.<name>] or [machines.<name>] block may name: the valve file's own
    or the machine's (its file's and its valves', prefixed)."""
    try:
        if sec == "valves":
            from ..machine.files import load_valve_file

            return list(load_valve_file(name, valves_dir(), where).get("calibration") or {})
        return list(load_machine(name).calibration_parameters())
    except InputError as e:
        if e.field in ("geometry", where):  # no such machine or valve: the plan's key named as the one at fault
            raise InputError(where, name, "a machine of the data root (uniflow, counterflow, wankel, ...)"
                             if sec == "machines" else "a valve of the data root's valves/ (solenoid, ...)") from None
        raise


def pair_uses_valve(spec, inlet: str, valve: str) -> bool:
    """Whether the pair's flow passes the valve: its inlet is that valve, or the machine's exhaust is."""
    return inlet == valve or spec.data.get("exhaust_valve") == valve


def acts_on(plan: JointPlan | None, spec, inlet: str) -> bool:
    """Whether the joint fit's parameters are this pair's: a member, or an inlet of a member machine that has
    no fit plan of its own (the uni-flow's injector: its machine's ring gap and friction, :func:`write_joint`)."""
    if plan is None:
        return False
    if plan.member(spec.name, inlet) is not None:
        return True
    return inlet not in (spec.data.get("calibrate") or {}) and any(m.machine == spec.name for m in plan.members)


def run_names(plan: JointPlan, spec, inlet: str) -> dict[str, str]:
    """Joint name -> the calibration parameter name a run of this pair takes (only those that act on it)."""
    out = {}
    for v, ns in plan.valve_parameters.items():
        if pair_uses_valve(spec, inlet, v):
            out.update({f"{v}{SEP}{n}": f"{v}_{n}" for n in ns})
    for n in plan.machine_parameters.get(spec.name, ()):
        out[f"{spec.name}{SEP}{n}"] = n
    return out


def parameters(plan: JointPlan, specs: Callable | None = None) -> dict[str, Parameter]:
    """Joint name -> Parameter (range and starting value from the machine files; valves from the first
    member machine that carries the valve: every machine reads the same valve file)."""
    specs = specs or load_machine
    out: dict[str, Parameter] = {}
    for m in plan.members:
        spec = specs(m.machine)
        cal = spec.calibration_parameters()
        for joint, name in run_names(plan, spec, m.inlet).items():
            if name not in cal:
                raise InputError(f"{plan.path.name}: {joint}", name, f"a [calibration] entry of {spec.label} "
                                 "or of its valve files")
            out.setdefault(joint, cal[name])
    missing = [n for n in plan.names() if n not in out]
    if missing:
        raise InputError(f"{plan.path.name}: parameters", ", ".join(missing), "parameters of a member's machine "
                         "or of a valve a member carries")
    return {n: out[n] for n in plan.names()}


def fit_points(plan: JointPlan) -> list[dict]:
    """Every member's fit points (calibrate.fit_points at the plan's targets; the brake torques only with
    ``fit_brake``), the table torques its ``max_power`` series' maximum powers imply at speeds outside their
    torque tables (summary.outside_powers, the model's table torque against P / omega), plus the SQA exhaust
    dryness of its steam series (relative error, weight ``dryness_weight``)."""
    pts = []
    for m in plan.members:
        pts += [p for p in pair_fit_points(m.machine, m.inlet, list(m.series), plan.mass_flow_weight,
                                           targets=plan.targets) if plan.fit_brake or p["kind"] != "torque_brake"]
        powers = [f for f in summary.outside_powers([m.machine]) if f.inlet == m.inlet and f.conditions_bar == f.p_supply_bar]
        have = {(f.fluid, f.p_supply_bar) for f in powers}
        for s in m.max_power:
            if s not in have:
                raise InputError(f"{plan.path.name}: {m.label} max_power", f"{s[0]}:{s[1]:g}",
                                 "a series of that pair with a maximum power outside its torque table: "
                                 + (", ".join(f"{f}:{p:g}" for f, p in sorted(have)) or "it has none"))
        for f in powers:
            if (f.fluid, f.p_supply_bar) in m.max_power:
                pts.append(torque_point("torque_table", f.row, f.torque_Nm))
        if plan.dryness_weight > 0:
            for r in data.load_dryness(machine=m.machine, inlet=m.inlet):
                if (r["fluid"], float(r["p_supply_bar"])) in m.series:
                    pts.append({"kind": "exhaust_quality", "row": r, "meas": r["x_exhaust"],
                                "scale": residual_scale("exhaust_quality", r["x_exhaust"]), "weight": plan.dryness_weight})
    return pts


def run_params_for(plan: JointPlan, specs: Callable | None = None) -> Callable[[dict, dict], dict]:
    """``(row, joint values) -> calibration overrides`` of the row's pair."""
    specs = specs or load_machine
    maps: dict[tuple[str, str], dict[str, str]] = {}

    def run_params(row: dict, values: dict) -> dict:
        key = (row["machine"], row["inlet"])
        if key not in maps:
            maps[key] = run_names(plan, specs(row["machine"]), row["inlet"])
        return {name: values[joint] for joint, name in maps[key].items() if joint in values}
    return run_params


def calibrate_joint(plan: JointPlan | None = None, jobs: int | None = None, scheduler: str | None = None,
                    max_evals: int = 120, progress: Callable | None = None, write: bool = True,
                    exclude: tuple[str, str, str, float] | None = None, start: dict[str, float] | None = None,
                    executor=None) -> dict:
    """Fit the joint plan from the files' starting values (or ``start``, joint name -> value, e.g. to
    continue a fit); write the values (if ``write`` and nothing is excluded) into the valve and machine
    files; return the report. ``executor``: a caller's open one to run the evaluations on (else one of
    ``jobs`` processes or on ``scheduler`` for this fit)."""
    plan = plan or load_plan()
    if plan is None:
        raise InputError("calibrate --joint", str(data.data_dir() / PLAN_FILE), "an existing joint calibration plan "
                         "(the file is missing; EXPSIM_VALIDATION_DATA or EXPSIM_DATA names its directory)")
    if exclude is not None:
        plan = plan.without(exclude)
        write = False
    pars = parameters(plan)
    names = list(pars)
    lo = np.array([pars[n].min for n in names])
    hi = np.array([pars[n].max for n in names])
    x0 = np.array([(start or {}).get(n, pars[n].value) for n in names])
    pts = fit_points(plan)
    if not pts:
        raise InputError("calibrate --joint", plan.path.name, "members with measured points to fit")
    if write:  # a file the fit could not write back is said now, not after the fit's minutes
        for f in joint_files(plan):
            writable("calibrate --joint", f)
    # the prior is about the files' a priori values, whatever the fit starts from (weight 0: none, calibrate.solve)
    prior = (np.array([pars[n].value for n in names]), plan.prior_weight)
    best = solve(names, lo, hi, x0, pts, run_params_for(plan), jobs=jobs, scheduler=scheduler,
                 max_evals=max_evals, progress=progress, fit_line=plan.dryness_weight > 0, executor=executor,
                 prior=prior)
    values = {n: float(v) for n, v in zip(names, best["x"])}
    report = {"joint": True, "parameters": values, "evaluations": best["evaluations"], "stopped": best["stopped"],
              "cost": best["cost"],
              "sqa_line_UA_W_K": best["line_ua"],
              "members": [m.label for m in plan.members], "targets": plan.targets,
              "series": [f"{m.label}:{f}:{p:g}" for m in plan.members for f, p in m.series],
              "mass_flow_weight": plan.mass_flow_weight, "dryness_weight": plan.dryness_weight,
              "prior_weight": plan.prior_weight, "points": report_points(pts, best["sims"])}
    if write:
        write_joint(plan, report)
    return report


WRITER = "expsim calibrate --joint"  # the command named in the blocks it writes


def write_joint(plan: JointPlan, report: dict) -> None:
    """The valve values into each valve file's ``[calibrated]``, each machine's into its members' blocks."""
    vals = report["parameters"]
    edits: dict = {}  # every file's new text, written all at once at the end (all or none of them)
    head = (f"joint fit of {', '.join(report['members'])} ({plan.path.name}; targets {plan.targets}, mass flow "
            f"weight {plan.mass_flow_weight:g}, dryness weight {plan.dryness_weight:g}"
            + (f", prior weight {plan.prior_weight:g}, its residuals in the cost" if plan.prior_weight > 0 else "")
            + f"); {report['evaluations']} "
            f"evaluations, soft-L1 cost {report['cost']:.4g}")
    for m in plan.members:
        spec = load_machine(m.machine)
        own = {n: vals[f"{m.machine}{SEP}{n}"] for n in plan.machine_parameters.get(m.machine, ())}
        pts = [p for p in report["points"] if (p["machine"], p["inlet"]) == (m.machine, m.inlet)]
        write_calibrated(spec.path, m.inlet, {"machine": m.machine, "writer": WRITER,
                                              "series": [f"{f}:{p:g}" for f, p in m.series],
                                              "mass_flow_weight": plan.mass_flow_weight, "targets": plan.targets,
                                              "evaluations": report["evaluations"], "cost": report["cost"],
                                              "parameters": own, "points": pts, "note": head}, edits)
    for machine, names in plan.machine_parameters.items():
        # the same machine on an inlet the plan has no points of (the uni-flow's injector): its own parts (ring
        # gap, friction) are the fitted ones, not the file's starting values
        spec = load_machine(machine)
        fitted_on = ", ".join(m.label for m in plan.members if m.machine == machine)
        for inlet in spec.inlets:
            if plan.member(machine, inlet) is None and acts_on(plan, spec, inlet):
                write_calibrated(spec.path, inlet, {"machine": machine, "writer": WRITER, "shared_from": fitted_on,
                                                    "parameters": {n: vals[f"{machine}{SEP}{n}"] for n in names},
                                                    "points": [], "note": head}, edits)
    for v, ns in plan.valve_parameters.items():
        path = valves_dir() / f"{v}.toml"
        write_valve_calibrated(path, {n: vals[f"{v}{SEP}{n}"] for n in ns}, head, edits)
    if report.get("sqa_line_UA_W_K") is not None:
        write_valve_calibrated(sqa_line.path(), {"UA_W_K": report["sqa_line_UA_W_K"]}, head, edits)
    replace_files(edits, "calibrate --joint")
    if report.get("sqa_line_UA_W_K") is not None:
        sqa_line.reset_cache()


def joint_files(plan: JointPlan) -> list[Path]:
    """The files :func:`write_joint` rewrites: the members' machine files, the fitted valves' files and, when
    dryness is fitted, the exhaust line's."""
    machines = dict.fromkeys([m.machine for m in plan.members] + list(plan.machine_parameters))
    files = [load_machine(m).path for m in machines]
    files += [valves_dir() / f"{v}.toml" for v in plan.valve_parameters]
    if plan.dryness_weight > 0:
        files.append(sqa_line.path())
    return files


def write_valve_calibrated(path: Path, values: dict[str, float], note: str, edits: dict | None = None) -> None:
    """Replace (or append) the ``[calibrated]`` block of a valve file, between markers (into ``edits``, see
    calibrate.replace_block)."""
    begin = f"# >>> calibrated (written by `{WRITER}`; do not edit by hand)"
    end = "# <<< calibrated"
    lines = [begin, f"# {note}", "[calibrated]"] + [f"{n} = {v:.6g}" for n, v in values.items()] + [end]
    replace_block(path, begin, end, "\n".join(lines) + "\n", edits)


def joint_bound_warnings(plan: JointPlan, values: dict[str, float], fraction: float = 0.02) -> list[str]:
    """Model-form warnings of the joint fit: a value within ``fraction`` of its range from a bound."""
    out = [bound_warning(f"joint {n}", values[n], q.min, q.max, fraction)
           for n, q in parameters(plan).items() if n in values]
    if plan.dryness_weight > 0:  # the exhaust line's UA, fitted beside them (sqa_line.py)
        out.append(bound_warning("joint sqa_line.UA_W_K", sqa_line.calibrated_ua(), *sqa_line.bounds(), fraction))
    return [w for w in out if w]


def calibrated_values(plan: JointPlan, specs: Callable | None = None) -> dict[str, float]:
    """Joint name -> the value the files hold now (valve ``[calibrated]``, members' ``[calibrated.<inlet>]``;
    a parameter never fitted keeps its starting value)."""
    specs = specs or load_machine
    out: dict[str, float] = {}
    for m in plan.members:
        spec = specs(m.machine)
        vals = spec.calibrated_values(m.inlet)
        cal = spec.calibration_parameters()
        for j, n in run_names(plan, spec, m.inlet).items():
            out.setdefault(j, vals.get(n, cal[n].value))
    return out
