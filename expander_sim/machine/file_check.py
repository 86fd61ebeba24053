"""Whole-file checks of machine and valve files against the declared schema (:mod:`.schema`): sections,
keys, types, ranges, tables, calibration entries and plans, every failure one InputError naming
``<file>: <section>.<key>``, the value and what is allowed."""
from __future__ import annotations

import math
import re

from ..errors import InputError
from ..fluids import resolve_name
from ..parameter import check_range, is_number
from ..losses.friction import FRICTION_PARAMS
from ..losses.leakage import LEAKAGE_PARAMS
from ..losses.leakage import PARAMS_OF as LEAKAGE_PARAMS_OF
from ..losses.wall_balance import WALL_BALANCE_KEYS, WALL_BALANCE_UNITS, outer_surface  # its keys and ranges
from ..losses.wall_params import HEAT_PARAMS, REQUIRES, WALL_PARAMS  # REQUIRES: the heat model names
from .locations import timings_dir
from .schema import (ALL, CALIBRATE_KEYS, CALIBRATION_ENTRY, DELAY_KEYS, Key, NUMBER_TABLE, ONE_OF, REFERENCE_CASE,
                     RPM_RANGE, SECTIONS, TOP, USER_ITEMS, USER_LAWS, VALVE_NEEDS, VALVE_NEEDS_OWN,
                     VALVE_NEEDS_REFERENCED, VALVE_PARAMETERS, VALVE_TOP, _is, _unknown, check_number, check_unit,
                     key_of, known_keys)

RESERVOIRS = ("supply", "exhaust")  # the path ends of a user machine that are not chambers


def _check_value(where: str, spec: Key, v: object, n_chambers: int = 0) -> None:
    """One present value against its Key (``n_chambers``: the chamber indices a ``node`` may name)."""
    if spec.kind == "number":
        check_number(where, spec, v)
        return
    if spec.kind == "node":
        ok = v in RESERVOIRS if isinstance(v, str) else (isinstance(v, int) and not isinstance(v, bool)
                                                         and 0 <= v < n_chambers)
        if not ok:
            raise InputError(where, v, f"a chamber index 0..{n_chambers - 1}, \"supply\" or \"exhaust\"")
        return
    ok = _is(spec.kind, v) and not (spec.choices and v not in spec.choices)
    if ok and spec.kind == "list" and spec.n_min:
        ok = len(v) >= spec.n_min and all(is_number(x) and (x > spec.lo if spec.lo_open else x >= spec.lo)
                                          and x <= spec.hi for x in v)
    if not ok:
        raise InputError(where, v, spec.allowed())


def _check_top(label: str, data: dict, top: dict[str, Key], machine_type: str, what: str) -> None:
    keys = [k for k, spec in top.items() if machine_type in spec.machines]
    _unknown(label, data, keys, what)
    for k in keys:
        spec = top[k]
        if k not in data:
            if spec.required:
                keys = [n for n in known_keys(machine_type, k) if key_of(machine_type, k, n).required]
                raise InputError(f"{label}: {k}", "missing", spec.allowed() + (" with " + ", ".join(keys)
                                                                               if keys else ""))
            continue
        _check_value(f"{label}: {k}", spec, data[k])


def _check_keys(where: str, table: dict, keys: dict[str, Key], what: str, n_chambers: int = 0) -> None:
    """A table of a user machine: no unknown key, every required key present, each value by its Key."""
    _unknown(where, table, keys, what, {k: spec.unit for k, spec in keys.items()})
    for k, spec in keys.items():
        if k in table:
            _check_value(f"{where}.{k}", spec, table[k], n_chambers)
        elif spec.required:
            raise InputError(f"{where}.{k}", "missing", spec.allowed())


# ------------------------------------------------------------------------------------------- machines
_NAME = re.compile(r"[A-Za-z0-9_+][A-Za-z0-9 _.+-]{0,99}")


