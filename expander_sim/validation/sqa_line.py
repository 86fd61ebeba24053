"""The exhaust line between the expander and the steam quality analyser (SQA): what the SQA reads.

The SQA measures the enthalpy h1 of the steam that reaches it (thesis App. D.6, Tables 2-5); between the
expander's exhaust and the SQA the steam passes a pipe and fittings (and, in the uni-flow tests, a plenum
chamber, D.6.1) that lose heat to the room. Lumped line at the saturation temperature of the exhaust
pressure (the wet steam it carries), steady:

    Q_line = UA (T_sat(p_exhaust) - T_ambient)   [W]
    h1     = h_exhaust - Q_line / mdot            [J/kg]
    x_SQA  = (h1 - h_f) / (h_g - h_f) = x_exhaust - UA * k,   k = (T_sat - T_ambient) / (mdot (h_g - h_f))

with h_exhaust the model's mass-averaged exhaust enthalpy and mdot the flow through the line: at an SQA point the
rig's own, weighed in the condenser during that run (dryness.csv ``mass_flow_g_s``, :func:`rig_flow`), so that the
dryness compares the machine's exhaust state and the line's loss per kilogram is the rig's (the model's own flow,
scored on its own as the mass flow, would otherwise enter the dryness twice: a flow 52 % low doubles the line's
loss per kilogram); elsewhere the model's mass flow. The line's UA is the
rig's, one value for every SQA point (validation_data/sqa_line.toml); since x_SQA is linear in UA, the
joint calibration profiles it out in closed form (:func:`profile_ua`; variable projection, Golub &
Pereyra 1973, SIAM J. Numer. Anal. 10, 413-432, doi:10.1137/0710036) instead of iterating on it.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..errors import InputError
from ..parameter import check_range
from .data import data_dir, load_dryness, read_toml_file

FILE = "sqa_line.toml"


@lru_cache(maxsize=None)
def _file(path: str) -> dict:
    """The line's file, checked: its UA's range inside (0, 10] W/K, its start value and its calibrated one inside
    that range (a missing table, a text or a typo'd key is one line naming it, not a silent fallback)."""
    d = read_toml_file(path, FILE)
    for sec in d:
        if sec not in ("calibration", "calibrated"):
            raise InputError(f"{FILE}: {sec}", "an unknown key", "calibration, calibrated")
    c = (d.get("calibration") or {}).get("UA_W_K")
    if not isinstance(c, dict):
        raise InputError(f"{FILE}: calibration.UA_W_K", "missing", "a table with value, min, max and source")
    lo = check_range(f"{FILE}: calibration.UA_W_K.min", c.get("min"), 0.0, 10.0, lo_open=True, unit="W/K")
    hi = check_range(f"{FILE}: calibration.UA_W_K.max", c.get("max"), 0.0, 10.0, lo_open=True, unit="W/K")
    if lo > hi:
        raise InputError(f"{FILE}: calibration.UA_W_K.min", lo, f"a range's low end <= its max ({hi:g} W/K)")
    check_range(f"{FILE}: calibration.UA_W_K.value", c.get("value"), lo, hi, unit="W/K")
    cal = d.get("calibrated") or {}
    for key in cal:
        if key != "UA_W_K":
            raise InputError(f"{FILE}: calibrated.{key}", "an unknown key", "UA_W_K")
    if "UA_W_K" in cal:
        check_range(f"{FILE}: calibrated.UA_W_K", cal["UA_W_K"], lo, hi, unit="W/K")
    return d


def path() -> Path:
    return data_dir() / FILE


def bounds() -> tuple[float, float]:
    """The UA's physical range [W/K] (its ``[calibration.UA_W_K]``)."""
    c = _file(str(path()))["calibration"]["UA_W_K"]
    return float(c["min"]), float(c["max"])


def calibrated_ua() -> float:
    """The line's UA [W/K] as the joint calibration wrote it (or the file's starting value)."""
    d = _file(str(path()))
    return float((d.get("calibrated") or {}).get("UA_W_K", d["calibration"]["UA_W_K"]["value"]))


def dx_per_ua(mdot: float, T_sat: float, h_fg: float, T_ambient: float) -> float | None:
    """k [1/(W/K)]: how much the SQA's dryness falls per W/K of line UA (None: no through-flow)."""
    if not (mdot > 0.0) or not (h_fg > 0.0):
        return None
    return (T_sat - T_ambient) / (mdot * h_fg)


def _point(r: dict) -> tuple:
    """The operating point of a row (the SQA points are steam at 10 bar where dryness.csv leaves them blank)."""
    return r["machine"], r["inlet"], r.get("fluid") or "steam", float(r.get("p_supply_bar") or 10), int(r["rpm"])


@lru_cache(maxsize=None)
def _rig_flows() -> dict:
    return {_point(r): 1e-3 * float(r["mass_flow_g_s"]) for r in load_dryness() if r.get("mass_flow_g_s") is not None}


def rig_flow(row: dict) -> float | None:
    """The steam mass flow [kg/s] the rig weighed through the exhaust line during the SQA run at ``row``'s
    operating point (machine, inlet, fluid, supply pressure, speed); None where no SQA point was taken."""
    return _rig_flows().get(_point(row))


def profile_ua(x_machine: list[float], k: list[float], measured: list[float], weight: list[float],
               lo: float, hi: float) -> float:
    """The UA minimising sum (w (x - UA k - meas))^2 over the SQA points, clipped to [lo, hi] (the sum is
    a parabola in UA, so the clipped minimiser is the bounded one)."""
    num = sum(w * w * kk * (x - m) for x, kk, m, w in zip(x_machine, k, measured, weight))
    den = sum(w * w * kk * kk for kk, w in zip(k, weight))
    if den <= 0.0:
        return calibrated_ua()
    return min(hi, max(lo, num / den))


def reset_cache() -> None:
    """Read the file again (after the joint calibration wrote it)."""
    _file.cache_clear()
    _rig_flows.cache_clear()
