"""Transport and saturation fits that the wall model needs beyond the property table, made once.

* transport properties (viscosity, conductivity, Prandtl number) of the vapour/gas as power laws in T,
  fitted from CoolProp and cached as JSON in ``${EXPSIM_CACHE:-~/.cache/expsim}`` (a warm run does not
  import CoolProp);
* the saturation line 1/T_sat(ln p) and h_v(ln p) as polynomials over 0.1..50 bar (degree 5: errors below
  0.01 K and 1 kJ/kg against IAPWS-95 for steam) from the Fluid's ``T_sat``/``state_px`` methods when it
  has them (consistent with its table), else from CoolProp (cached);
* the film liquid enthalpy h_l(T_w).
"""
from __future__ import annotations

import copy
import json
import math
import os

from pathlib import Path

import numpy as np

from ..errors import InputError
from . import resolve_name
from .cache import cache_dir

TRANSPORT_T_RANGE = {"Water": (300.0, 700.0), "Nitrogen": (150.0, 800.0), "Air": (150.0, 800.0)}
SAT_P_RANGE = (0.1e5, 50e5)   # [Pa] validity of the saturation fits (brief: at least 0.3..40 bar)
_CACHE_VERSION = 2


def _cache_file() -> Path:
    return cache_dir() / f"heat_fits_v{_CACHE_VERSION}.json"


def _load_cache() -> dict:
    try:
        with open(_cache_file()) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def _store_cache(key: str, value: dict) -> None:
    data = _load_cache()
    data[key] = value
    try:
        cache_dir().mkdir(parents=True, exist_ok=True)
        tmp = _cache_file().with_suffix(f".tmp{os.getpid()}")
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1)
        os.replace(tmp, _cache_file())
    except OSError:  # read-only home: keep going without a cache
        pass


def _coolprop_name(fluid) -> str:
    return resolve_name(getattr(fluid, "name", str(fluid)))


def has_condensation(fluid) -> bool:
    """Whether the wall film applies to this fluid: water/steam only (nitrogen and air stay dry)."""
    return _coolprop_name(fluid) == "Water"


def transport_fit(fluid) -> dict:
    """Power laws y0 (T/T_ref)^n of mu [Pa s], k [W/m/K], Pr [-] for the gas/vapour, cached.

    Condensable fluids (water, ORC fluids, CO2): along p = min(0.9 p_sat(T), 20 bar) (near-saturated
    vapour, as in the chambers); nitrogen and air at 5 bar; states CoolProp has no transport data for are
    left out of the fit.
    Least squares in log-log over TRANSPORT_T_RANGE; the fit error is stored (max relative: steam about
    3 % mu, 9 % k, 14 % Pr, since near-saturated vapour properties also depend on p; nitrogen 4 %).
    """
    name = _coolprop_name(fluid)
    memo = (str(_cache_file()), name)
    if memo not in _TRANSPORT_MEMO:  # asked for at every assembly and wall temperature tried: not the file each time
        _TRANSPORT_MEMO[memo] = _transport_fit(name)
    return copy.deepcopy(_TRANSPORT_MEMO[memo])  # each caller its own


_TRANSPORT_MEMO: dict[tuple[str, str], dict] = {}  # by (cache file, fluid)


def _transport_fit(name: str) -> dict:
    key = f"transport:{name}"
    cached = _load_cache().get(key)
    if cached is not None:
        return cached
    import CoolProp.CoolProp as CP  # noqa: PLC0415 - only on a cold cache

    T_lo, T_hi = TRANSPORT_T_RANGE.get(name, (200.0, 800.0))
    if name not in TRANSPORT_T_RANGE:
        # any other fluid: from just above its triple point, vapour or gas only
        T_lo = max(T_lo, 1.05 * CP.PropsSI("Ttriple", name))
    condensable = name != "Nitrogen" and name != "Air"
    T_all = np.linspace(T_lo, T_hi, 60)
    T, mu, k, pr = [], [], [], []
    for t in T_all:
        # near-saturated vapour for a condensable fluid (as in the chambers), below 20 bar; else 5 bar
        p = 5e5
        if condensable:
            try:
                p = min(0.9 * CP.PropsSI("P", "T", t, "Q", 1.0, name), 20e5)
            except ValueError:  # above the critical temperature
                p = 20e5 if name == "Water" else 5e5
        try:
            row = [CP.PropsSI(q, "T", t, "P", p, name) for q in ("V", "L", "PRANDTL")]
        except ValueError:  # outside CoolProp's transport range for this fluid: fit the rest
            continue
        T.append(t)
        mu.append(row[0])
        k.append(row[1])
        pr.append(row[2])
    if len(T) < 2:  # CoolProp has no viscosity/conductivity model for this fluid (e.g. the siloxanes)
        raise InputError("fluid", name, "a fluid with CoolProp transport properties (viscosity, conductivity) for "
                         "this wall heat model; this one has none: use --heat-model woschni (slider-crank machines) "
                         "or --losses without heat")
    T = np.asarray(T)
    T_ref = 400.0
    out = {"T_ref": T_ref, "T_range": [T_lo, T_hi]}
    X = np.log(T / T_ref)
    for lab, y in (("mu", mu), ("k", k), ("Pr", pr)):
        Y = np.log(np.asarray(y))
        n, c = np.polyfit(X, Y, 1)
        err = float(np.max(np.abs(np.exp(c + n * X) / np.asarray(y) - 1)))
        out[lab] = [float(np.exp(c)), float(n)]
        out[lab + "_max_rel_err"] = err
    _store_cache(key, out)
    return out