def check_machine_file(label: str, data: dict) -> None:
    """Check a machine file's data (``label`` its file name) against the schema; InputError on the first
    failure. Valve files are checked by :func:`check_valve_file` when the machine loads them."""
    t = data.get("type")
    if t not in ALL:
        raise InputError(f"{label}: type", t if t is not None else "missing", "one of " + ", ".join(ALL))
    _check_top(label, data, TOP, t, f"a {t} machine file")
    name = data.get("name")
    if name is not None and not _NAME.fullmatch(name):
        # it names files (expsim scale --write-machine <dir>/<name>_x<factor>.toml) and heads one-line reports
        raise InputError(f"{label}: name", name, "letters, digits, spaces and _ . + - (not first: a space, '.' "
                         "or '-'), no path separator")
    inlets = data["inlets"]
    if not (inlets and all(isinstance(s, str) and s for s in inlets)):
        raise InputError(f"{label}: inlets", inlets, "a non-empty list such as [\"solenoid\", \"port\"]")
    if t == "user":
        _check_user(label, data)
        if "reference_case" in data:
            ref = data["reference_case"]
            _check_keys(f"{label}: reference_case", ref, REFERENCE_CASE, "[reference_case]")
            try:
                resolve_name(ref["fluid"])
            except InputError as e:
                raise InputError(f"{label}: reference_case.fluid", e.value, e.allowed) from None
    if not all(isinstance(s, str) and s for s in data.get("valve_files", [])):
        raise InputError(f"{label}: valve_files", data["valve_files"], "a list of valve names such as [\"solenoid\"]")
    cal = data.get("calibration") or {}
    for section in ("geometry", "operation", "valves", "info"):
        _check_section(label, data, section, t, cal)
    _check_losses(label, data)
    _check_wall_balance(label, data)
    _check_tables(label, data, inlets)
    _check_calibration(label, data, t)
    _check_plans(label, data, inlets)


def _check_user(label: str, data: dict) -> None:
    """A user machine's [[chambers]] and [[paths]]: each table's keys (schema USER_ITEMS) and laws
    (USER_LAWS); a path joins two different nodes."""
    n = len(data["chambers"])
    for sec, items in (("chambers", data["chambers"]), ("paths", data["paths"])):
        if not items:
            raise InputError(f"{label}: {sec}", items, f"at least one [[{sec}]] table")
        for i, x in enumerate(items):
            where = f"{label}: {sec}[{i}]"
            if not isinstance(x, dict):
                raise InputError(where, x, f"a [[{sec}]] table")
            _check_keys(where, x, USER_ITEMS[sec], f"a [[{sec}]] table", n)
            for law in USER_LAWS:
                if law in x:
                    _check_law(f"{where}.{law}", x[law], law)
            if sec == "paths" and x["a"] == x["b"]:
                raise InputError(f"{where}.b", x["b"], f"a node other than a = {x['a']!r}")


def _check_law(where: str, d: dict, law: str) -> None:
    laws = USER_LAWS[law]
    t = d.get("type")
    if not (isinstance(t, str) and t in laws):
        raise InputError(f"{where}.type", "missing" if t is None else t, "one of " + ", ".join(laws))
    keys = {"type": Key("string", choices=tuple(laws)), **laws[t]}
    _check_keys(where, d, keys, f"a {t} {law} law")
    alts = [k for k in ONE_OF if k in keys]
    given = [k for k in alts if k in d]
    if alts and len(given) != 1:
        raise InputError(f"{where}.{given[1] if given else alts[0]}", d[given[1]] if given else "missing",
                         f"exactly one of {' or '.join(alts)}")


def _check_section(label: str, data: dict, section: str, t: str, cal: dict) -> None:
    if t not in TOP[section].machines or (section not in data and not TOP[section].required):
        return  # a section of another machine type was refused by _check_top
    sec = data.get(section, {})
    known = known_keys(t, section)
    where = f"{label}: {section}"
    _unknown(where, sec, known, f"[{section}] of a {t} machine",
             {k: key_of(t, section, k).unit for k in known})
    for name in known:
        key = key_of(t, section, name)
        if name in sec:
            _check_value(f"{where}.{name}", key, sec[name])
        elif key.required and name not in cal:
            raise InputError(f"{where}.{name}", "missing", key.allowed() + f" (or a [calibration.{name}] entry)")


def _check_losses(label: str, data: dict) -> None:

    sec = data.get("losses") or {}
    t = data.get("type")
    _unknown(f"{label}: losses", sec, [k for k, key in SECTIONS["losses"].items() if t in key.machines],
             f"[losses] of a {t} machine")
    for name, key in SECTIONS["losses"].items():
        if name != "heat_model" and name in sec:
            _check_value(f"{label}: losses.{name}", key, sec[name])
    hm = sec.get("heat_model")
    if hm is not None and (not isinstance(hm, str) or hm not in REQUIRES):
        raise InputError(f"{label}: losses.heat_model", hm, "one of " + ", ".join(REQUIRES))


