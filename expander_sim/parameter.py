"""One parameter type and one range check for every model constant, calibration parameter and input.

A :class:`Parameter` carries its value, physical range, unit and source; :func:`check_range` is the one
place a number is checked against a range, and it raises :class:`~expander_sim.errors.InputError` naming
the field as the user typed it (a flag, or ``file: section.key``).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace

from .errors import InputError


def is_number(v: object) -> bool:
    """A finite real number (int, float, or a numpy scalar of either) that is not a bool."""
    t = type(v)
    try:
        if t is float or t is int:  # the common case first: an ABC isinstance costs ten times more
            return math.isfinite(v)
        return isinstance(v, numbers.Real) and t is not bool and t.__name__ != "bool_" and math.isfinite(v)
    except OverflowError:  # an int beyond a float's range (10**400): no float holds it
        return False


def _fmt(v: float) -> str:
    return f"{v:g}"


def check_range(field: str, value: object, lo: float = -math.inf, hi: float = math.inf, unit: str = "",
                lo_open: bool = False, allow_zero: bool = False) -> float:
    """``value`` as a float if it is a finite number in [lo, hi] (or (lo, hi] with ``lo_open``; 0 also
    accepted with ``allow_zero``), else InputError(field, value, the allowed range with its unit)."""
    ok = is_number(value)
    if ok:
        v = float(value)
        inside = (v > lo if lo_open else v >= lo) and v <= hi
        ok = inside or (allow_zero and v == 0.0)
    if not ok:
        allowed = f"{'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}]" + (f" {unit}" if unit else "")
        if allow_zero:
            allowed += " or 0"
        if not is_number(value):
            allowed = "a finite number in " + allowed
        raise InputError(field, value, allowed)
    return float(value)


@dataclass(frozen=True)
class Parameter:
    """A model number: ``value`` (None: derived elsewhere, e.g. a default computed from others), its
    physical range [``min``, ``max``] in ``unit``, and where it comes from (``source``)."""

    value: float | None
    min: float
    max: float
    unit: str = "-"
    source: str = ""

    @property
    def range(self) -> tuple[float, float]:
        return (self.min, self.max)

    def check(self, field: str, value: object, allow_zero: bool = False) -> float:
        """``value`` checked against this parameter's range (InputError naming ``field``)."""
        return check_range(field, value, self.min, self.max, "" if self.unit == "-" else self.unit,
                           allow_zero=allow_zero)

    def with_value(self, value: float, field: str = "value") -> "Parameter":
        return replace(self, value=self.check(field, value))


def resolve(table: dict[str, Parameter], overrides: dict | None, prefix: str) -> dict[str, float | None]:
    """Values of ``table`` with ``overrides`` applied, each override checked against its range; an unknown
    name is an InputError listing the known ones. ``prefix`` names the model in messages."""
    out = {k: p.value for k, p in table.items()}
    for k, v in (overrides or {}).items():
        if k not in table:
            raise InputError(f"{prefix} parameter", k, "one of " + ", ".join(table))
        out[k] = table[k].check(f"{prefix}.{k}", v)
    return out
