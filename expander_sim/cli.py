"""Command line: ``expsim run``, ``expsim sweep`` (and the validation commands). Parsing and printing only."""
from __future__ import annotations

import argparse
import csv
import gc
import io
import json
import math
import re
import sys
import warnings
from pathlib import Path
from typing import Sequence

from .durable import replace_files
from .errors import InputError, SolverError, UnusedInputWarning, check_output_path, check_replaceable, interruptible
from .executor import add_executor_args
from .progress import add_quiet_arg
from .units import parse_quantity, parse_range

DEFAULT_CASE = {"geometry": "wankel", "fluid": "steam", "p": "10bar", "rpm": "600rpm"}

SWEEP_COLUMNS = [
    "geometry", "inlet", "fluid", "p_supply_bar", "T_supply_K", "p_exhaust_bar", "rpm",
    "torque_indicated_Nm", "torque_friction_Nm", "torque_brake_Nm", "power_indicated_W", "power_brake_W",
    "mass_flow_kg_s", "isentropic_efficiency", "exhaust_quality", "heat_to_wall_J", "leakage_kg",
    "converged", "convergence_reason", "cycles", "mass_balance_rel", "energy_balance_rel", "wall_time_s",
]


class _StoreOnce(argparse._StoreAction):
    """argparse's plain store, refusing a second value: the last one won silently (``--rpm 200 --rpm 300`` ran
    300 alone, where a repeated ``--p`` makes a grid)."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = namespace.__dict__.setdefault("_given_once", {})
        if self.dest in seen:
            raise argparse.ArgumentError(self, f"given twice ({seen[self.dest]!r}, then {values!r}): give it once")
        seen[self.dest] = values
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)
        # a value that starts with a minus and a digit is a value ("--T -10C", "--open -20deg"), not an option:
        # argparse's own test takes only bare numbers such as -10 for negative values
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # one line, no usage dump
        self.exit(2, f"expsim: error: {message}\n")


def _add_case_args(p: argparse.ArgumentParser, sweep: bool) -> None:
    p.add_argument("--geometry", default=DEFAULT_CASE["geometry"],
                   help="uniflow, counterflow, wankel, or a path to a machine TOML file")
    p.add_argument("--inlet", default=None, help="solenoid, port or injector (default: the machine's first)")
    if sweep:
        p.add_argument("--fluid", action="append", help="fluid name; repeat for a grid (default steam)")
        p.add_argument("--p", action="append", help="supply pressure, e.g. 10bar; repeat for a grid")
        p.add_argument("--rpm", default=None, help="speeds: 100:2000:100 or 200,300,400 (default: tested)")
    else:
        p.add_argument("--fluid", default=DEFAULT_CASE["fluid"], help="steam, nitrogen, air or a CoolProp name")
        p.add_argument("--p", default=DEFAULT_CASE["p"], help="supply pressure, e.g. 10bar, 150psi, 1MPa")
        p.add_argument("--rpm", default=DEFAULT_CASE["rpm"], help="shaft speed, e.g. 600rpm")
    p.add_argument("--T", default=None, help="supply temperature, e.g. 180C or 453K (default: saturated "
                   "vapour for condensable fluids below the critical pressure, 303 K for gases)")
    p.add_argument("--superheat", default=None, help="supply superheat above saturation, e.g. 10K (condensable "
                   "fluids; instead of --T)")
    p.add_argument("--p-exhaust", default=None, help="exhaust back pressure (default 1.2bar steam, 1.01325bar gas)")
    p.add_argument("--open", default=None, help="inlet opens this many crank deg before TDC (overrides tables)")
    p.add_argument("--close", default=None, help="inlet closes this many crank deg after TDC")
    p.add_argument("--losses", default="all", help="all, none, or a list of heat,condensation,leakage,friction")
    p.add_argument("--T-wall", default=None, help="wall temperature, e.g. 120C (default: between the exhaust "
                   "saturation and supply temperatures for steam, the supply temperature for gases)")
    p.add_argument("--heat-model", default=None, help="woschni, annand, adair, wankel, constant (h from the machine "
                   "file's [calibration.h_const]) or none (default: per machine)")


def _case_kwargs(a: argparse.Namespace) -> dict:
    kw = {"geometry": a.geometry, "inlet": a.inlet, "losses": a.losses}
    if a.T is not None:
        kw["T_supply"] = parse_quantity(a.T, "temperature", "T")
        if kw["T_supply"] <= 0:
            raise InputError("T", a.T, "an absolute temperature above 0 K")
    if a.superheat is not None:
        from .fluids.supply import parse_temperature_difference

        kw["superheat"] = parse_temperature_difference(a.superheat, "superheat")
    if a.p_exhaust is not None:
        kw["p_exhaust"] = parse_quantity(a.p_exhaust, "pressure", "p-exhaust")
    if a.T_wall is not None:
        kw["T_wall"] = parse_quantity(a.T_wall, "temperature", "T-wall")
    if a.heat_model is not None:
        kw["heat_model"] = a.heat_model
    if a.open is not None:
        kw["open_deg"] = parse_quantity(a.open, "angle", "open")
    if a.close is not None:
        kw["close_deg"] = parse_quantity(a.close, "angle", "close")
    return kw


def _warn_unused(a: argparse.Namespace) -> None:
    """One stderr line for a wall flag the chosen losses never read: after the command's work, so that a bad
    input elsewhere still gets its one line (the figures stand: they are what was asked for)."""
    from .assemble import parse_losses, unused_inputs

    for line in unused_inputs(parse_losses(a.losses), a.heat_model, a.T_wall,
                              names={"heat_model": "--heat-model", "T_wall": "--T-wall", "losses": "--losses"}):
        sys.stderr.write(f"expsim: warning: {line}\n")


def _add_exhaust_args(p: argparse.ArgumentParser) -> None:
    """--exhaust-open/--exhaust-close: a commanded exhaust valve's timing (the counter-flow's)."""
    p.add_argument("--exhaust-open", default=None, help="commanded exhaust valve (counterflow): opens at this "
                   "crank angle, read as the machine's exhaust table (the shipped counterflow: deg after TDC)")
    p.add_argument("--exhaust-close", default=None, help="commanded exhaust valve (counterflow): closes at this "
                   "crank angle (the shipped counterflow: deg after TDC)")


def _exhaust_kwargs(a: argparse.Namespace) -> dict:
    kw = {}
    for flag in ("open", "close"):
        v = getattr(a, f"exhaust_{flag}", None)
        if v is not None:
            kw[f"exhaust_{flag}_deg"] = parse_quantity(v, "angle", f"exhaust-{flag}")
    return kw


def _json_default(o):
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)


def _clean(o):
    """NaN and inf are not JSON: they become null."""
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_clean(v) for v in o]
    return o


def _summary(r: dict) -> str:
    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)
    lines = [
        f"expsim  {r['geometry']} / {r['inlet']} inlet / {r['fluid']}  "
        f"{r['p_supply_Pa'] / 1e5:.3g} bar, {r['T_supply_K'] - 273.15:.1f} C -> {r['p_exhaust_Pa'] / 1e5:.3g} bar"
        f"  at {r['rpm']:g} rpm",
        f"  torque indicated   {r['torque_indicated_Nm']:9.4f} N m     brake {r['torque_brake_Nm']:9.4f} N m"
        f"   (friction {r['torque_friction_Nm']:.4f})",
        f"  power indicated    {r['power_indicated_W']:9.2f} W       brake {r['power_brake_W']:9.2f} W",
        f"  mass flow          {r['mass_flow_kg_s'] * 1e3:9.4f} g/s     ({r['mass_per_cycle_kg'] * 1e6:.2f} mg per"
        f" cycle, filling factor {f(r['filling_factor'], '.3f')})",
        f"  isentropic eff.    {f(r['isentropic_efficiency'], '9.4f')}         exhaust quality "
        f"{f(r['exhaust_quality'], '.4f')} ({r['exhaust_phase']})",
        # + 0.0: a round-off heat of -1e-12 J printed as "-0.0000" read as a loss where there is none
        f"  heat to wall       {round(r['heat_to_wall_J'], 4) + 0.0:9.4f} J/cycle  leakage {r['leakage_kg'] * 1e6:.3f} mg/cycle",
        f"  converged {r['converged']} after {r['cycles']} cycles; mass residual {r['mass_balance_rel']:.1e},"
        f" energy residual {r['energy_balance_rel']:.1e}; {r['wall_time_s']:.2f} s",
    ]
    return "\n".join(lines)


def _warn(r: dict) -> None:
    """One stderr line per caveat of a finished run: the figures are printed anyway (exit 0)."""
    if not r["converged"]:
        sys.stderr.write(f"expsim: warning: not converged: {r['convergence_reason']}\n")
    for note in ("exhaust_note", "wall_note"):
        if r.get(note):
            sys.stderr.write(f"expsim: warning: {r[note]}\n")


def cmd_run(a: argparse.Namespace) -> int:
    from .api import run_case

    kw = _case_kwargs(a)
    kw["fluid"] = a.fluid
    kw["p_supply"] = parse_quantity(a.p, "pressure", "p")
    kw["rpm"] = parse_quantity(a.rpm, "speed", "rpm")
    kw.update(_exhaust_kwargs(a))
    r = run_case(traces=a.traces, **kw).to_dict()
    _warn(r)
    _warn_unused(a)
    if a.json:
        print(json.dumps(_clean(r), default=_json_default))
    else:
        print(_summary(r))
    return 0


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


# the cells of a sweep row that hold numbers (empty where a failed point has none) and the one that holds a flag
_SWEEP_TEXT = ("geometry", "inlet", "fluid", "converged", "convergence_reason")
_SWEEP_NUMBERS = [c for c in SWEEP_COLUMNS if c not in _SWEEP_TEXT]


def _fluid_cell(name: str) -> str:
    from .fluids import resolve_name

    return resolve_name(name)


def _sweep_row_problem(row: dict) -> str | None:
    """What a sweep table's row read back on resume has that `_sweep_row` never writes, or None."""
    for c in _SWEEP_NUMBERS:
        v = row.get(c) or ""
        if v:
            try:
                ok = math.isfinite(float(v))
            except ValueError:
                ok = False
            if not ok:
                return f"{c} {v!r} is not a finite number"
    if row.get("converged") not in ("True", "False"):
        return f"converged {row.get('converged')!r} is not True or False"
    # the point's inputs as its cells show them and as its key holds them: a cell edited by hand would keep another
    # point's numbers under its name, and that point would never run. Compared as the sweep writes the cell
    # (_cell: 6 significant digits), so a row it wrote is never refused
    inputs = dict(part.split("=", 1) for part in (row.get("case_key") or "").split(";") if "=" in part)
    for key in ("rpm", "fluid"):  # every key a sweep writes names them (case_key)
        if key not in inputs:
            return f"its case_key {(row.get('case_key') or '')[:60]!r} names no {key}"
    for col, key, to_cell in (("rpm", "rpm", lambda v: _cell(float(v))),
                              ("p_supply_bar", "p_supply", lambda v: _cell(float(v) / 1e5)),
                              ("p_exhaust_bar", "p_exhaust", lambda v: _cell(float(v) / 1e5)),
                              ("T_supply_K", "T_supply", lambda v: _cell(float(v))),
                              ("inlet", "inlet", str.lower), ("fluid", "fluid", _fluid_cell)):
        if key not in inputs or not row.get(col):
            continue
        try:
            want = to_cell(inputs[key])
        except (ValueError, InputError):
            continue  # a key this version cannot read is no evidence against the row
        if (row[col].lower() if col == "inlet" else row[col]) != want:
            return f"{col} {row[col]} is not the point of its case_key ({key}={inputs[key]})"
    return None