def _check_wall_balance(label: str, data: dict) -> None:

    if "wall_balance" not in data:
        return
    _unknown(f"{label}: wall_balance", data["wall_balance"], WALL_BALANCE_KEYS, "[wall_balance]",
             {k: k.rpartition("_")[2] for k in WALL_BALANCE_KEYS})
    for k, v in data["wall_balance"].items():
        if isinstance(v, dict):
            _unknown(f"{label}: wall_balance.{k}", v, NUMBER_TABLE, "a number table")
            check_unit(f"{label}: wall_balance.{k}.unit", v, WALL_BALANCE_UNITS[k])
    try:
        outer_surface(data)
    except InputError as e:  # its own label is generic: name the file
        raise InputError(e.field.replace("machine file", label), e.value, e.allowed) from None


def _check_tables(label: str, data: dict, inlets: list[str]) -> None:

    for k, v in (data.get("timing_tables") or {}).items():
        if k not in inlets and k != "exhaust":
            raise InputError(f"{label}: timing_tables.{k}", v, "entries named by the inlets "
                             + ", ".join(inlets) + " (and exhaust)")
        if not isinstance(v, str) or not (timings_dir() / f"{v}.csv").is_file():
            raise InputError(f"{label}: timing_tables.{k}", v, f"the name of a table in {timings_dir()}")
    for k, v in (data.get("tested_rpm") or {}).items():
        if k not in inlets:
            raise InputError(f"{label}: tested_rpm.{k}", v, "entries named by the inlets " + ", ".join(inlets))
        if not (isinstance(v, list) and v and all(is_number(x) and RPM_RANGE[0] <= x <= RPM_RANGE[1] for x in v)):
            raise InputError(f"{label}: tested_rpm.{k}", v, f"a non-empty list of speeds in [{RPM_RANGE[0]:g}, "
                             f"{RPM_RANGE[1]:g}] rpm")


def loss_parameters(t: str | None = None) -> dict:
    """Calibration name -> the loss model's Parameter (default and physical range); with the machine type ``t``
    only those its models read: its own seals' (a uni-flow has no apex seal), and no friction on a user machine
    (its file describes no rubbing parts). The wall's are every machine's: --heat-model chooses among them."""
    seals = LEAKAGE_PARAMS if t is None else {k: LEAKAGE_PARAMS[k] for k in LEAKAGE_PARAMS_OF[t]}
    friction = FRICTION_PARAMS if t != "user" else {}
    return {**{k: WALL_PARAMS[v] for k, v in HEAT_PARAMS.items()}, **seals, **friction}


def calibration_names(data: dict, t: str) -> list[str]:
    """The names a machine's ``[calibration.*]`` may use: its section numbers, the loss models'
    parameters and its valves' parameters prefixed by the valve name (``solenoid_Cd``)."""
    names = [k for s in ("geometry", "operation", "valves") for k in known_keys(t, s)
             if key_of(t, s, k).kind == "number"]
    names += list(loss_parameters(t))
    valves = list(data.get("valve_files") or []) + ([data["exhaust_valve"]] if data.get("exhaust_valve") else [])
    names += [f"{v}_{p}" for v in dict.fromkeys(valves) for p in VALVE_PARAMETERS]
    return list(dict.fromkeys(names))


def _check_calibration(label: str, data: dict, t: str) -> None:
    cal = data.get("calibration") or {}
    names = calibration_names(data, t)
    _unknown(f"{label}: calibration", cal, names, f"[calibration] of a {t} machine")
    for name, d in cal.items():
        where = f"{label}: calibration.{name}"
        if not isinstance(d, dict):
            raise InputError(where, d, "a table with value, min, max, source")
        _unknown(where, d, CALIBRATION_ENTRY, "a calibration entry")
        for k in ("value", "min", "max"):
            if k not in d:
                raise InputError(f"{where}.{k}", "missing", "a number")
        for s in ("geometry", "operation", "valves"):
            if name in known_keys(t, s):  # a section number moved to calibration: inside its physical range
                key = key_of(t, s, name)
                for k in ("min", "max", "value"):
                    check_number(f"{where}.{k}", key, d[k])
                sec = data.get(s)
                if isinstance(sec, dict) and name in sec:  # both: the calibration's value is the one that runs
                    raise InputError(f"{label}: {s}.{name}", sec[name], f"a number set in one place only "
                                     f"([calibration.{name}] sets it too, and its value is the one a run takes)")
        units = [key_of(t, s, name).unit for s in ("geometry", "operation", "valves") if name in known_keys(t, s)]
        par = loss_parameters(t).get(name)
        if par is not None:  # a loss model's parameter: inside the model's physical range
            for k in ("min", "max", "value"):
                check_range(f"{where}.{k}", d[k], par.min, par.max, unit="" if par.unit == "-" else par.unit)
            units.append(par.unit)
        vpar = _valve_param(name, data, with_exhaust=True)
        if vpar is not None:  # a valve's parameter set by the machine: inside the valve schema's range
            for k in ("min", "max", "value"):
                check_number(f"{where}.{k}", VALVE_PARAMETERS[vpar], d[k])
            units.append(VALVE_PARAMETERS[vpar].unit)
        if units:
            check_unit(f"{where}.unit", d, units[0])


