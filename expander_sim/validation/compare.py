"""expsim against the thesis's measured tables: simulate every point at its test series' conditions.

Errors follow this project's convention, (model - measured) / |measured| (the thesis divides by the model
value). Operating conditions (supply pressure and temperature, back pressure, wall temperature) are the
series' own (``validation_data/operating_conditions.csv``), the valve timings the thesis's measured ones
(the machine files read them), the machine parameters those of ``[calibrated.<inlet>]`` in the machine
file: nothing here is set per point.
"""
from __future__ import annotations

import math
from typing import Callable, Iterable

from ..api import Result, RunState, run_case_near, run_case_state
from ..errors import InputError
from ..fluids import get_fluid
from ..fluids.transport import has_condensation
from ..losses.wall_balance import T_AMBIENT_DEFAULT_K
from ..machine import load_machine
from ..solver.driver import SolverSettings
from . import data, sqa_line

TOL = 0.05  # the +-5 % gate of the issue and of the thesis


def series_conditions(machine: str, inlet: str, fluid: str, p_supply_bar: float) -> dict:
    """Keyword arguments of :func:`run_case` for a test series (SI)."""
    oc = data.operating_conditions(machine, inlet, fluid, p_supply_bar)
    kw = {"geometry": machine, "inlet": inlet, "fluid": fluid, "p_supply": p_supply_bar * 1e5,
          "p_exhaust": oc["p_back_bar"] * 1e5, "T_wall": oc["T_wall_K"]}
    if oc.get("wall") == "balance":  # the wall's own heat balance, T_wall_K its first guess (issue 10 item 1)
        kw.update(wall="balance", T_ambient=oc["T_ambient_K"])
    if fluid != "steam":
        kw["T_supply"] = oc["T_supply_K"]  # steam: dry saturated vapour at the supply pressure (x_supply 1)
    return kw


def check_series(rows: list[dict]) -> None:
    """Each test series of ``rows`` runnable at its operating_conditions.csv conditions (fluid, pressures,
    supply temperature), before any point runs: a bad row is one line naming the file and the series, not every
    point of the series failing with a command-line flag's name."""
    from ..assemble import check_conditions

    for m, inlet, fluid, p in data.series_keys(rows):
        kw = series_conditions(m, inlet, fluid, p)
        try:
            check_conditions(kw["fluid"], kw["p_supply"], kw.get("T_supply"), kw["p_exhaust"])
        except InputError as e:
            col = {"p": "p_supply_bar", "p-exhaust": "p_back_bar", "T": "T_supply_K"}.get(e.field, e.field)
            raise InputError(f"operating_conditions.csv: the {m} {inlet} {fluid} {p:g} bar series: {col}", e.value,
                             e.allowed) from None
        if fluid == "steam":  # run as dry saturated vapour (series_conditions): a table saying otherwise was unread
            _check_saturated_supply(m, inlet, p, kw["p_supply"])
    check_points(rows)


#: how far a steam series' T_supply_K may lie from the saturation temperature it runs at [K] (the table's 2 decimals)
T_SAT_TOL_K = 0.05


def _check_saturated_supply(m: str, inlet: str, p_bar: float, p_supply: float) -> None:
    from ..fluids import get_fluid

    oc = data.operating_conditions(m, inlet, "steam", p_bar)
    where = f"operating_conditions.csv: the {m} {inlet} steam {p_bar:g} bar series"
    x = oc.get("x_supply")
    if x is not None and x != 1.0:
        raise InputError(f"{where}: x_supply", x, "1 or empty (a steam series is run as dry saturated vapour)")
    T_sat = float(get_fluid("steam").T_sat(p_supply))
    if abs(oc["T_supply_K"] - T_sat) > T_SAT_TOL_K:
        raise InputError(f"{where}: T_supply_K", oc["T_supply_K"], f"the saturation temperature {T_sat:.2f} K at "
                         f"{p_bar:g} bar (a steam series is run as dry saturated vapour)")


def check_points(rows: list[dict]) -> None:
    """Each point of ``rows`` assembled (its machine sampled at its speed: the timing tables' rows it reads, the
    machine and valve files) before any runs: a bad cell of a timing table is one line naming it and the point, not
    a failed point in a report that exits 0 (an outside probe). About 1.5 ms a point."""
    from ..assemble import assemble

    for row in {(r["machine"], r["inlet"], r["fluid"], float(r["p_supply_bar"]), float(r["rpm"])): r
                for r in rows}.values():
        kw = {k: v for k, v in series_conditions(row["machine"], row["inlet"], row["fluid"],
                                                 row["p_supply_bar"]).items() if k != "T_ambient"}
        try:
            assemble(rpm=float(row["rpm"]), **kw)
        except InputError as e:
            raise InputError(e.field, e.value, f"{e.allowed} (the {row['machine']} {row['inlet']} {row['fluid']} "
                             f"{float(row['p_supply_bar']):g} bar {float(row['rpm']):g} rpm point)") from None