def _sweep_row(kw: dict, r, inlet: str = "", fluid: str = "") -> dict:
    """A sweep result (or the SolverError of its point) as a CSV row of formatted cells; ``inlet`` and
    ``fluid`` name a failed point's as a result row does (the machine's inlet, the fluid's CoolProp name)."""
    if isinstance(r, SolverError):  # one bad point must not lose the others
        return {"geometry": kw["geometry"], "inlet": inlet or kw.get("inlet") or "", "fluid": fluid or kw["fluid"],
                "p_supply_bar": _cell(kw["p_supply"] / 1e5), "rpm": _cell(kw["rpm"]), "converged": False,
                "error": str(r)}
    row = dict(r)
    row["p_supply_bar"] = r["p_supply_Pa"] / 1e5
    row["p_exhaust_bar"] = r["p_exhaust_Pa"] / 1e5
    return {k: _cell(v) for k, v in row.items()}


def cmd_sweep(a: argparse.Namespace) -> int:
    from .api import sweep
    from .assemble import check_conditions
    from .fluids import resolve_name
    from .machine import load_machine
    from .progress import Progress
    from .sweep_store import MACHINE_KEY, SweepStore, case_key

    base = _case_kwargs(a)
    # a fluid named twice (steam, water, Water: one CoolProp fluid) is one fluid, under the first name given (the
    # rows' keys keep that name, so a table resumes as before)
    named: dict[str, str] = {}
    for f in a.fluid or ["steam"]:
        named.setdefault(resolve_name(f), f)
    fluids = list(named.values())
    pressures = [parse_quantity(p, "pressure", "p") for p in (a.p or ["10bar"])]
    spec = load_machine(a.geometry)  # once: its tested speeds and the digest of its files below
    speeds = _speeds(a, spec)
    from .executor import check_jobs, check_scheduler

    if a.scheduler is not None:  # before the table's header goes out
        check_scheduler(a.scheduler)
    else:
        check_jobs(a.jobs)
    # every point's conditions before any point runs, where the grid has several: a bad one would otherwise stop
    # the sweep midway, after the good ones ran (one fluid at one pressure fails on its first point: no check
    # needed, and none made, since checking it here first costs the headline sweep ~5 % of its time)
    combos = [(f, p) for f in dict.fromkeys(fluids) for p in dict.fromkeys(pressures)]
    if len(combos) > 1:
        for f, p in combos:
            check_conditions(f, p, base.get("T_supply"), base.get("p_exhaust"), base.get("superheat"))
    grid = [{**base, "fluid": f, "p_supply": p, "rpm": n} for f in fluids for p in pressures for n in speeds]
    columns = SWEEP_COLUMNS + ["error"]
    # a row is keyed by its inputs and by the content of the files its machine is read from: a resumed sweep
    # of an edited machine file runs its points again rather than keep rows of the old machine
    source = spec.source_digest()
    keys = [case_key({**kw, MACHINE_KEY: source}) for kw in grid]
    # a point named twice (10bar and 1MPa, or 300,300) is one point: run and written once
    first = {k: i for i, k in reversed(list(enumerate(keys)))}
    grid = [kw for i, kw in enumerate(grid) if first[keys[i]] == i]
    keys = list(dict.fromkeys(keys))
    if a.out is not None and not str(a.out).strip():
        raise InputError("out", a.out, "a file path (leave --out out to print the table)")
    if a.out:
        check_output_path("out", a.out)
    store = SweepStore(a.out, columns, _sweep_row_problem) if a.out else None
    todo = [i for i, k in enumerate(keys) if store is None or k not in store]
    failures = 0
    bar = Progress(len(grid), "sweep", quiet=a.quiet, initial=len(grid) - len(todo))

    inlet = a.inlet or spec.default_inlet()

    def point(kw: dict) -> str:
        return f"{kw['fluid']} {kw['p_supply'] / 1e5:g} bar {kw['rpm']:g} rpm"

    def row_of(kw: dict, r) -> dict:
        return _sweep_row(kw, r, inlet, resolve_name(kw["fluid"]) if isinstance(r, SolverError) else "")

    def finished(j: int, r) -> None:  # completion order: stored at once, before earlier points are done
        kw = grid[todo[j]]
        if store is not None:
            store.append(keys[todo[j]], row_of(kw, r))
        bar.update(point(kw))

    try:
        w = None
        if store is None:  # its header with the first row: a sweep that cannot start (a cluster that does not
            w = csv.DictWriter(sys.stdout, fieldnames=columns, extrasaction="ignore")  # answer) prints no table
        for j, r in enumerate(sweep([grid[i] for i in todo], jobs=a.jobs, scheduler=a.scheduler,
                                    progress=finished, errors="yield")):
            if w is not None and j == 0:
                w.writeheader()
            if isinstance(r, SolverError):
                failures += 1
                bar.note(f"expsim: warning: point {point(grid[todo[j]])} failed (its row carries the error): {r}")
            if w is not None:  # stdout: rows in the sweep's order as soon as their predecessors are done
                w.writerow(row_of(grid[todo[j]], r))
                sys.stdout.flush()
        if store is not None:
            stale = store.finish(keys)
            if stale:
                bar.note(f"expsim: note: {stale} row(s) of the same points on an earlier version of the machine file "
                         "replaced by this run's")
            failures = sum(1 for k in keys if store.rows[k].get("error"))
        if failures:
            bar.note(f"expsim: warning: {failures} of {len(keys)} points failed")
    finally:
        bar.close()
        if store is not None:
            store.close()
    _warn_unused(a)  # after the bar, which would redraw over it
    return 0 if failures == 0 else 3