def _check_plans(label: str, data: dict, inlets: list[str]) -> None:
    cal = data.get("calibration") or {}
    for sec in ("calibrate", "calibrated"):
        for inlet, block in (data.get(sec) or {}).items():
            where = f"{label}: {sec}.{inlet}"
            if inlet not in inlets:
                raise InputError(where, "a table", "a block named by one of the inlets " + ", ".join(inlets))
            if not isinstance(block, dict):
                raise InputError(where, block, "a table")
            if sec == "calibrate":
                _check_plan(where, block, data)
                continue
            for k, v in block.items():  # calibrated values: the machine's own calibration entries
                if k == "fit_targets":  # what the torque was fitted on (validation/calibrate.py TARGETS)
                    if v not in ("table", "measured", "combined"):
                        raise InputError(f"{where}.{k}", v, '"table", "measured" or "combined"')
                    continue
                if k not in cal and not _is_valve_param(k, data):
                    raise InputError(f"{where}.{k}", v, "names of [calibration.*] entries: "
                                     + (", ".join(cal) or "none declared"))
                if not is_number(v):
                    raise InputError(f"{where}.{k}", v, "a number")
                e = cal.get(k)
                if isinstance(e, dict) and is_number(e.get("min")) and is_number(e.get("max")):
                    check_range(f"{where}.{k}", v, e["min"], e["max"])  # inside its entry (a valve's: on load)


def _valve_param(name: str, data: dict, with_exhaust: bool = False) -> str | None:
    """The valve parameter ``name`` stands for (``Cd`` for ``solenoid_Cd`` of valves/solenoid.toml), or
    None; ``with_exhaust``: the exhaust valve's too."""
    valves = list(data.get("valve_files") or []) + ([data.get("exhaust_valve")] if with_exhaust else [])
    for v in valves:
        if isinstance(v, str) and name.startswith(f"{v}_") and name[len(v) + 1:] in VALVE_PARAMETERS:
            return name[len(v) + 1:]
    return None


def _is_valve_param(name: str, data: dict) -> bool:
    """A valve file's own parameter (``solenoid_Cd`` from valves/solenoid.toml) may be calibrated too."""
    return _valve_param(name, data) is not None


def _check_plan(where: str, block: dict, data: dict) -> None:
    _unknown(where, block, CALIBRATE_KEYS, "a calibration plan")
    for k in ("parameters", "fit"):
        if not (isinstance(block.get(k), list) and block[k] and all(isinstance(s, str) for s in block[k])):
            raise InputError(f"{where}.{k}", block.get(k, "missing"), "a non-empty list of names")
    for k in ("fit", "torque_fit"):
        if not isinstance(block.get(k, []), list):
            raise InputError(f"{where}.{k}", block[k], "a list of \"<fluid>:<supply bar>\" entries")
        for s in block.get(k, []):
            fluid, _, p = str(s).partition(":")
            if not (fluid and p and _float(p) > 0):
                raise InputError(f"{where}.{k}", s, "entries \"<fluid>:<supply bar>\" such as \"steam:10\"")
    if "mass_flow_weight" in block:
        check_range(f"{where}.mass_flow_weight", block["mass_flow_weight"], 0.0, 1.0)
    cal = data.get("calibration") or {}
    for p in block["parameters"]:
        if p not in cal and not _is_valve_param(p, data):
            raise InputError(f"{where}.parameters", p, "names of [calibration.*] entries: "
                             + (", ".join(cal) or "none declared"))


def _float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        return math.nan
    return v if math.isfinite(v) else math.nan


