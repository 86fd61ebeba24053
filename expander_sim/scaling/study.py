"""The size study behind ``expsim scale``: a machine scaled to each size (similarity.py), run over speeds
(at equal mean piston speed or at the given rpm), its valve timing optionally re-optimised at every point
(optimise.py), and each point's loss breakdown (breakdown.py). Points run through
:class:`expander_sim.executor.Executor`, so ``--jobs`` and ``--scheduler`` work as for ``expsim sweep``."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

from ..errors import InputError, SolverError
from ..machine import RPM_RANGE, MachineSpec
from .breakdown import LOSS_KEYS, loss_breakdown
from .optimise import VARIABLES, brake_efficiency, exhaust_timing, inlet_timing, optimise_timing
from .similarity import DEFAULT_FRICTION_RULE, displacement_of, piston_speed_rpm, scale_data, scale_factor

RULES = ("piston-speed", "rpm")

RECORD_KEYS = [
    "geometry", "inlet", "fluid", "p_supply_bar", "size_m3", "scale_factor", "rpm", "rpm_base",
    "torque_indicated_Nm", "torque_friction_Nm", "torque_brake_Nm", "power_indicated_W", "power_brake_W",
    "specific_power_W_cc", "mass_flow_kg_s", "filling_factor", "isentropic_efficiency",
    "isentropic_efficiency_brake", "open_deg", "close_deg", "exhaust_open_deg", "exhaust_close_deg", "timing",
    "evaluations", "converged", "convergence_reason",
    "loss_closure", "blow_through_mass_fraction", "error",
]


def plan(spec: MachineSpec, sizes: list[float], fluids: list[str], pressures: list[float],
         speeds: list[float], rule: str = "piston-speed", objective: str = "power", optimise: bool = False,
         case: dict | None = None, max_evaluations: int = 30,
         friction_rule: str | None = DEFAULT_FRICTION_RULE) -> list[dict]:
    """One task per (size, fluid, pressure, speed): the scaled machine's data and the point to run.
    ``speeds`` are the base machine's [rpm]; with ``rule="piston-speed"`` each size runs at the speed of
    equal mean piston (apex) speed, rpm / lambda. ``friction_rule``: how the friction scales
    (similarity.FRICTION_RULES: ``pnh`` the Patton-Nitschke-Heywood size law, ``fmep`` kept)."""
    if rule not in RULES:
        raise InputError("rule", rule, " or ".join(RULES))
    from ..api import _CASE_KEYS  # run_case's keywords: a typo in ``case`` named here, not a TypeError per point

    fixed = {"geometry", "fluid", "p_supply", "rpm"}  # what the plan itself sets for every point
    unknown = sorted(set(case or {}) - (_CASE_KEYS - fixed))
    if unknown:
        raise InputError("case key", unknown[0], "a run_case keyword other than " + ", ".join(sorted(fixed)))
    if not sizes:
        raise InputError("sizes", sizes, "at least one swept volume, e.g. 4.3cc,0.1l")
    if optimise:
        _check_commanded(spec, (case or {}).get("inlet"))
    V0 = displacement_of(spec)
    tasks = []
    for V in sizes:
        lam = scale_factor(V, V0)
        try:
            data = scale_data(spec, lam, friction=friction_rule).data
            MachineSpec(data, Path(spec.path).with_name(f"{data['name']}.toml"))  # the loader's checks, here
        except InputError as e:  # the scaled file's own key is a consequence: the size is what was asked
            raise InputError("sizes", f"{V * 1e6:g}cc", f"a size whose scaled {spec.name} is a valid machine "
                             f"({e})") from None
        for fl in fluids:
            for p in pressures:
                for n in speeds:
                    rpm = piston_speed_rpm(n, lam) if rule == "piston-speed" else float(n)
                    if not RPM_RANGE[0] <= rpm <= RPM_RANGE[1]:
                        raise InputError("rpm", f"{n:g}rpm", f"a speed whose equal-piston-speed speed at "
                                         f"{V * 1e6:g} cc ({rpm:.6g} rpm, --rule piston-speed) is in "
                                         f"[{RPM_RANGE[0]:g}, {RPM_RANGE[1]:g}] rpm")
                    tasks.append({"data": data, "path": str(spec.path), "lam": lam, "rpm_base": float(n), "size_m3": V,
                                  "case": {**(case or {}), "fluid": fl, "p_supply": float(p), "rpm": rpm},
                                  "objective": objective, "optimise": optimise,
                                  "max_evaluations": max_evaluations})
    return tasks


def _check_commanded(spec: MachineSpec, inlet: str | None) -> None:
    """--optimise needs a commanded inlet valve (not ports or a user machine's area laws)."""
    from ..machine import OperatingPoint

    op = OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet=inlet, fluid_name="Nitrogen")
    sm = spec.sample(op, n_grid=int(round(spec.cycle_deg / 2.0)))
    if inlet_timing(sm.timing)[0] is None:
        raise InputError("optimise", f"{spec.name} / {sm.inlet} inlet",
                         "a machine whose inlet is a commanded valve (solenoid, injector)")


def _spec_of(task: dict) -> MachineSpec:
    return MachineSpec(task["data"], Path(task["path"]).with_name(f"{task['data']['name']}.toml"))


