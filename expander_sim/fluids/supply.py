"""Supply and exhaust states of a run: what a user means by a fluid, a pressure and optionally T or superheat.

Defaults (issue 13): a condensable fluid (:func:`expander_sim.fluids.condensable`: water, ORC fluids,
CO2) below its critical pressure starts as dry saturated vapour, or ``superheat`` K above saturation; a
gas-like fluid (nitrogen, air, ...) or a supercritical state starts at T_GAS_DEFAULT_K. Every refusal is an
:class:`~expander_sim.errors.InputError` naming the user's flag (``p``, ``p-exhaust``, ``T``,
``superheat``, ``fluid``) with the allowed range in bar and K/C.
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from . import condensable, get_fluid
from .constants import constants
from .fluid import Fluid

T_GAS_DEFAULT_K = 303.15        # nitrogen bottles at about 303 K (thesis App. Table 15, note 1)
P_EXHAUST_STEAM_PA = 1.2e5      # back pressure at the SQA/condenser, 1.1 to 2.2 bar (App. Tables 2 and 4)
P_EXHAUST_GAS_PA = 1.01325e5    # gas tests vented to atmosphere


@dataclass(frozen=True)
class SupplyState:
    """Supply state: p [Pa], T [K], h [J/kg], s [J/kg/K], rho [kg/m3], u [J/kg], phase (e.g. "saturated
    vapour", "superheated vapour, 10 K above saturation", "gas", "supercritical")."""

    p: float
    T: float
    h: float
    s: float
    rho: float
    u: float
    phase: str

    def as_dict(self) -> dict:
        return asdict(self)


# size of one degree [K] of each unit a temperature difference may be typed in
_DELTA_UNITS = {"k": 1.0, "c": 1.0, "degc": 1.0, "°c": 1.0, "f": 5.0 / 9.0, "degf": 5.0 / 9.0}
_NUM_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\s\d].*?)?\s*$")


def parse_temperature_difference(text: str, field: str) -> float:
    """A temperature difference as typed (``10K``, ``10C``, ``18F``) in K; InputError naming ``field``.
    (units.parse_quantity treats C and F as absolute temperatures, with their offsets.)"""
    m = _NUM_UNIT.match(str(text))
    unit = (m.group(2) or "").strip().lower() if m else ""
    if not m or unit not in _DELTA_UNITS:
        raise InputError(field, text, "a temperature difference with a unit, e.g. 10K (K, C or F)")
    return float(m.group(1)) * _DELTA_UNITS[unit]


def _resolve(fluid: str | Fluid) -> tuple[Fluid, str]:
    """The Fluid and the name to show the user (as typed, with the CoolProp name if that differs)."""
    fl = fluid if isinstance(fluid, Fluid) else get_fluid(fluid)
    typed = fl.name if isinstance(fluid, Fluid) else str(fluid).strip()
    label = fl.name if typed.lower() == fl.name.lower() else f"{typed} ({fl.name})"
    return fl, label


def _bar(p: float) -> str:
    return f"{p / 1e5:.6g}bar"


def _K(T: float) -> str:
    return f"{T:.5g} K ({T - 273.15:.4g} C)"


def pressure_range(fluid: str | Fluid, field: str) -> tuple[float, float]:
    """Allowed pressures [Pa] for ``field`` ``p`` (supply) or ``p-exhaust``: the range the fluid's table
    is built for (the chambers need the table's margins of 0.8 p_min and 1.1 p_max beyond the supply and
    exhaust for expansion overshoot and recompression)."""
    fl, _ = _resolve(fluid)
    lo = fl.limits["p_lo"] if field == "p-exhaust" else fl.ranges["p_min"]
    return float(lo), float(fl.ranges["p_max"])


def check_pressure(fluid: str | Fluid, p: float, field: str) -> float:
    """``p`` [Pa] if it is a finite pressure inside the fluid's table for ``field`` (``p`` or
    ``p-exhaust``); else an InputError in bar naming the triple or critical point that limits the table."""
    fl, label = _resolve(fluid)
    lo, hi = pressure_range(fl, field)
    try:
        pv = float(p)
    except (TypeError, ValueError):
        raise InputError(field, p, "a pressure, e.g. 10bar") from None
    if math.isfinite(pv) and lo * (1 - 1e-12) <= pv <= hi * (1 + 1e-12):
        return pv
    c = constants(fl.name)
    allowed = f"{lo / 1e5:.4g} to {hi / 1e5:.4g} bar for {label} (the range of its property table)"
    if math.isfinite(pv) and 0 < pv <= c.p_triple:
        allowed += (f": {label} cannot exist as a fluid below its triple point {c.p_triple / 1e5:.3g} bar "
                    f"(it turns to solid)")
    elif math.isfinite(pv) and pv > hi and condensable(fl.name):
        if hi >= 0.9 * c.p_crit:
            allowed += (f": the table stops below the critical point {c.p_crit / 1e5:.4g} bar, where a saturated "
                        f"supply is no longer defined")
        else:  # a range chosen for the machines at hand, well below the critical point (water: 40 of 220.6 bar)
            allowed += (f": expsim builds {label}'s table up to {hi / 1e5:.4g} bar (its critical point is "
                        f"{c.p_crit / 1e5:.4g} bar)")
    raise InputError(field, _bar(pv) if math.isfinite(pv) else p, allowed)


def default_exhaust_pressure(fluid: str | Fluid) -> float:
    """Default exhaust pressure [Pa]: water P_EXHAUST_STEAM_PA, other fluids P_EXHAUST_GAS_PA (vented to
    atmosphere); a fluid whose table cannot reach 1 atm (CO2: triple point 5.18 bar) exhausts at the lowest
    pressure of its table, p_min."""
    fl, _ = _resolve(fluid)
    if fl.name == "Water":
        return P_EXHAUST_STEAM_PA
    lo, _ = pressure_range(fl, "p-exhaust")
    return P_EXHAUST_GAS_PA if P_EXHAUST_GAS_PA >= lo else float(fl.ranges["p_min"])