def _speeds(a: argparse.Namespace, spec, runs: bool = True) -> list[float]:
    """``--rpm`` (a range or list) or, without it, the speeds the thesis tested the machine's inlet at [rpm];
    ``runs``: each the speed of a run, inside the one rpm range (else a base machine's speed, any > 0: scale's
    piston-speed rule runs each size at its own)."""
    from .machine import RPM_RANGE
    from .parameter import check_range

    speeds = parse_range(a.rpm, "speed", "rpm") if a.rpm is not None else list(spec.tested_rpm(a.inlet))
    lo, hi = RPM_RANGE if runs else (0.0, math.inf)
    for s in speeds:
        check_range("rpm", s, lo, hi, unit="rpm", lo_open=not runs)
    return speeds


def _parse_sizes(text: str) -> list[float]:
    """``4.3cc,0.1l,1l`` -> swept volumes [m3] (per chamber)."""
    items = [t.strip() for t in str(text).split(",")]
    if not all(items):  # "4.3cc,,1l": a size left out by a slip, refused as sweep --rpm refuses "100,,200"
        raise InputError("sizes", text, "a comma list of swept volumes > 0, e.g. 4.3cc,0.1l,0.5l (no empty item)")
    sizes = [parse_quantity(t, "volume", "sizes") for t in items]
    if not sizes or any(not v > 0 for v in sizes):
        raise InputError("sizes", text, "a comma list of swept volumes > 0, e.g. 4.3cc,0.1l,0.5l")
    if len(set(sizes)) < len(sizes):  # the same machine twice: its rows twice in the table
        raise InputError("sizes", text, "each swept volume once")
    return sizes


