"""What the measured tables of ``validation_data/`` may hold: each used column's type and range, the columns
that name one point, and the rules between the cells of a row. Checked when a table is read
(:func:`expander_sim.validation.data.read_csv`), so that a bad cell (a typo, a unit left in a number, a NaN, a
duplicated row) is one line naming the file, the row, the column and what is allowed: not a traceback deep in
a comparison, a NaN in every interval, or a row silently dropped or counted twice.

Units are the thesis's, as the column names say (bar, rpm, N m, K, kg/s, g/s). Columns not listed are kept as
the loader types them (numbers as float where they parse, else text): notes, sources, the thesis's own
percentages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ..errors import InputError
from ..machine import RPM_RANGE as RPM

MACHINES = ("uniflow", "counterflow", "wankel")
INLETS = ("solenoid", "port", "injector")
FLUIDS = ("steam", "nitrogen", "air")
P_BAR = (0.0, 100.0)        # the rig's source-pressure sensor range, Table 3-1 [bar]


def _known_fluid(name: str) -> bool:
    """A fluid as the tables spell it: lower case (their filters compare the text), a name or alias expsim knows."""
    from ..fluids import resolve_name

    if name != name.lower():
        return False
    try:
        resolve_name(name)
    except InputError:
        return False
    return True


@dataclass(frozen=True)
class Col:
    """One column: ``kind`` "enum" (one of ``values``), "machine" (one of the data root's machines, a user's own
    file in geometries/ too), "fluid" (:func:`_known_fluid`), "number" (finite, in [lo, hi], ``lo_open``: lo
    excluded), "int" (an integral number in [lo, hi]) or "text"; ``required``: the cell may not be empty."""

    kind: str
    values: tuple = ()
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    required: bool = False

    def allowed(self, machines: tuple[str, ...] = ()) -> str:
        """What the column takes (``machines``: the data root's, for a "machine" column)."""
        if self.kind == "enum":
            return "one of " + ", ".join(self.values)
        if self.kind == "machine":
            return ("one of " + ", ".join(machines) if machines else
                    "a machine of the data root (its geometries/ holds none: EXPSIM_DATA names the root)")
        if self.kind == "text":
            return "text"
        if self.kind == "fluid":
            return "a fluid expsim knows, in lower case (" + ", ".join(FLUIDS) + ", r245fa, ...)"
        what = "an integer" if self.kind == "int" else "a finite number"
        if math.isfinite(self.lo) and math.isfinite(self.hi):
            what += f" in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]"
        elif math.isfinite(self.lo):
            what += f" {'>' if self.lo_open else '>='} {self.lo:g}"
        return what + ("" if self.required else " (or empty)")


def _id(required: bool = True) -> dict[str, Col]:
    """The columns that name a test series and a speed."""
    return {"machine": Col("machine", required=required),
            "inlet": Col("enum", INLETS, required=required),
            "fluid": Col("fluid", required=required),
            "p_supply_bar": Col("number", lo=P_BAR[0], hi=P_BAR[1], lo_open=True, required=required),
            "rpm": Col("int", lo=RPM[0], hi=RPM[1], required=required)}


def _number(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False, required: bool = False) -> Col:
    return Col("number", lo=lo, hi=hi, lo_open=lo_open, required=required)


Problem = tuple[str, object, str] | None  # (column, value, allowed) of a row's rule, or None


@dataclass(frozen=True)
class Table:
    columns: dict[str, Col]       # every one in the header (its cells may be empty where not required)
    key: tuple[str, ...]          # the columns that name one row: no two rows alike
    rules: tuple[Callable[[dict], Problem], ...] = ()  # each a row's (column, value, allowed) or None
    min_rows: int = 0


def _measured_torque(r: dict) -> Problem:
    t = r.get("torque_measured_Nm")
    if r.get("status") == "measured" and (t is None or t == 0.0):
        # every error is relative to it: (sim - measured) / |measured|
        return "torque_measured_Nm", t, "a non-zero torque [N m] on a measured row (errors are relative to it)"
    return None


def _pressure_range(r: dict) -> Problem:
    lo, hi, p = r.get("p_supply_min_bar"), r.get("p_supply_max_bar"), r.get("p_supply_bar")
    if (lo is None) != (hi is None):
        return ("p_supply_max_bar" if hi is None else "p_supply_min_bar"), None, "both ends of the drift, or neither"
    if lo is not None and not lo <= p:
        return "p_supply_min_bar", lo, f"a drift's low end <= p_supply_bar ({p:g})"
    if hi is not None and not p <= hi:
        return "p_supply_max_bar", hi, f"a drift's high end >= p_supply_bar ({p:g})"
    return None


def _back_pressure(r: dict) -> Problem:
    pb, p = r.get("p_back_bar"), r.get("p_supply_bar")
    if pb is not None and p is not None and not pb < p:
        return "p_back_bar", pb, f"a back pressure below the supply's {p:g} bar"
    return None


def _fixed_wall(r: dict) -> Problem:
    # a fixed wall is imposed at T_wall_K: without it the series would run a solved wall, silently
    if r.get("wall") == "fixed" and r.get("T_wall_K") is None:
        return "T_wall_K", None, "the wall temperature [K] of a series with wall = fixed"
    return None


#: the quantities of other_measurements.csv the code reads as numbers (its other values may be ranges: "8-12"), each
#: with the unit it is read in (never converted) and its physical range there
READ_QUANTITIES = {"friction_torque_mean": ("N m", -20.0, 20.0), "max_power": ("W", 0.0, 1e5)}


def _read_value(r: dict) -> Problem:
    q = READ_QUANTITIES.get(r.get("quantity"))
    if q is None:
        return None
    unit, lo, hi = q
    v = r.get("value")
    if not (isinstance(v, float) and math.isfinite(v)):
        return "value", "empty" if v is None else v, f"a finite number (a {r['quantity']} the code reads)"
    if r.get("unit") != unit:  # a value in another unit would be misread: the code takes it in this one
        return "unit", r.get("unit") or "empty", f"{unit!r} (a {r['quantity']} is read in it, not converted)"
    if not lo <= v <= hi:
        return "value", v, f"[{lo:g}, {hi:g}] {unit} (a {r['quantity']})"
    return None


def _mass_flow_units(r: dict) -> Problem:
    # the kg/s column against the thesis's own printed value and unit: a g/s figure typed into it is in (0, 1] too
    v, orig, unit = r.get("mass_flow_kg_s"), r.get("value_orig"), r.get("unit_orig")
    factor = {"g/s": 1e-3, "kg/s": 1.0}.get(unit)
    try:
        printed = float(orig) * factor if factor is not None and orig is not None else None
    except (TypeError, ValueError):
        return "value_orig", orig, "the number as the thesis prints it"
    if printed is not None and v is not None and not math.isclose(v, printed, rel_tol=1e-3):
        return "mass_flow_kg_s", v, f"the printed value in kg/s ({orig} {unit} = {printed:.6g} kg/s)"
    return None


TABLES: dict[str, Table] = {
    "torque": Table(
        {**_id(), "torque_measured_Nm": _number(), "torque_gt_Nm": _number(), "torque_pv_Nm": _number(),
         "status": Col("enum", ("measured", "withheld"), required=True)},
        key=("machine", "inlet", "fluid", "p_supply_bar", "rpm"), rules=(_measured_torque,), min_rows=1),
    "mass_flow": Table(
        {**_id(), "mass_flow_kg_s": _number(0.0, 1.0, lo_open=True, required=True),
         "flag": Col("enum", ("m", "c"), required=True)},
        key=("machine", "inlet", "fluid", "p_supply_bar", "rpm", "flag"), rules=(_mass_flow_units,)),
    "dryness": Table(
        {**_id(), "x_exhaust": _number(0.0, 1.0, lo_open=True, required=True),
         "mass_flow_g_s": _number(0.0, 1000.0, lo_open=True)},
        key=("machine", "inlet", "fluid", "p_supply_bar", "rpm")),
    "operating_conditions": Table(
        {**{k: c for k, c in _id().items() if k != "rpm"},
         "p_supply_min_bar": _number(*P_BAR, lo_open=True), "p_supply_max_bar": _number(*P_BAR, lo_open=True),
         "T_supply_K": _number(50.0, 1000.0, required=True), "x_supply": _number(0.0, 1.0),
         "p_back_bar": _number(0.0, P_BAR[1], lo_open=True, required=True),
         "T_wall_K": _number(200.0, 600.0), "wall": Col("enum", ("balance", "fixed"), required=True),
         "T_ambient_K": _number(200.0, 350.0)},
        key=("machine", "inlet", "fluid", "p_supply_bar"), rules=(_pressure_range, _back_pressure, _fixed_wall)),
    # the thesis's other figures: only what the code reads is checked (calibrate.motored_friction_Nm, summary.py)
    "other_measurements": Table(
        {"quantity": Col("text", required=True), **_id(required=False),
         "p_supply_bar": _number(*P_BAR),  # 0: a valve's figure at no pressure difference
         "kind": Col("enum", ("calculated", "derived", "measured", "stated"), required=True)},
        key=(), rules=(_read_value,)),
    "known_misses": Table(
        {"quantity": Col("enum", ("torque", "mass_flow", "exhaust_quality"), required=True), **_id(),
         "error_pct": _number()},
        key=("quantity", "machine", "inlet", "fluid", "p_supply_bar", "rpm")),
}


def check_rows(table: str, file: str, rows: list[dict], lines: list[int], header: list[str]) -> None:
    """Raise the InputError of the first bad cell of ``rows`` (typed by the loader; ``lines`` their line
    numbers in ``file``), a missing column of ``header`` or a repeated point; nothing for a table without rules."""
    spec = TABLES.get(table)
    if spec is None:
        return
    missing = [c for c in spec.columns if c not in header]
    if missing:
        raise InputError(f"{file}: header", ",".join(header) or "empty",
                         "the columns " + ",".join(spec.columns) + " among them (lacking " + ", ".join(missing) + ")")
    if len(rows) < spec.min_rows:
        raise InputError(f"{file}", "no rows", f"at least {spec.min_rows} row(s) under its header")
    from ..machine import builtin_machines

    machines = tuple(builtin_machines())  # once per table, not per cell
    seen: dict[tuple, int] = {}
    for r, line in zip(rows, lines):
        for c, col in spec.columns.items():
            if _bad(col, r.get(c), machines):
                raise InputError(f"{file} line {line}: {c}", "empty" if r.get(c) is None else r.get(c),
                                 col.allowed(machines))
        for rule in spec.rules:
            hit = rule(r)
            if hit is not None:
                raise InputError(f"{file} line {line}: {hit[0]}", "empty" if hit[1] is None else hit[1], hit[2])
        k = tuple(r.get(c) for c in spec.key)
        if spec.key and k in seen:
            raise InputError(f"{file} line {line}", ", ".join(f"{c}={v}" for c, v in zip(spec.key, k)),
                             f"one row per point (line {seen[k]} has the same {', '.join(spec.key)})")
        seen[k] = line


def _bad(col: Col, v, machines: tuple[str, ...]) -> bool:
    if v is None:
        return col.required
    if col.kind == "enum":
        return v not in col.values
    if col.kind == "machine":
        return v not in machines
    if col.kind == "text":
        return not isinstance(v, str)
    if col.kind == "fluid":
        return not (isinstance(v, str) and _known_fluid(v))
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return True
    if col.kind == "int" and v != int(v):
        return True
    return v < col.lo or v > col.hi or (col.lo_open and v == col.lo)