# ------------------------------------------------------------------------------------------- valves
def check_valve_file(label: str, data: dict) -> None:
    """Check a valve file's data (``label`` e.g. ``valves/solenoid.toml``) against the schema: its keys,
    the [delay] table, its [calibration] entries (inside each parameter's physical range, min <= value <=
    max, the parameters a timed valve needs present) and the optional [calibrated] values (names of its
    own entries, each inside that entry's [min, max])."""
    _check_top(label, data, VALVE_TOP, "user", "a valve file")  # valve keys apply to every machine
    ref = data.get("reference_valve")
    if ref is not None and (not ref or ref == data.get("name") or ref == label.rpartition("/")[2][:-5]):
        raise InputError(f"{label}: reference_valve", ref, "the name of another valve file, such as \"solenoid\"")
    _check_delay(f"{label}: delay", data["delay"])
    cal = data.get("calibration") or {}
    _unknown(f"{label}: calibration", cal, VALVE_PARAMETERS, "[calibration] of a valve",
             {k: spec.unit for k, spec in VALVE_PARAMETERS.items()})
    for name, entry in cal.items():
        check_calibration_entry(f"{label}: calibration.{name}", entry, VALVE_PARAMETERS[name])
        unused = unused_valve_parameter(name, ref)
        if unused:
            raise InputError(f"{label}: calibration.{name}", "a table", unused)
    for name in VALVE_NEEDS + (VALVE_NEEDS_REFERENCED if ref else VALVE_NEEDS_OWN):
        if name not in cal:
            raise InputError(f"{label}: calibration.{name}", "missing", "a table with value, min, max, source"
                             + (" (a valve with a reference_valve takes d_orifice_mm and Cd from it)" if ref else ""))
    for name, v in (data.get("calibrated") or {}).items():
        where = f"{label}: calibrated.{name}"
        if name not in cal:
            raise InputError(where, v, "names of this file's [calibration.*] entries: " + ", ".join(cal))
        check_range(where, v, cal[name]["min"], cal[name]["max"], unit=_unit(VALVE_PARAMETERS[name]))


def unused_valve_parameter(name: str, reference: str | None) -> str | None:
    """Why a valve's parameter ``name`` is read by no model (what is allowed instead), or None: a valve with a
    ``reference_valve`` takes the reference's orifice and Cd, scaled by its flow_ratio; one without has no ratio."""
    if reference and name in VALVE_NEEDS_OWN:
        return (f"none here: this valve takes d_orifice_mm and Cd from its reference valve ({reference}), its own "
                "flow area set by flow_ratio")
    if not reference and name in VALVE_NEEDS_REFERENCED:
        return "none here: flow_ratio scales a reference_valve's area, and this valve has none (d_orifice_mm, Cd)"
    return None


def _check_delay(where: str, d: dict) -> None:
    _unknown(where, d, DELAY_KEYS, "[delay]", {k: spec.unit for k, spec in DELAY_KEYS.items()})
    for k, spec in DELAY_KEYS.items():
        if k in d:
            _check_value(f"{where}.{k}", spec, d[k])
        elif spec.required:
            raise InputError(f"{where}.{k}", "missing", spec.allowed())
    dp, t = d["dp_bar"], d["t_ms"]
    if any(b <= a for a, b in zip(dp, dp[1:])):
        raise InputError(f"{where}.dp_bar", dp, "increasing pressure differences [bar]")
    if len(t) != len(dp):
        raise InputError(f"{where}.t_ms", t, f"{len(dp)} delays [ms], one per dp_bar")


def _unit(spec: Key) -> str:
    return "" if spec.unit == "-" else spec.unit


def check_calibration_entry(where: str, entry: object, spec: Key) -> None:
    """A ``[calibration.<name>]`` table: value, min and max inside the parameter's physical range
    ``spec``, min <= value <= max, a unit (if given) that is the parameter's."""
    if not isinstance(entry, dict):
        raise InputError(where, entry, "a table with value, min, max, source")
    _unknown(where, entry, CALIBRATION_ENTRY, "a calibration entry")
    for k in ("min", "max", "value"):
        if k not in entry:
            raise InputError(f"{where}.{k}", "missing", spec.allowed())
        check_number(f"{where}.{k}", spec, entry[k])
    check_range(f"{where}.max", entry["max"], entry["min"], spec.hi, unit=_unit(spec))
    check_range(f"{where}.value", entry["value"], entry["min"], entry["max"], unit=_unit(spec))
    if "unit" in entry and entry["unit"] != spec.unit:
        raise InputError(f"{where}.unit", entry["unit"], f"{spec.unit!r} (the unit of this parameter)")