def _record(task: dict, r: dict, spec_name: str) -> dict:
    o, c = inlet_timing(r.get("timing"))
    eo, ec, _ = exhaust_timing(r.get("timing"))
    disp = r["displacement_m3"]
    return {
        "geometry": spec_name, "inlet": r["inlet"], "fluid": r["fluid"], "p_supply_bar": r["p_supply_Pa"] / 1e5,
        "size_m3": disp, "scale_factor": task["lam"], "rpm": r["rpm"], "rpm_base": task["rpm_base"],
        "torque_indicated_Nm": r["torque_indicated_Nm"], "torque_friction_Nm": r["torque_friction_Nm"],
        "torque_brake_Nm": r["torque_brake_Nm"], "power_indicated_W": r["power_indicated_W"],
        "power_brake_W": r["power_brake_W"],
        "specific_power_W_cc": r["power_brake_W"] / (disp * r["n_chambers"] * 1e6),
        "mass_flow_kg_s": r["mass_flow_kg_s"], "filling_factor": r["filling_factor"],
        "isentropic_efficiency": r["isentropic_efficiency"], "isentropic_efficiency_brake": brake_efficiency(r),
        "open_deg": o, "close_deg": c, "exhaust_open_deg": eo, "exhaust_close_deg": ec,
        "converged": bool(r["converged"]),
    }


def run_point(task: dict) -> dict:
    """One study point (run in a worker): optimise or run, then the loss breakdown, as a record. A solver
    failure becomes a record with ``error`` so that one bad point does not stop the others."""
    from ..api import run_case

    spec = _spec_of(task)
    kw = {"geometry": spec, **task["case"]}
    try:
        if task["optimise"]:
            rest = {k: v for k, v in task["case"].items() if k not in ("fluid", "p_supply", "rpm") + VARIABLES}
            # a timing given (--open/--close, the exhaust's) is where the search starts, as `expsim optimise` takes it
            # (an outside probe: it was dropped, and 4 evaluations from the thesis timing ended 40 % below it)
            given = {k: task["case"].get(k) for k in VARIABLES}
            start = ((given["open_deg"], given["close_deg"])
                     if given["open_deg"] is not None or given["close_deg"] is not None else None)
            ex_start = ((given["exhaust_open_deg"], given["exhaust_close_deg"])
                        if given["exhaust_open_deg"] is not None or given["exhaust_close_deg"] is not None else None)
            opt = optimise_timing(spec, kw["fluid"], kw["p_supply"], kw["rpm"], objective=task["objective"],
                                  max_evaluations=task.get("max_evaluations", 30), start=start,
                                  exhaust_start=ex_start, **rest)
            r, evals, conv, how = opt.result, opt.evaluations, opt.converged, f"optimised ({opt.optimiser})"
            why = f"the timing optimiser ({opt.optimiser}) did not converge in {evals} evaluations"
            kw.update({k: getattr(opt, k) for k in opt.variables})   # the breakdown runs the same timing
            kw["inlet"] = opt.inlet
        else:
            r, evals, how = run_case(**kw).to_dict(), 1, "thesis table or --open/--close"
            conv, why = bool(r["converged"]), None
        rec = _record(task, r, spec.name)
        converged = conv and rec["converged"]  # the run's reason first, else the search's
        rec.update(timing=how, evaluations=evals, converged=converged, error=None,
                   convergence_reason=None if converged else r.get("convergence_reason") or why)
        if set(r["losses"]) == {"heat", "condensation", "leakage", "friction"}:
            b = loss_breakdown(kw, r)
            rec["loss_fractions"] = b["loss_fractions"]
            rec["loss_closure"] = b["closure"]
            rec["blow_through_mass_fraction"] = b["blow_through_mass_fraction"]
            if not b["converged_breakdown"]:  # its fractions rest on runs that did not settle: the record says so
                rec["converged"] = False
                why = (rec["convergence_reason"], b["breakdown_reason"])
                rec["convergence_reason"] = "; ".join(x for x in why if x)
        else:   # the breakdown is defined from the all-losses point
            rec["loss_fractions"] = {k: None for k in LOSS_KEYS}
            rec["loss_closure"] = None
            rec["blow_through_mass_fraction"] = None
        return rec
    except SolverError as e:
        rec = {k: None for k in RECORD_KEYS}
        # the point's own inputs, as a finished record names them: its size and inlet too (they were null)
        rec.update(geometry=spec.name, inlet=kw.get("inlet") or spec.default_inlet(), fluid=kw["fluid"],
                   p_supply_bar=kw["p_supply"] / 1e5, size_m3=task.get("size_m3"),
                   scale_factor=task["lam"], rpm=kw["rpm"], rpm_base=task["rpm_base"], converged=False,
                   error=str(e), loss_fractions={k: None for k in LOSS_KEYS})
        return rec


def run_study(tasks: list[dict], jobs: int | None = None, scheduler: str | None = None,
              progress: Callable[[int, dict], None] | None = None) -> list[dict]:
    """Records of every task, in the order of ``tasks``."""
    from ..executor import Executor

    with Executor(jobs=jobs, scheduler=scheduler) as ex:
        return list(ex.imap(run_point, tasks, on_done=progress))


def csv_row(rec: dict) -> dict:
    """A record flattened for the CSV file (loss fractions as loss_<name> columns)."""
    row = {k: rec.get(k) for k in RECORD_KEYS}
    for k in LOSS_KEYS:
        row[f"loss_{k}"] = (rec.get("loss_fractions") or {}).get(k)
    return row


CSV_COLUMNS = RECORD_KEYS + [f"loss_{k}" for k in LOSS_KEYS]


def best_by_size(records: list[dict], key: str = "power_brake_W") -> list[dict]:
    """Per (fluid, pressure, size): the record of the speed with the largest ``key`` (failed points skipped)."""
    best: dict[tuple, dict] = {}
    for r in records:
        v = r.get(key)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            continue
        k = (r["fluid"], r["p_supply_bar"], round(r["scale_factor"], 9))
        if k not in best or v > best[k][key]:
            best[k] = r
    return sorted(best.values(), key=lambda r: (r["fluid"], r["p_supply_bar"], r["scale_factor"]))