def simulate(row: dict, spec=None, params: dict | None = None, settings: SolverSettings | None = None,
             traces: bool = False, calibrated: bool = True, p_supply_bar: float | None = None) -> Result:
    """Run one measured (or blind) point of ``torque.csv``/``mass_flow.csv`` at its series' conditions;
    ``p_supply_bar`` runs it at another supply pressure (the series' other conditions kept: a sensitivity)."""
    return simulate_state(row, spec, params, settings, traces, calibrated, p_supply_bar)[0]


def simulate_state(row: dict, spec=None, params: dict | None = None, settings: SolverSettings | None = None,
                   traces: bool = False, calibrated: bool = True, p_supply_bar: float | None = None,
                   start: RunState | None = None, retry_cold: bool = False) -> tuple[Result, RunState]:
    """:func:`simulate` from ``start`` (a nearby run's end state, or the cold start), with its end state;
    ``retry_cold``: a solve that fails from ``start`` is tried again from the cold start (api.run_case_near)."""
    kw = series_conditions(row["machine"], row["inlet"], row["fluid"], row["p_supply_bar"])
    if row.get("T_wall_hold_K") is not None:  # a wall solved elsewhere, held here (intervals.py's steps)
        kw = {k: v for k, v in kw.items() if k not in ("wall", "T_ambient")}
        kw["T_wall"] = row["T_wall_hold_K"]
    if p_supply_bar is not None:
        kw["p_supply"] = p_supply_bar * 1e5
    if spec is not None:
        kw["geometry"] = spec
    if retry_cold:
        return run_case_near(start, rpm=float(row["rpm"]), params=params, settings=settings, traces=traces,
                             calibrated=calibrated, **kw)
    return run_case_state(rpm=float(row["rpm"]), params=params, settings=settings, traces=traces,
                          calibrated=calibrated, start=start, **kw)


# the figures of a run that the validation tables use (all a worker sends back); the exhaust quality is the
# SQA's (sqa_quality), not the Result's equilibrium one
FIGURES = ("torque_indicated_Nm", "torque_brake_Nm", "converged", "mass_flow_kg_s", "T_wall_K")


def exhaust_dryness(res: Result) -> float | None:
    """The expander's exhaust dryness as the thesis's separating-and-throttling calorimeter (SQA) defines
    it, x = (h - h_f) / (h_g - h_f) of the mixed exhaust enthalpy h at the exhaust pressure (App. Tables 2-5
    compute it from h1, hf and hg; dryness.csv). In the wet region this is the model's equilibrium
    quality; a superheated exhaust gives x > 1 instead of no value, so a prediction that is too dry is
    compared (and fitted) by how far it is too dry rather than dropped. None: no exhaust enthalpy (flow
    reversed), a fluid with no saturation at that pressure, or one the model keeps dry (nitrogen, air: no
    wall film, an exhaust far above its dome, where x = 2-3 would mean nothing)."""
    if not has_condensation(get_fluid(res.fluid)):
        return None
    sat = _saturation(res)
    if sat is None or res.h_exhaust_J_kg is None:
        return None
    h_f, h_g, _T = sat
    return (res.h_exhaust_J_kg - h_f) / (h_g - h_f)


def _saturation(res: Result) -> tuple[float, float, float] | None:
    """h_f, h_g [J/kg] and T_sat [K] at the run's exhaust pressure (None: no saturation there)."""
    fl = get_fluid(res.fluid)
    try:
        liq, vap = fl.state_px(res.p_exhaust_Pa, 0.0), fl.state_px(res.p_exhaust_Pa, 1.0)
    except InputError:  # above the critical pressure or below the table: no dryness
        return None
    return float(liq["h"]), float(vap["h"]), float(vap["T"])