def _sat_samples_fluid(fluid, p: np.ndarray):
    T_sat = np.asarray(fluid.T_sat(p), dtype=float)
    h_v = np.asarray(fluid.state_px(p, np.ones_like(p))["h"], dtype=float)
    return T_sat, h_v


def saturation_fit(fluid, degree: int = 5) -> dict:
    """1/T_sat and h_v as polynomials of ``degree`` in ln(p / 1 bar) over SAT_P_RANGE, with their max errors.

    From the Fluid's own ``T_sat``/``state_px`` when available (consistent with the property table),
    otherwise from CoolProp (cached on disk).
    """
    name = _coolprop_name(fluid)
    p_lo, p_hi = SAT_P_RANGE
    lim = getattr(fluid, "limits", None)
    if isinstance(lim, dict) and lim.get("has_dome"):
        # stay inside the table's dome so that T_sat/state_px answer (and agree with the table)
        p_lo = max(p_lo, float(lim.get("p_lo", p_lo)) * 1.0001)
        p_hi = min(p_hi, float(lim.get("p_sat_max", p_hi)) * 0.9999)
    memo = (name, degree, p_lo, p_hi)
    if memo not in _SAT_MEMO:  # ~20 ms of table samples and fits, asked for at every wall temperature tried
        _SAT_MEMO[memo] = _saturation_fit(fluid, name, degree, p_lo, p_hi)
    return _SAT_MEMO[memo]


_SAT_MEMO: dict[tuple, dict] = {}


def _saturation_fit(fluid, name: str, degree: int, p_lo: float, p_hi: float) -> dict:
    p = np.geomspace(p_lo, p_hi, 120)
    src = "fluid"
    try:
        T_sat, h_v = _sat_samples_fluid(fluid, p)
        if not (np.all(np.isfinite(T_sat)) and np.all(np.isfinite(h_v))):
            raise ValueError("non-finite saturation values")
    except Exception:  # noqa: BLE001 - stub fluid without a dome: fall back to CoolProp
        key = f"saturation:{name}"
        cached = _load_cache().get(key)
        if cached is not None:
            return cached
        import CoolProp.CoolProp as CP  # noqa: PLC0415

        T_sat = np.array([CP.PropsSI("T", "P", x, "Q", 1.0, name) for x in p])
        h_v = np.array([CP.PropsSI("H", "P", x, "Q", 1.0, name) for x in p])
        src = "coolprop"
    L = np.log(p / 1e5)
    cT = np.polyfit(L, 1.0 / T_sat, degree)[::-1]
    cH = np.polyfit(L, h_v, degree)[::-1]
    out = {"source": src, "lnp_range": [float(L[0]), float(L[-1])], "inv_T_sat": cT.tolist(),
           "h_v": cH.tolist(),
           "T_sat_max_err_K": float(np.max(np.abs(1.0 / np.polyval(cT[::-1], L) - T_sat))),
           "h_v_max_err_J_kg": float(np.max(np.abs(np.polyval(cH[::-1], L) - h_v)))}
    if src == "coolprop":
        _store_cache(f"saturation:{name}", out)
    return out


def _saturated_enthalpy(fluid, T: float, x: float) -> float:
    """Enthalpy of saturated liquid (x = 0) or vapour (x = 1) at temperature T [K], [J/kg]: from the fluid's
    table, or where T is outside the table's saturation range (a wall hotter than the supply's saturation
    temperature) from CoolProp's saturation line, cached."""
    try:
        return fluid.h_saturated(float(T), float(x))
    except Exception:  # noqa: BLE001
        key = f"{'h_l' if x == 0.0 else 'h_v'}:{_coolprop_name(fluid)}:{T:.6f}"
        cached = _load_cache().get(key)
        if cached is not None:
            return float(cached["h"])
        import CoolProp.CoolProp as CP  # noqa: PLC0415

        h = float(CP.PropsSI("H", "T", T, "Q", x, _coolprop_name(fluid)))
        _store_cache(key, {"h": h})
        return h


def liquid_enthalpy(fluid, T: float) -> float:
    """Saturated liquid enthalpy h_l(T) [J/kg] (film at the wall temperature; compression neglected)."""
    return _saturated_enthalpy(fluid, T, 0.0)


def latent_heat(fluid, T: float) -> float:
    """Latent heat of vaporisation h_v - h_l at saturation temperature T [K], [J/kg]; 0 for a fluid without
    a wall film (:func:`has_condensation`)."""
    if not has_condensation(fluid):
        return 0.0
    return _saturated_enthalpy(fluid, T, 1.0) - _saturated_enthalpy(fluid, T, 0.0)


def saturation_temperature(fluid, p: float) -> float:
    """T_sat(p) [K] from the fluid (or the cached fit when the fluid has no saturation methods)."""
    try:
        return float(np.asarray(fluid.T_sat(p)))
    except Exception:  # noqa: BLE001
        fit = saturation_fit(fluid)
        return float(1.0 / np.polyval(np.asarray(fit["inv_T_sat"])[::-1], math.log(p / 1e5)))