def exhaust_pressure(fluid: str | Fluid, p_exhaust: float | None = None) -> float:
    """The user's exhaust pressure checked (field ``p-exhaust``), or the fluid's default."""
    if p_exhaust is None:
        return default_exhaust_pressure(fluid)
    return check_pressure(fluid, p_exhaust, "p-exhaust")


def _state(fl: Fluid, p: float, T: float, phase: str) -> SupplyState:
    st = fl.state_pT(p, T)
    return SupplyState(p=p, T=T, h=float(st["h"]), s=float(st["s"]), rho=float(st["rho"]), u=float(st["u"]),
                       phase=phase)


def _finite(field: str, v, unit: str) -> float:
    try:
        fv = float(v)
    except (TypeError, ValueError):
        fv = float("nan")
    if not math.isfinite(fv):
        raise InputError(field, v, f"a finite {'temperature' if field == 'T' else 'temperature difference'} "
                         f"in {unit}")
    return fv


def supply_state(fluid: str | Fluid, p: float, T: float | None = None,
                 superheat: float | None = None) -> SupplyState:
    """Supply state at pressure ``p`` [Pa] and temperature ``T`` [K], or ``superheat`` [K] above
    saturation, or the default of the fluid (see the module docstring). InputError names ``p``, ``T`` or
    ``superheat`` with the allowed range."""
    fl, label = _resolve(fluid)
    p = check_pressure(fl, p, "p")
    if T is not None and superheat is not None:
        raise InputError("superheat", superheat, "either --T or --superheat, not both")
    c = constants(fl.name)
    T_max = float(fl.limits["T_max"])
    at = f"at {p / 1e5:.4g} bar"
    if condensable(fl.name) and p < c.p_crit and p <= fl.table.p_dome:
        T_sat = float(np.asarray(fl.T_sat(p)))
        if T is None:
            dT = 0.0 if superheat is None else _finite("superheat", superheat, "K")
            if not 0.0 <= dT <= T_max - T_sat:
                raise InputError("superheat", f"{dT:g}K", f"0 to {T_max - T_sat:.4g} K above the saturation "
                                 f"temperature {_K(T_sat)} of {label} {at} (its table ends at {T_max:g} K)")
            T = T_sat + dT
        else:
            T = _finite("T", T, "K")
            if not T_sat - 1e-6 <= T <= T_max:
                raise InputError("T", f"{T:g}K", f"{_K(T_sat)} (saturated {label} {at}) to {_K(T_max)} "
                                 f"(its table's limit); omit --T for saturated vapour")
        if T - T_sat <= 1e-6:
            st = fl.state_px(p, 1.0)  # dry saturated vapour (the boiler's delivery, thesis 3.3.3)
            return SupplyState(p=p, T=T_sat, h=float(st["h"]), s=float(st["s"]), rho=float(st["rho"]),
                               u=float(st["u"]), phase="saturated vapour")
        return _state(fl, p, T, f"superheated vapour, {T - T_sat:.4g} K above saturation")
    # gas-like fluid, or above the critical pressure: no saturated supply to default to
    if superheat is not None:
        raise InputError("superheat", superheat, f"only for a condensable fluid below its critical pressure; "
                         f"{label} {at} is a gas (critical point {_K(c.T_crit)}, {c.p_crit / 1e5:.4g} bar): "
                         f"give --T instead")
    T = T_GAS_DEFAULT_K if T is None else _finite("T", T, "K")
    T_lo = fl.T_single_phase_min(p)
    if not T_lo * (1 - 1e-9) <= T <= T_max:
        raise InputError("T", f"{T:g}K", f"{_K(T_lo)} to {_K(T_max)} for {label} {at} (its property table: "
                         f"vapour or gas only)")
    phase = "supercritical" if p >= c.p_crit and T >= c.T_crit else "gas"
    return _state(fl, p, T, phase)


def isentropic_exhaust_enthalpy(fluid: str | Fluid, sup: SupplyState, p_exhaust: float) -> float:
    """Enthalpy [J/kg] at the end of the isentropic expansion from the supply state ``sup`` to
    ``p_exhaust`` [Pa] (the reference of the isentropic work and efficiency). An InputError names
    ``p-exhaust`` when that end lies outside the fluid's table: a blend tabulated as vapour only (R404A,
    R407C, ...) whose isentrope from the supply enters the two-phase region, with the lowest exhaust
    pressure whose end stays inside."""
    fl, _ = _resolve(fluid)
    try:
        return float(np.asarray(fl.h_ps(p_exhaust, sup.s)))
    except InputError:
        pass
    # the table's lowest entropy rises as the pressure falls (the dew or liquid line): the lowest exhaust
    # pressure whose isentropic end is inside it, by bisection in ln p up to the supply (inside by
    # construction)
    lo, hi = math.log(p_exhaust), math.log(sup.p)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        s_min, s_max = fl.s_range(math.exp(mid))
        lo, hi = (lo, mid) if s_min <= sup.s <= s_max else (mid, hi)
    wet = "vapour states only (a blend)" if not fl.table.has_dome else "states down to the liquid line"
    raise InputError("p-exhaust", p_exhaust,
                     f">= {math.exp(hi):.4g} Pa: below it the isentropic expansion from the supply "
                     f"({_bar(sup.p)}, {_K(sup.T)}) ends outside the {fl.name} table, which holds {wet}; "
                     f"or a warmer supply (--T, --superheat)")