def sqa_line_figures(res: Result, line_flow: float | None = None) -> tuple[float | None, float | None]:
    """The machine's exhaust dryness (:func:`exhaust_dryness`) and k, the fall of the SQA's reading per W/K
    of the exhaust line's UA (:mod:`.sqa_line`) with ``line_flow`` [kg/s] through the line (the rig's
    weighed flow, :func:`.sqa_line.rig_flow`; None: the run's own mass flow); either None where it has no
    value."""
    x = exhaust_dryness(res)
    sat = _saturation(res)
    if x is None or sat is None:
        return x, None
    h_f, h_g, T_sat = sat
    T_amb = res.T_ambient_K if getattr(res, "T_ambient_K", None) is not None else T_AMBIENT_DEFAULT_K
    return x, sqa_line.dx_per_ua(res.mass_flow_kg_s if line_flow is None else line_flow, T_sat, h_g - h_f, T_amb)


def sqa_quality(res: Result, ua: float | None = None, line_flow: float | None = None) -> float | None:
    """The dryness the SQA reads for this run: the exhaust's (:func:`exhaust_dryness`) after the exhaust
    line to the SQA has lost its heat to the room (:mod:`.sqa_line`; ``ua`` [W/K], default the calibrated;
    ``line_flow`` [kg/s] through the line, default the run's own mass flow)."""
    x, k = sqa_line_figures(res, line_flow)
    return with_line(x, k, sqa_line.calibrated_ua() if ua is None else ua)


def with_line(x: float | None, k: float | None, ua: float) -> float | None:
    """x_SQA = x_exhaust - UA k (None where either is None)."""
    return None if x is None or k is None else x - ua * k


def table_torque(res: Result) -> float:
    """The model's figure of the thesis's table torque [N m]: that table is the transducer reading plus the
    motored friction (3.5.1, 'actual torque = recorded - friction'), so brake + the friction model's motored
    torque (indicated - (running - motored friction); the indicated torque where the running friction is
    the motored one)."""
    return res.torque_brake_Nm + res.torque_motored_Nm


def run_figures(res: Result, row: dict | None = None) -> dict:
    """The figures of :data:`FIGURES`, the table torque's (:func:`table_torque`) and the SQA exhaust quality of
    one run (``exhaust_quality``: as the SQA reads it, after the calibrated exhaust line; the machine's own and
    the line's k beside it), ``row`` its table row: at an SQA point the line carries the rig's weighed flow
    (:func:`.sqa_line.rig_flow`), elsewhere the run's own."""
    x, k = sqa_line_figures(res, None if row is None else sqa_line.rig_flow(row))
    return {**{f: getattr(res, f) for f in FIGURES}, "torque_table_Nm": table_torque(res),
            "exhaust_quality": with_line(x, k, sqa_line.calibrated_ua()),
            "exhaust_quality_machine": x, "sqa_dx_per_ua": k}


def _figures(row: dict, spec, catch: bool, params: dict | None = None, p_supply_bar: float | None = None,
             start: RunState | None = None, keep_state: bool = False) -> dict:
    """Simulate one point (``params`` overriding calibrated values, ``p_supply_bar`` the supply pressure,
    from ``start``); a failure (``catch``) becomes ``{"error_message": ...}``, reported, never hidden.
    ``keep_state``: the end state (``"state"``) and the run's wall time (``"wall_time_s"``) as well."""
    try:
        res, state = simulate_state(row, spec=spec, params=params, p_supply_bar=p_supply_bar, start=start)
    except Exception as e:  # noqa: BLE001
        if not catch:
            raise
        return {"error_message": str(e)}
    figs = {**run_figures(res, row), "error_message": None}
    if keep_state:
        figs.update(state=state, wall_time_s=res.wall_time_s)
    return figs


_WORKER_SPECS: dict[str, object] = {}  # per worker process: each machine file parsed and checked once


def worker_spec(machine: str):
    """The machine ``machine`` as loaded once in this process."""
    if machine not in _WORKER_SPECS:
        _WORKER_SPECS[machine] = load_machine(machine)
    return _WORKER_SPECS[machine]


def _figures_in_worker(task: tuple) -> dict:
    row, catch, keep_state, params, p_bar, *start = task
    return _figures(row, worker_spec(row["machine"]), catch, params, p_bar, *start, keep_state=keep_state)


def simulate_tasks(tasks: list[tuple], spec_for: Callable | None = None, executor=None,
                   progress: Callable | None = None, catch: bool = False, keep_state: bool = False) -> list[dict]:
    """:func:`_figures` of every ``(row, params, p_supply_bar)`` or ``(row, params, p_supply_bar, start)``,
    in order: in this process (machines from ``spec_for``) or on an :class:`~expander_sim.executor.Executor`
    (each worker loads the machine files itself). ``progress(i, n, row)`` as each run finishes."""
    n = len(tasks)
    if executor is None or executor.kind == "serial":
        out = []
        for i, (r, params, p_bar, *start) in enumerate(tasks):
            out.append(_figures(r, spec_for(r["machine"]) if spec_for else None, catch, params, p_bar, *start,
                                keep_state=keep_state))
            if progress:
                progress(i, n, r)
        return out
    done = (lambda i, _res: progress(i, n, tasks[i][0])) if progress else None
    return executor.map(_figures_in_worker, [(t[0], catch, keep_state, *t[1:]) for t in tasks], on_done=done)