def cmd_optimise(a: argparse.Namespace) -> int:
    from .scaling.optimise import optimise_timing

    kw = _case_kwargs(a)
    for k in ("open_deg", "close_deg"):
        kw.pop(k, None)
    start = None
    if a.open is not None or a.close is not None:
        start = tuple(None if v is None else parse_quantity(v, "angle", flag)
                      for v, flag in ((a.open, "open"), (a.close, "close")))  # a missing one: the thesis timing's
    ex = _exhaust_kwargs(a)
    exhaust_start = None
    if ex:
        exhaust_start = (ex.get("exhaust_open_deg"), ex.get("exhaust_close_deg"))
    geometry = kw.pop("geometry")
    if a.inlet_only:
        from .machine import load_machine
        from .machine.builders import has_commanded_exhaust

        spec = load_machine(geometry)
        if not has_commanded_exhaust(spec.type):
            raise InputError("inlet-only", True, f"only on a machine with a commanded exhaust valve (counterflow); "
                             f"{spec.name} ({spec.type}) has none, so its inlet alone is optimised without it")
    opt = optimise_timing(geometry, a.fluid, parse_quantity(a.p, "pressure", "p"),
                          parse_quantity(a.rpm, "speed", "rpm"), objective=a.objective,
                          max_evaluations=a.max_evaluations, flat_deg=a.flatness, start=start,
                          exhaust=not a.inlet_only, exhaust_start=None if a.inlet_only else exhaust_start,
                          jobs=a.jobs, scheduler=a.scheduler, **(ex if a.inlet_only else {}), **kw)
    _warn_unused(a)
    d = opt.to_dict()
    d.pop("result")
    if a.json:
        print(json.dumps(_clean(d), default=_json_default))
        return 0
    b = d["baseline"]

    def shown(v) -> str:
        return "none (nothing admitted: the flow runs backwards)" if v is None else f"{v:.5g}"

    print(f"expsim optimise  {d['geometry']} / {d['inlet']} / {d['fluid']}  {d['p_supply_bar']:g} bar at "
          f"{d['rpm']:g} rpm, objective {d['objective']} ({d['optimiser']})")
    print(f"  optimum   open {d['open_deg']:7.2f} deg before TDC, close {d['close_deg']:7.2f} deg after TDC:"
          f" {d['objective']} {shown(d['objective_value'])}, brake torque {d['torque_brake_Nm']:.4f} N m")
    print(f"  thesis    open {b['open_deg']:7.2f} deg before TDC, close {b['close_deg']:7.2f} deg after TDC:"
          f" {d['objective']} {shown(b['objective_value'])}, brake torque {b['torque_brake_Nm']:.4f} N m")
    if d["exhaust_open_deg"] is not None and "exhaust_open_deg" in d["variables"]:
        print(f"  exhaust   optimum open {d['exhaust_open_deg']:7.2f}, close {d['exhaust_close_deg']:7.2f}; thesis "
              f"open {b['exhaust_open_deg']:7.2f}, close {b['exhaust_close_deg']:7.2f} (deg, read "
              f"{d['exhaust_reading']})")
    elif d["exhaust_open_deg"] is not None or d["exhaust_close_deg"] is not None:  # held, not searched
        held = ", ".join(f"{k} {d[f'exhaust_{k}_deg']:g}" for k in ("open", "close")
                         if d[f"exhaust_{k}_deg"] is not None)
        print(f"  exhaust   held at {held} deg (--exhaust-open/--exhaust-close, in the thesis timing's run too)")
    for f in d["flatness"]:
        where = ", ".join(f"{k[:-4]} {f[k]:7.2f}" for k in d["variables"])
        print(f"  around    {where}: {f['objective_value']}")
    print(f"  {d['evaluations']} evaluations, converged {d['converged']}")
    if d["note"]:
        print(f"  note: {d['note']}")
    return 0


