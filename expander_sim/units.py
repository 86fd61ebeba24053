"""Parse quantities as people type them (``10bar``, ``150psi``, ``600rpm``, ``180C``, ``4.97cc``) into SI."""
from __future__ import annotations

import math
import re

from .errors import InputError

# factor, offset: SI = value * factor + offset
_UNITS: dict[str, dict[str, tuple[float, float]]] = {
    "pressure": {
        "pa": (1.0, 0.0), "kpa": (1e3, 0.0), "mpa": (1e6, 0.0), "bar": (1e5, 0.0),
        "mbar": (1e2, 0.0), "psi": (6894.757293168361, 0.0), "atm": (101325.0, 0.0),
    },
    "temperature": {
        "k": (1.0, 0.0), "c": (1.0, 273.15), "degc": (1.0, 273.15), "°c": (1.0, 273.15),
        "f": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0), "degf": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    },
    "speed": {
        "rpm": (1.0, 0.0), "rps": (60.0, 0.0), "hz": (60.0, 0.0), "rad/s": (60.0 / (2 * 3.141592653589793), 0.0),
    },
    "volume": {
        "m3": (1.0, 0.0), "cc": (1e-6, 0.0), "cm3": (1e-6, 0.0), "ml": (1e-6, 0.0), "l": (1e-3, 0.0),
        "litre": (1e-3, 0.0), "liter": (1e-3, 0.0), "mm3": (1e-9, 0.0),
    },
    "angle": {"deg": (1.0, 0.0), "": (1.0, 0.0)},
}
# what a bare number means, for quantities where that is unambiguous by convention
_DEFAULT_UNIT = {"speed": "rpm", "angle": "deg"}
# Units are matched without case (10BAR, 150PSI, 10 Hz), except where the case of the prefix is the unit:
# M (mega) against m (milli). These are spelled with the prefix's own case, and written either way they are
# refused rather than guessed: "1mPa" read as 1 MPa, or "0.01Mbar" as 1 Pa, would be a silent wrong answer.
_CASED = ("mpa", "mbar")
# how the allowed units are shown
_SHOWN = {"pa": "Pa", "kpa": "kPa", "mpa": "MPa", "k": "K", "c": "C", "degc": "degC", "°c": "°C", "f": "F",
          "degf": "degF", "hz": "Hz"}

_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\s\d].*?)?\s*$")


def parse_quantity(text: str | float | int, kind: str, field: str) -> float:
    """Return the SI value of ``text`` (pressure [Pa], temperature [K], speed [rpm], volume [m3], angle [deg]).

    Speeds stay in rpm (the unit every table of the thesis uses); a bare number is accepted for speed and
    angle only. Anything else raises :class:`InputError` naming ``field``.
    """
    table = _UNITS[kind]
    shown = ", ".join(_SHOWN.get(u, u) for u in table if u)
    allowed = f"a number with a unit ({shown})"
    if isinstance(text, (int, float)):
        if kind in _DEFAULT_UNIT:
            return float(text)
        raise InputError(field, text, allowed)
    m = _NUM.match(str(text))
    if not m:
        raise InputError(field, text, allowed)
    value = float(m.group(1))
    unit = (m.group(2) or "").strip().lower()
    if unit == "" and kind in _DEFAULT_UNIT:
        unit = _DEFAULT_UNIT[kind]
    if unit not in table:
        raise InputError(field, text, allowed)
    if unit in _CASED and m.group(2).strip()[0] != _SHOWN.get(unit, unit)[0]:
        raise InputError(field, text, f"{allowed}; the prefix's case is the unit: MPa is mega, mbar milli")
    factor, offset = table[unit]
    si = value * factor + offset
    if not math.isfinite(si):  # 1e400bar: a float overflows to inf, which no range check below reads as a typo
        raise InputError(field, text, f"a finite number with a unit ({shown})")
    return si


MAX_RANGE_POINTS = 100_000  # a range beyond this is a typo (a step in the wrong unit), not a study


def parse_range(text: str, kind: str, field: str) -> list[float]:
    """Parse ``100:2000:100`` (start:stop:step, stop included) or ``100,200,300`` into a list (at least one
    value, each finite; at most MAX_RANGE_POINTS)."""
    text = str(text).strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(field, text, "start:stop:step or a comma-separated list")
        a, b, step = (parse_quantity(p, kind, field) for p in parts)
        if not all(math.isfinite(v) for v in (a, b, step)):
            raise InputError(field, text, "finite start, stop and step")
        if step <= 0 or b < a:
            raise InputError(field, text, "start <= stop and step > 0")
        n = int(round((b - a) / step))
        if n + 1 > MAX_RANGE_POINTS:
            raise InputError(field, text, f"at most {MAX_RANGE_POINTS} points (this range has {n + 1})")
        return [a + i * step for i in range(n + 1) if a + i * step <= b + 1e-9 * abs(step)]
    items = text.split(",")
    if not text or any(not p.strip() for p in items):
        raise InputError(field, text, "a value, start:stop:step or a comma-separated list with no empty item")
    if len(items) > MAX_RANGE_POINTS:
        raise InputError(field, text, f"at most {MAX_RANGE_POINTS} points")
    return [parse_quantity(p, kind, field) for p in items]
