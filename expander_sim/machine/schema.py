"""The declared schema of machine and valve files: per section and key its type, unit, physical range,
whether it is required (or its default) and the machine types it applies to.

One source of truth: the builders read their numbers through :class:`~expander_sim.machine.files.FileNumbers`,
which takes each key's range and default from :data:`SECTIONS`; :func:`check_machine_file` and
:func:`check_valve_file` check a whole file against the same table when it is loaded (built-in and user
files alike), so a bad file fails at once and names ``<file>: <section>.<key>``, the value and what is
allowed. Unknown keys are refused with the list of the known ones (typo protection).

Numbers in a section are a plain number or a table ``{ value = ..., source = "..." }``; any machine
number may instead be a ``[calibration.<key>]`` entry (value, min, max, source), which calibration moves
within its own [min, max] (itself inside the key's physical range).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Iterable

from ..errors import InputError
from ..parameter import check_range, is_number

# shaft speeds a machine may be run at [rpm] (the one rpm range): below 1 rpm a cycle lasts over a minute
# and the valves' time-based dynamics overflow (an API fuzz case at 1e-308 rpm)
RPM_RANGE = (1.0, 30000.0)
PISTON = ("uniflow", "counterflow")
BUILT_IN = ("uniflow", "counterflow", "wankel")
ALL = ("uniflow", "counterflow", "wankel", "user")


@dataclass(frozen=True)
class Key:
    """One key of a file section. ``kind``: number, string, list or table; ``unit`` the unit the key's
    name carries (``-`` dimensionless); a number lies in [lo, hi] ((lo, hi] with ``lo_open``);
    ``default`` None with ``required``: the key must be given (in its section or as a calibration entry)."""

    kind: str
    unit: str = "-"
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    default: float | str | None = None
    required: bool = True
    machines: tuple[str, ...] = ALL
    choices: tuple[str, ...] | None = None
    n_min: int = 0  # a list of numbers: its least length (0: any list)

    def allowed(self) -> str:
        if self.kind == "number":
            rng = f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]"
            return f"a number in {rng}" + ("" if self.unit == "-" else f" {self.unit}")
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind == "list" and self.n_min:
            rng = (f" in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]"
                   if math.isfinite(self.lo) or math.isfinite(self.hi) else "")
            unit = "" if self.unit == "-" else (f" {self.unit}" if rng else f" [{self.unit}]")
            return f"a list of at least {self.n_min} finite numbers{rng}{unit}"
        return {"string": "a string", "list": "a list", "table": "a table",
                "node": "a chamber index (0, 1, ...), \"supply\" or \"exhaust\""}[self.kind]


def _num(unit: str, lo: float, hi: float, lo_open: bool = False, default: float | None = None,
         machines: tuple[str, ...] = ALL) -> Key:
    return Key("number", unit, lo, hi, lo_open, default, default is None, machines)


def _opt(kind: str, machines: tuple[str, ...] = ALL, choices: tuple[str, ...] | None = None) -> Key:
    return Key(kind, required=False, machines=machines, choices=choices)


def _alt(unit: str, lo: float, hi: float) -> Key:
    """A number that is one of alternatives (ONE_OF): not required by itself, no default."""
    return Key("number", unit, lo, hi, lo_open=True, required=False)


def _nums(unit: str, n_min: int) -> Key:
    return Key("list", unit, n_min=n_min)


#: section -> key -> Key, or a tuple of Keys for different machine types (disjoint ``machines``)
SECTIONS: dict[str, dict[str, Key | tuple[Key, ...]]] = {
    "geometry": {
        # slider-crank (uniflow, counterflow)
        "bore_mm": _num("mm", 1, 500, lo_open=True, machines=PISTON),
        "stroke_mm": _num("mm", 1, 500, lo_open=True, machines=PISTON),
        "rod_mm": _num("mm", 1, 2000, lo_open=True, machines=PISTON),
        "clearance_cc": _num("cc", 0, 1e4, lo_open=True, machines=PISTON),
        "displacement_cc": (_num("cc", 0, 1e4, default=0.0, machines=PISTON),  # 0: not stated, not checked
                            _num("cc", 0, 1e4, lo_open=True, machines=("wankel",))),
        "exhaust_port_height_mm": _num("mm", 0, 1e3, lo_open=True, machines=("uniflow",)),
        "exhaust_port_width_mm": _num("mm", 0, 1e3, lo_open=True, machines=("uniflow",)),
        "Cd_exhaust_port": _num("-", 0, 1, lo_open=True, machines=("uniflow", "wankel")),
        # Wankel
        "eccentricity_mm": _num("mm", 0, 100, lo_open=True, machines=("wankel",)),
        "rotor_width_mm": _num("mm", 0, 500, lo_open=True, machines=("wankel",)),
        "V_extra_cc": _num("cc", 0, 1e4, default=0.0, machines=("wankel",)),  # up to the largest displacement
        "inlet_port_angle_to_minor_axis_deg": _num("deg", -80, 80, machines=("wankel",)),
        "inlet_port_length_mm": _num("mm", 0, 100, lo_open=True, machines=("wankel",)),
        "inlet_port_width_mm": _num("mm", 0, 500, lo_open=True, machines=("wankel",)),
        "Cd_inlet_port": _num("-", 0, 1, lo_open=True, machines=("wankel",)),
        "exhaust_port_area_mm2": _num("mm2", 0, 1e4, lo_open=True, machines=("wankel",)),
        "exhaust_open_rotor_deg_after_tdc": _num("rotor deg", 0, 180, machines=("wankel",)),
        "exhaust_close_rotor_deg_after_tdc": _num("rotor deg", 0, 180, machines=("wankel",)),
        "exhaust_ramp_rotor_deg": _num("rotor deg", 0, 60, machines=("wankel",)),
        "rotor_flank_measured_mm": _num("mm", 0, 500, default=0.0, machines=("wankel",)),  # information only
        "port_feed_d_mm": _num("mm", 0, 100, default=0.0, machines=("wankel",)),  # 0: no supply fitting
        "port_feed_Cd": _num("-", 0, 1, lo_open=True, default=0.65, machines=("wankel",)),
        # the supply bore in series with each solenoid valve of the solenoid configuration; 0: port_feed_d_mm's
        "solenoid_feed_d_mm": _num("mm", 0, 100, default=0.0, machines=("wankel",)),
        # the solenoid command's start before the chamber's TDC, the pulse keeping its tabulated length
        "solenoid_start_before_tdc_deg": _num("deg", -180, 180, default=0.0, machines=("wankel",)),
    },
    "operation": {
        "cycle_deg": _num("shaft deg", 360, 720, default=720.0, machines=("counterflow",)),
        "exhaust_timing": Key("string", default="after_tdc", required=False, machines=("counterflow",),
                              choices=("after_tdc", "about_exhaust_tdc")),
    },
    "valves": {"exhaust_dp_fraction": _num("-", 0, 1, machines=("counterflow",))},
    "losses": {"heat_model": _opt("string"),  # its choices: losses.wall_params.REQUIRES (checked on load)
               # the rotor flank's share of a chamber's wall: the housing's wall node ("wall"), or none ("adiabatic":
               # the rotor soaks at the fluid's temperature, no path to the room but the bearing)
               "rotor_flank": Key("string", default="wall", required=False, machines=("wankel",),
                                  choices=("wall", "adiabatic"))},
    # wall_balance: the keys are losses.wall_balance.WALL_BALANCE_KEYS, their ranges its outer_surface
    "info": {"bore_mm": _num("mm", 0, 1e4, lo_open=True, default=0.0, machines=("user",)),
             "stroke_mm": _num("mm", 0, 1e4, lo_open=True, default=0.0, machines=("user",))},
}

#: top-level keys of a machine file (sections checked key by key are in SECTIONS or below)
TOP: dict[str, Key] = {
    "name": _opt("string"), "type": Key("string", choices=ALL), "description": _opt("string"),
    "inlets": Key("list"), "valve_files": _opt("list"), "tested_rpm": _opt("table"),
    "timing_tables": Key("table", machines=BUILT_IN), "geometry": Key("table", machines=BUILT_IN),
    "operation": _opt("table", ("counterflow",)), "valves": Key("table", machines=("counterflow",)),
    "exhaust_valve": _opt("string", ("counterflow",)), "losses": _opt("table"), "wall_balance": _opt("table"),
    "calibration": _opt("table"), "calibrate": _opt("table"), "calibrated": _opt("table"),
    "cycle_deg": Key("number", "shaft deg", 0.0, 7200.0, lo_open=True, machines=("user",)),
    "chambers": Key("list", machines=("user",)),
    "paths": Key("list", machines=("user",)), "info": _opt("table", ("user",)),
    "reference_case": _opt("table", ("user",)),
    # provenance of a machine written by `expsim scale --write-machine` (base machine, lambda, rules)
    "scaling": _opt("table"),
}

#: keys of each table of a user machine's [[chambers]] and [[paths]] arrays; ``volume``, ``wall`` and
#: ``area`` are law tables (USER_LAWS)
USER_ITEMS: dict[str, dict[str, Key]] = {
    "chambers": {"name": _opt("string"), "volume": Key("table"), "wall": Key("table")},
    "paths": {"name": _opt("string"), "a": Key("node"), "b": Key("node"),
              "Cd": _num("-", 0, 1, lo_open=True, default=1.0),  # multiplies the geometric area
              "area": Key("table")},
}
_OPEN_CLOSE = {"open_deg": _num("deg", -1e4, 1e4), "close_deg": _num("deg", -1e4, 1e4)}
_A_MAX = {"diameter_mm": _alt("mm", 0, 1e4), "A_max_mm2": _alt("mm2", 0, 1e8)}
#: law table -> its ``type`` -> its keys (besides ``type``); builders/user.py reads them through these
USER_LAWS: dict[str, dict[str, dict[str, Key]]] = {
    "volume": {
        "cosine": {"V_dead_cc": _num("cc", 0, 1e6, lo_open=True), "V_disp_cc": _num("cc", 0, 1e6, lo_open=True),
                   "phase_deg": _num("deg", -1e4, 1e4, default=0.0)},
        "table": {"theta_deg": _nums("deg", 4), "V_cc": _nums("cc", 4)},  # a periodic cubic spline
    },
    "wall": {"cylinder": {"bore_mm": _num("mm", 0, 1e4, lo_open=True)},
             "constant": {"area_mm2": _num("mm2", 0, 1e10, lo_open=True)}},
    "area": {
        "cosine_window": {**_OPEN_CLOSE, "k": _num("-", 0, 1e3, lo_open=True), **_A_MAX,
                          "phase": Key("string", default="relative", required=False,
                                       choices=("relative", "absolute"))},
        "trapezoid": {**_OPEN_CLOSE, "ramp_deg": _num("deg", 0, 360, lo_open=True), **_A_MAX},
        "constant": dict(_A_MAX),
        "table": {"theta_deg": _nums("deg", 2), "A_mm2": _nums("mm2", 2)},  # periodic, linear
    },
}
#: keys of which a law must have exactly one (the peak area as a diameter or as an area)
ONE_OF = ("diameter_mm", "A_max_mm2")

#: keys of a valve file (valves/<name>.toml); its [calibration] entries are named by VALVE_PARAMETERS and
#: its optional [calibrated] table (name = number, written by a joint fit) names those entries
VALVE_TOP: dict[str, Key] = {
    "name": _opt("string"), "kind": Key("string", choices=("timed",)), "description": _opt("string"),
    "reference_valve": _opt("string"), "shape": Key("string", default="cosine", required=False,
                                                    choices=("cosine", "linear")),
    # a valve's rating: from cryogenic to hot-steam service
    "rated_temperature_C": Key("number", "C", -200.0, 600.0, required=False),
    "seat_Cd": Key("number", "-", 0.0, 1.0, lo_open=True, default=0.6, required=False),
    "delay": Key("table"), "calibration": _opt("table"), "calibrated": _opt("table"),
}
#: [delay]: the opening delay [ms] at each pressure difference [bar] (dp increasing, equal lengths)
DELAY_KEYS = {"dp_bar": Key("list", "bar", 0.0, 1000.0, n_min=1),
              "t_ms": Key("list", "ms", 0.0, 100.0, lo_open=True, n_min=1), "source": _opt("string")}
#: a valve's calibration parameters and their physical ranges: a valve file's [calibration.<name>]
#: value, min and max, and a machine's [calibration.<valve>_<name>], lie inside them
VALVE_PARAMETERS: dict[str, Key] = {
    "d_orifice_mm": _num("mm", 0, 50, lo_open=True),         # from a needle to a DN50 valve
    "Cd": _num("-", 0, 1, lo_open=True),
    "t_stroke_open_ms": _num("ms", 0, 100, lo_open=True),     # armature travel
    "t_stroke_close_ms": _num("ms", 0, 100, lo_open=True),
    "k_close_delay": _num("-", 0, 20, lo_open=True),          # closing delay / opening delay
    "tau_coil_ms": _num("ms", 0, 500),                        # coil L/R (0: saturated coil)
    "hot_seat_gap_um": _num("um", 0, 500),                    # equivalent gap of a hot, weeping seat
    "hot_close_per_100K": _num("1/(100 K)", 0, 20),           # drop-out delay's growth above the rating
    "flow_ratio": _num("-", 0, 10, lo_open=True),             # effective area / the reference valve's
}
#: the parameters a timed valve needs from its own file (with a reference_valve the orifice and its Cd
#: are the reference's, scaled by flow_ratio)
VALVE_NEEDS = ("t_stroke_open_ms", "t_stroke_close_ms", "k_close_delay")
VALVE_NEEDS_OWN = ("d_orifice_mm", "Cd")
VALVE_NEEDS_REFERENCED = ("flow_ratio",)
CALIBRATION_ENTRY = ("value", "min", "max", "unit", "source")
NUMBER_TABLE = ("value", "source", "unit")
CALIBRATE_KEYS = ("parameters", "fit", "torque_fit", "mass_flow_weight")


def key_of(machine_type: str, section: str, key: str) -> Key:
    """The declared Key of ``[section].key`` for this machine type (KeyError if none)."""
    k = SECTIONS[section][key]
    for cand in (k if isinstance(k, tuple) else (k,)):
        if machine_type in cand.machines:
            return cand
    raise KeyError(f"{section}.{key} does not apply to a {machine_type} machine")


def known_keys(machine_type: str, section: str) -> list[str]:
    out = []
    for name in SECTIONS.get(section, {}):
        try:
            key_of(machine_type, section, name)
        except KeyError:
            continue
        out.append(name)
    return out


def check_number(where: str, key: Key, v: object) -> float:
    """A section number (plain or ``{value, source}``) against its Key."""
    if isinstance(v, dict):
        _unknown(where, v, NUMBER_TABLE, "a number table")
        if "value" not in v:
            raise InputError(f"{where}.value", "missing", key.allowed())
        check_unit(f"{where}.unit", v, key.unit)
        v = v["value"]
    return check_range(where, v, key.lo, key.hi, unit="" if key.unit == "-" else key.unit, lo_open=key.lo_open)


def check_unit(where: str, table: dict, unit: str) -> None:
    """A table's optional ``unit`` against the unit its key is read in (``-``: dimensionless): a value is never
    converted, so another unit would be misread."""
    if "unit" in table and table["unit"] != unit:
        raise InputError(where, table["unit"], f"{unit!r}, the unit the value is read in (no conversion: give the "
                         "value in it, or leave the unit out)")


#: [reference_case] of a user machine: the operating point its source ran (information, e.g. for benches/)
REFERENCE_CASE: dict[str, Key] = {
    "fluid": Key("string"), "p_supply_Pa": _num("Pa", 0, 1e9, lo_open=True),
    "p_exhaust_Pa": _num("Pa", 0, 1e9, lo_open=True), "T_supply_K": Key("number", "K", 0, 5000, lo_open=True,
                                                                        required=False),
    "rpm": _num("rpm", *RPM_RANGE), "source": _opt("string"),
}


# ------------------------------------------------------------------------------------------- messages
_UNITS = ("mm", "cc", "m", "m2", "mm2", "m3", "mm3", "rad", "deg", "ms", "um", "C", "K", "bar", "Pa", "Nm", "W")


def _stem(name: str) -> str:
    """``bore_mm`` -> ``bore``: the key without its unit suffix (for the did-you-mean hint)."""
    head, _, tail = name.rpartition("_")
    return head if head and tail in _UNITS else name


def _unknown(where: str, table: dict, known: Iterable[str], what: str, hints: dict[str, str] | None = None) -> None:
    """Refuse the first key of ``table`` not in ``known``, listing the known ones (and the likely one)."""
    known = list(known)
    for k, v in table.items():
        if k in known:
            continue
        close = [c for c in known if _stem(c) == _stem(k) or _stem(c) == k]
        close += [c for c in difflib.get_close_matches(k, known, n=2, cutoff=0.75) if c not in close]
        hint = ""
        if close:
            unit = (hints or {}).get(close[0])
            hint = f" (did you mean {close[0]}" + (f", in {unit}" if unit and unit != "-" else "") + "?)"
        field = f"{where}.{k}" if ": " in where else f"{where}: {k}"
        raise InputError(field, v if not isinstance(v, dict) else "a table", f"a key of {what}{hint}: "
                         + (", ".join(known) or "none"))


def _is(kind: str, v: object) -> bool:
    return {"string": isinstance(v, str), "list": isinstance(v, list), "table": isinstance(v, dict),
            "number": is_number(v), "node": isinstance(v, (int, str))}[kind]