def cmd_scale(a: argparse.Namespace) -> int:
    from .machine import load_machine
    from .progress import Progress
    from .scaling import study
    from .scaling.similarity import scale_data, scale_factor, displacement_of
    from .scaling.toml_out import SCALED_BY, write_machine

    for flag, v, what in (("objective", a.objective, "what the timing re-optimised at each point maximises"),
                          ("max-evaluations", a.max_evaluations, "the simulations each re-optimisation may take")):
        if v is not None and not a.optimise:  # read only by the re-optimisation: a silent no-op otherwise
            raise InputError(flag, v, f"a value only with --optimise ({what})")
    spec = load_machine(a.geometry)
    sizes = _parse_sizes(a.sizes)
    from .scaling.similarity import friction_rule_for

    friction_rule_for(spec, a.friction_rule)  # pnh on a machine without a bore and stroke: refused before any work
    if a.write_only and a.write_machine is None:
        raise InputError("write-only", True, "--write-machine PATH beside it (it writes the scaled machine files "
                         "and runs nothing)")
    if a.write_only:  # it runs nothing: an output of the runs asked beside it would silently not be made
        for flag, v in (("out", a.out), ("json", a.json or None), ("plots", a.plots), ("optimise", a.optimise or None)):
            if v is not None:
                raise InputError(flag, v, "no outputs of the runs with --write-only (it writes the machine files "
                                 "and runs nothing)")
    # every flag checked before anything is written or run
    base = _case_kwargs(a)
    base.pop("geometry")
    fluids = a.fluid or ["steam"]
    pressures = [parse_quantity(p, "pressure", "p") for p in (a.p or ["10bar"])]
    speeds = _speeds(a, spec, runs=a.rule == "rpm")
    if a.out is not None:
        check_output_path("out", a.out)  # before the study runs, so no finished point is lost
        check_replaceable("out", a.out, ",".join(study.CSV_COLUMNS[:3]), "a table an earlier expsim scale wrote")
    if a.plots is not None:
        check_output_path("plots", a.plots, directory=True)
    if a.write_machine is not None:
        V0 = displacement_of(spec)
        target = Path(a.write_machine)
        one_file = len(sizes) == 1 and target.suffix == ".toml"
        if one_file:
            check_output_path("write-machine", a.write_machine)
        else:
            check_output_path("write-machine", a.write_machine, directory=True)
        from .machine import MachineSpec

        machines = []
        for V in sizes:
            sc = scale_data(spec, scale_factor(V, V0), friction=a.friction_rule)
            out = target if one_file else target / f"{sc.data['name']}.toml"
            MachineSpec(sc.data, out)  # the loader's checks first: a file written is a file `run` accepts
            check_output_path("write-machine", str(out))
            check_replaceable("write-machine", out, SCALED_BY, "a machine an earlier expsim scale wrote")
            machines.append((V, sc, out))
        for V, sc, out in machines:  # every target checked before any is written
            write_machine(sc.data, out, f"{spec.name} scaled to {V * 1e6:g} cc {SCALED_BY} (docs/SCALING.md)")
            sys.stderr.write(f"expsim: wrote {out}\n")
        if a.write_only:
            return 0
    tasks = study.plan(spec, sizes, fluids, pressures, speeds, rule=a.rule, objective=a.objective or "power",
                       optimise=a.optimise, case=base,
                       max_evaluations=30 if a.max_evaluations is None else a.max_evaluations,
                       friction_rule=a.friction_rule)
    bar = Progress(len(tasks), "scale", quiet=a.quiet)

    def finished(j: int, r) -> None:
        t = tasks[j]
        bar.update(f"x{t['lam']:.3g} {t['case']['fluid']} {t['case']['rpm']:.4g} rpm")

    try:
        records = study.run_study(tasks, jobs=a.jobs, scheduler=a.scheduler, progress=finished)
    finally:
        bar.close()
    _warn_unused(a)
    for r in records:  # one line per point whose figures rest on an unsettled run (they are reported anyway)
        if not r.get("error") and not r.get("converged"):
            sys.stderr.write(f"expsim: warning: {r['size_m3'] * 1e6:g} cc {r['fluid']} {r['rpm']:g} rpm: "
                             f"not converged: {r.get('convergence_reason')}\n")
    if a.out:
        buf = io.StringIO(newline="")
        w = csv.DictWriter(buf, fieldnames=study.CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow({k: _cell(v) for k, v in study.csv_row(r).items()})
        replace_files({Path(a.out): buf.getvalue()}, "out")
    if a.plots:
        from .scaling.plots import draw_all

        for p in draw_all(records, a.plots):
            sys.stderr.write(f"expsim: wrote {p}\n")
    if a.json:
        print(json.dumps(_clean(records), default=_json_default))
    elif not a.out:
        w = csv.DictWriter(sys.stdout, fieldnames=study.CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow({k: _cell(v) for k, v in study.csv_row(r).items()})
    return 0 if all(not r.get("error") for r in records) else 3


def _add_scaling_commands(sub) -> None:
    """``expsim optimise`` and ``expsim scale`` (expander_sim/scaling, docs/SCALING.md)."""
    o = sub.add_parser("optimise", help="valve timing (the inlet; on the counter-flow its exhaust too) that "
                       "maximises brake power or efficiency")
    _add_case_args(o, sweep=False)
    _add_exhaust_args(o)
    o.add_argument("--objective", default="power", choices=("power", "efficiency"),
                   help="brake power (default) or brake isentropic efficiency")
    o.add_argument("--max-evaluations", type=int, default=None, help="simulations at most (default 60 for "
                   "an inlet, 200 with the counter-flow's exhaust valve)")
    o.add_argument("--inlet-only", action="store_true", help="counter-flow: keep the exhaust valve at its "
                   "thesis timing (or --exhaust-open/--exhaust-close) and optimise the inlet alone")
    o.add_argument("--flatness", type=float, default=0.0, metavar="DEG",
                   help="also report the objective DEG crank deg either side of the optimum in each angle")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    add_executor_args(o)   # the search is sequential; the runs after it (optimum, --flatness) go here
    o.set_defaults(func=cmd_optimise)
    s = sub.add_parser("scale", help="scale a machine to other sizes by similarity rules and run each")
    _add_case_args(s, sweep=True)
    s.add_argument("--sizes", required=True, help="swept volumes per chamber, e.g. 4.3cc,0.1l,0.2l,0.5l,1l")
    s.add_argument("--rule", default="piston-speed", choices=("piston-speed", "rpm"),
                   help="piston-speed: --rpm lists the base machine's speeds and each size runs at equal "
                   "mean piston speed; rpm: every size at the listed speeds")
    s.add_argument("--objective", default=None, choices=("power", "efficiency"),
                   help="what --optimise maximises (default power)")
    s.add_argument("--friction-rule", default=None, choices=("pnh", "fmep"),
                   help="how friction scales: pnh, the Patton-Nitschke-Heywood rubbing terms at equal mean piston "
                   "speed (default on slider-crank machines), or fmep, the base machine's fmep at every size (the "
                   "Wankel's default and only rule; docs/SCALING.md)")
    s.add_argument("--optimise", action="store_true", help="re-optimise the inlet timing at every point")
    s.add_argument("--max-evaluations", type=int, default=None, help="with --optimise: simulations per point at "
                   "most (default 30)")
    s.add_argument("--out", default=None, help="CSV file of the records")
    s.add_argument("--plots", default=None, metavar="DIR", help="write PNG plots to DIR")
    s.add_argument("--json", action="store_true", help="print one JSON list of records")
    s.add_argument("--write-machine", default=None, metavar="PATH",
                   help="write each scaled machine as a TOML file (PATH.toml for one size, else a folder)")
    s.add_argument("--write-only", action="store_true", help="with --write-machine: write and stop")
    add_executor_args(s)
    add_quiet_arg(s)
    s.set_defaults(func=cmd_scale)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="expsim", description="0-D crank-angle simulator of positive-displacement expanders")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    r = sub.add_parser("run", help="simulate one operating point")
    _add_case_args(r, sweep=False)
    _add_exhaust_args(r)
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--traces", action="store_true", help="add crank-angle traces to the JSON")
    r.set_defaults(func=cmd_run)
    s = sub.add_parser("sweep", help="run a machine over speeds (and pressures, fluids) into a CSV table")
    _add_case_args(s, sweep=True)
    s.add_argument("--out", default=None, help="CSV file (default stdout); an existing one is resumed: "
                   "its finished points are kept and only the missing ones run")
    add_executor_args(s)
    add_quiet_arg(s)
    s.set_defaults(func=cmd_sweep)
    _add_scaling_commands(sub)
    try:
        from . import validate_cli  # validation commands live apart: they read validation_data/
        validate_cli.add_commands(sub)
    except ImportError:
        pass
    return ap


def _empty_value(ap: argparse.ArgumentParser, a: argparse.Namespace) -> tuple[str, object] | None:
    """(flag, value) of an option argparse gave an empty list where one value was due: ``--p=--`` (its
    '--' is taken for the end of the options), which would otherwise pass for "not given" or a list."""
    parsers = [ap] + [p for act in ap._actions if isinstance(act, argparse._SubParsersAction)
                      for name, p in act.choices.items() if name == getattr(a, "command", None)]
    for p in parsers:
        for act in p._actions:
            if act.option_strings and act.nargs is None and getattr(a, act.dest, None) == []:
                return act.option_strings[0], "--"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    # the API's warning of an input that changes nothing is said here once, by flag name (_warn_unused)
    warnings.simplefilter("ignore", UnusedInputWarning)
    ap = build_parser()
    a = ap.parse_args(argv)
    if not getattr(a, "command", None):
        ap.print_help()
        return 0
    empty = _empty_value(ap, a)
    if empty is not None:
        sys.stderr.write(f"expsim: error: {InputError(empty[0].lstrip('-'), empty[1], 'a value')}\n")
        return 2
    if a.command == "run" and not hasattr(a, "traces"):
        a.traces = False
    if getattr(a, "traces", False):
        a.json = True
    try:
        with interruptible():  # a Ctrl-C inside a compiled call outside the cycle kernels' (which have their own)
            return a.func(a)
    except InputError as e:
        sys.stderr.write(f"expsim: error: {e}\n")
        return 2
    except SolverError as e:
        sys.stderr.write(f"expsim: solver error: {e}\n")
        return 3
    except KeyboardInterrupt:
        sys.stderr.write("expsim: interrupted\n")
        return 130


def entry(argv: Sequence[str] | None = None) -> int:
    """The ``expsim`` console script: :func:`main`, then the interpreter's exit without its last collection
    of the object graph Numba builds (its types, targets and loaded kernels): 0.4-0.6 s of every command,
    spent freeing memory the operating system takes back at exit anyway. ``atexit`` handlers still run,
    and objects not in a reference cycle are still finalised as the modules are torn down."""
    code = main(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    gc.freeze()
    return code


if __name__ == "__main__":
    sys.exit(entry())