def simulate_rows(rows: list[dict], spec_for: Callable | None = None, executor=None,
                  progress: Callable | None = None, catch: bool = False) -> list[dict]:
    """:func:`simulate_tasks` of every row at its series' conditions and calibrated values."""
    return simulate_tasks([(r, None, None) for r in rows], spec_for, executor, progress, catch)


#: the fluids of the measured series (validation_data/torque.csv)
VALIDATED_FLUIDS = ("steam", "nitrogen")


def torque_rows(machines: Iterable[str] | None = None) -> list[dict]:
    """The torque points :func:`torque_records` simulates: steam and nitrogen, of ``machines`` (or all)."""
    return [r for r in data.load_torque()
            if (machines is None or r["machine"] in machines) and r["fluid"] in VALIDATED_FLUIDS]


def torque_records(machines: Iterable[str] | None = None, spec_for: Callable | None = None,
                   progress: Callable | None = None, executor=None, pred=None) -> list[dict]:
    """One record per torque point (measured and withheld) with expsim's, GT-POWER's and the errors;
    the points run on ``executor`` where one is given (:func:`simulate_rows`), or come from ``pred``
    (:class:`~expander_sim.validation.intervals.Predictions`, which adds the 95 % interval)."""
    rows = torque_rows(machines)
    figs = [pred.figures(r) for r in rows] if pred is not None else \
        simulate_rows(rows, spec_for, executor, progress, catch=True)
    out = []
    for r, fig in zip(rows, figs):
        # the table's torque adds the motored friction to the transducer's: compared with its model figure
        # (table_torque); the p-V torque with the indicated one
        t_sim, t_ind = fig.get("torque_table_Nm"), fig.get("torque_indicated_Nm")
        lo, hi = pred.interval("torque_table", r) if pred is not None else (None, None)
        extra = {"torque_brake_sim_Nm": fig.get("torque_brake_Nm"), "converged": fig.get("converged", False),
                 "mass_flow_sim_kg_s": fig.get("mass_flow_kg_s"),
                 "exhaust_quality_sim": fig.get("exhaust_quality"), "error_message": fig.get("error_message"),
                 "T_wall_K": fig.get("T_wall_K"), "torque_sim_lo_Nm": lo, "torque_sim_hi_Nm": hi,
                 "torque_sim_gauge_Nm": pred.gauge("torque_table", r) if pred is not None else None,
                 "torque_indicated_sim_Nm": t_ind}
        meas = r["torque_measured_Nm"]
        gt = r["torque_gt_Nm"]
        pv = r.get("torque_pv_Nm")  # the thesis's indicated torque from its measured p-V loop (Eq. 3.1/3.2)
        out.append({
            "quantity": "torque",
            "machine": r["machine"], "inlet": r["inlet"], "fluid": r["fluid"], "p_supply_bar": r["p_supply_bar"],
            "rpm": r["rpm"], "torque_measured_Nm": meas, "torque_sim_Nm": t_sim, "torque_gt_Nm": gt,
            "error_sim": None if (meas is None or t_sim is None) else data.relative_error(t_sim, meas),
            "error_gt": None if (meas is None or gt is None) else data.relative_error(gt, meas),
            "torque_pv_Nm": pv,
            "error_sim_vs_pv": None if (pv is None or t_ind is None) else data.relative_error(t_ind, pv),
            "error_pv": None if (meas is None or pv is None) else data.relative_error(pv, meas),
            "status": r["status"], "source": r["source"], **extra,
        })
    return out


def series_summary(records: list[dict]) -> list[dict]:
    """Per series: points, expsim's and GT-POWER's count within +-5 % and mean absolute error."""
    keys = sorted({(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]) for r in records})
    out = []
    for k in keys:
        rs = [r for r in records if (r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]) == k
              and r["torque_measured_Nm"] is not None]
        if not rs:
            continue
        es = [r["error_sim"] for r in rs if r["error_sim"] is not None]
        eg = [r["error_gt"] for r in rs if r["error_gt"] is not None]
        both = [r for r in rs if r["error_gt"] is not None and r["error_sim"] is not None]
        out.append({
            "machine": k[0], "inlet": k[1], "fluid": k[2], "p_supply_bar": k[3], "n": len(rs),
            "sim_within": sum(abs(e) <= TOL for e in es), "sim_mae": _mae(es),
            "n_gt": len(eg), "gt_within": sum(abs(e) <= TOL for e in eg), "gt_mae": _mae(eg),
            "sim_mae_on_gt_points": _mae([r["error_sim"] for r in both]),
            "sim_within_on_gt_points": sum(abs(r["error_sim"]) <= TOL for r in both),
        })
    return out


def mass_flow_rows(machines: Iterable[str] | None = None) -> list[dict]:
    """The measured steam mass flows (condenser weighing) of ``machines`` (or all)."""
    return [r for r in data.load_mass_flow(flag="m") if machines is None or r["machine"] in machines]


def dryness_rows(machines: Iterable[str] | None = None) -> list[dict]:
    """The SQA exhaust dryness points of ``machines`` (or all), with their series keys filled in."""
    return [{**r, "fluid": r.get("fluid") or "steam", "p_supply_bar": r.get("p_supply_bar") or 10}
            for r in data.load_dryness() if machines is None or r["machine"] in machines]


def _quantity_record(quantity: str, r: dict, measured: float, sim: float | None, pred) -> dict:
    """The ``--json`` record of a mass-flow or exhaust-quality point (the contract's keys)."""
    lo, hi = pred.interval(quantity, r) if pred is not None else (None, None)
    return {"quantity": quantity, "machine": r["machine"], "inlet": r["inlet"], "fluid": r["fluid"],
            "p_supply_bar": r["p_supply_bar"], "rpm": r["rpm"], "measured": measured, "sim": sim,
            "sim_lo": lo, "sim_hi": hi, "sim_gauge": pred.gauge(quantity, r) if pred is not None else None,
            "source": r["source"]}


def mass_flow_records(spec_for: Callable | None = None, executor=None, pred=None,
                      machines: Iterable[str] | None = None) -> list[dict]:
    """Measured steam mass flows against expsim's at the same point."""
    rows = mass_flow_rows(machines)
    figs = [pred.figures(r) for r in rows] if pred is not None else simulate_rows(rows, spec_for, executor)
    out = []
    for r, res in zip(rows, figs):
        sim = res.get("mass_flow_kg_s")
        rec = _quantity_record("mass_flow", r, r["mass_flow_kg_s"], sim, pred)
        out.append({**rec, "mass_flow_measured_kg_s": r["mass_flow_kg_s"], "mass_flow_sim_kg_s": sim,
                    "error_sim": None if sim is None else data.relative_error(sim, r["mass_flow_kg_s"])})
    return out


def dryness_records(spec_for: Callable | None = None, executor=None, pred=None,
                    machines: Iterable[str] | None = None) -> list[dict]:
    """Measured exhaust dryness (SQA) against expsim's, defined as the SQA defines it (:func:`sqa_quality`)."""
    rows = dryness_rows(machines)
    figs = [pred.figures(r) for r in rows] if pred is not None else simulate_rows(rows, spec_for, executor)
    out = []
    for r, res in zip(rows, figs):
        x = res.get("exhaust_quality")
        rec = _quantity_record("exhaust_quality", r, r["x_exhaust"], x, pred)
        out.append({**rec, "x_measured": r["x_exhaust"], "x_sim": x,
                    "error_abs": None if x is None else x - r["x_exhaust"],
                    "sim_model_flow": _with_model_flow(res, r)})
    return out


def _with_model_flow(fig: dict, row: dict) -> float | None:
    """The SQA reading with the model's own mass flow through the exhaust line instead of the rig's weighed one
    (a stated sensitivity: the line's loss per kilogram then carries the model's mass-flow error too)."""
    rig, mdot, k = sqa_line.rig_flow(row), fig.get("mass_flow_kg_s"), fig.get("sqa_dx_per_ua")
    if rig is None or k is None or not (mdot and mdot > 0.0):
        return None
    return with_line(fig.get("exhaust_quality_machine"), k * rig / mdot, sqa_line.calibrated_ua())


def _mae(errs: list[float]) -> float | None:
    return sum(abs(e) for e in errs) / len(errs) if errs else None


def load_spec_cache() -> Callable:
    """A memoised machine loader (the validation runs each machine many times)."""
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_machine(name)
        return cache[name]

    return get


def fmt_pct(e: float | None, signed: bool = True) -> str:
    if e is None or (isinstance(e, float) and math.isnan(e)):
        return "   n/a"
    return f"{100 * e:+6.1f}%" if signed else f"{100 * e:5.1f}%"
