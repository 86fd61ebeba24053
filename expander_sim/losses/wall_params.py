"""Wall heat transfer: model constants with references and physical ranges, and the parameter-row packer.

:func:`pack_wall_params` turns a model name, a fluid, the machine's geometry (:class:`MachineInfo`) and the
operating condition (wall temperature, multiplier) into ``(model_int, par_row)`` for the wall hook
(:mod:`expander_sim.losses.wall`). What the hook needs beyond the fluid table (transport power laws, the
saturation line, the film enthalpy) comes from :mod:`expander_sim.fluids.transport`.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..fluids.transport import has_condensation, liquid_enthalpy, saturation_fit, saturation_temperature, transport_fit
from ..geometry.info import MachineInfo, MachineKind
from ..parameter import Parameter, check_range, resolve
from . import wall as W

# --------------------------------------------------------------------------------------------------
# Model constants: default, physical range (calibration may move a value only within it), reference.
MODEL_CONSTANTS: dict[str, dict[str, Parameter]] = {
    "woschni": {
        "C0": Parameter(3.26, 3.26, 3.26, "SI (W/m2/K, m, kPa, K, m/s)",
                        "Woschni 1967 SAE 670931; Heywood 1988 Eq. 12.19"),
        "C1": Parameter(2.28, 2.28, 6.18, "-",
                        "w = C1 c_m; 2.28 compression/expansion, 6.18 gas exchange (Heywood Eq. 12.20)"),
    },
    "annand": {
        "a": Parameter(0.49, 0.35, 0.8, "-",
                       "Annand 1963 Proc IMechE 177; Heywood 1988 Eq. 12.13 (a rises with charge motion)"),
        "b": Parameter(0.7, 0.7, 0.7, "-", "Annand 1963"),
    },
    "adair": {
        "a": Parameter(0.053, 0.053, 0.053, "-", "Adair, Qvale, Pearson 1972"),
        "b": Parameter(0.8, 0.8, 0.8, "-", "Adair, Qvale, Pearson 1972"),
        "c": Parameter(0.6, 0.6, 0.6, "-", "Adair, Qvale, Pearson 1972"),
    },
    "wankel": {
        "a": Parameter(0.035, 0.02, 0.1, "-",
                       "Woschni's Nu = 0.035 Re^0.8 (Heywood Eq. 12.18) with D_h = 4V/A and the apex speed "
                       "(MIT Wankel models: Danieli et al. SAE 740186; Roberts et al. SAE 860613)"),
        "b": Parameter(0.8, 0.8, 0.8, "-", "as above"),
        "C_w": Parameter(1.0, 0.5, 3.0, "-", "w = C_w * mean apex speed relative to the housing"),
    },
}

# Operating / machine parameters of the wall model: default, physical range, note.
WALL_PARAMS: dict[str, Parameter] = {
    "multiplier": Parameter(1.0, 0.3, 3.0, "-", "per-machine scale of the convective h (calibration)"),
    "T_wall": Parameter(None, 273.15, 600.0, "K", "operating condition; default_wall_temperature() when not measured"),
    "h_cond": Parameter(1.0e4, 2.0e3, 5.0e4, "W/m2/K",
                        "film-wise condensation of steam; Nusselt film theory gives 5-20 kW/m2/K for "
                        "1-10 bar, 5-50 K subcooling, 5-50 mm walls (nusselt_film_h); dropwise up to ~1e5"),
    "h_evap": Parameter(None, 2.0e3, 5.0e4, "W/m2/K", "re-evaporation (film boiling-off) coefficient; default = h_cond"),
    "tau_evap_deg": Parameter(1.0, 0.2, 5.0, "crank deg",
                              "numerical limiter: the last traces of film boil off within ~this angle"),
    "h_const": Parameter(None, 0.0, 1.0e5, "W/m2/K", "the constant model's coefficient (heat-model constant): "
                         "no default, a machine file's [calibration.h_const]"),
    "tau_drain_deg": Parameter(360.0, 30.0, 3600.0, "crank deg",
                               "film swept/sheared into the chamber as droplets, leaving with the exhaust "
                               "(measured exhaust x = 0.91-0.98); 0 disables"),
}

# calibration parameters of a machine file that feed the wall model -> its keyword in pack_wall_params
HEAT_PARAMS = {"heat_multiplier": "multiplier", "h_cond": "h_cond", "tau_drain_deg": "tau_drain_deg",
               "h_const": "h_const"}

# What each model reads of the machine, and for which machine families it is meant.
REQUIRES: dict[str, tuple[str, ...]] = {
    "woschni": ("bore_m", "stroke_m"), "annand": ("bore_m", "stroke_m"), "adair": (), "wankel": (),
    "constant": (), "none": (),
}
PISTON_MODELS = ("woschni", "annand", "adair")


def default_wall_temperature(fluid, p_supply: float, p_exhaust: float, T_supply: float) -> float:
    """A wall temperature [K] when none is measured (the thesis recorded none; assumption, documented).

    Steam: half way between the exhaust saturation temperature and the supply temperature (the casing of
    an uninsulated small expander settles between the two gas temperatures it sees; walls then condense
    during admission and re-evaporate during exhaust). Gases: the supply temperature (about ambient).
    """
    if has_condensation(fluid):
        return 0.5 * (saturation_temperature(fluid, p_exhaust) + T_supply)
    return float(T_supply)


def default_model(kind: MachineKind) -> str:
    """The wall model used when the user names none: Woschni for pistons (GT-POWER's default, the tool
    being replaced), the Wankel variant for the rotary, Adair (volume-based, no crank needed) for a user
    machine."""
    return {MachineKind.WANKEL: "wankel", MachineKind.USER: "adair"}.get(kind, "woschni")


def check_model(model_name: object, info: MachineInfo, field: str = "heat-model") -> str:
    """The normalised model name, or an InputError naming ``field`` (the flag, or the machine file's
    ``losses.heat_model`` key the name came from) and what the machine lacks."""
    name = model_name.strip().lower() if isinstance(model_name, str) else model_name
    if not isinstance(name, str) or name not in W.MODEL_NUMBERS:
        raise InputError(field, model_name, "one of " + ", ".join(W.MODEL_NUMBERS))
    # the models this machine can feed (what an error offers instead): the Wankel's own, or the piston models whose
    # dimensions the machine file gives (Adair's needs none, so it fits a Wankel too)
    fits = tuple(m for m in PISTON_MODELS if all(getattr(info, f) is not None for f in REQUIRES[m]))
    if info.kind is MachineKind.WANKEL:
        fits = ("wankel",) + fits
    if name == "wankel" and info.kind is not MachineKind.WANKEL:
        raise InputError(field, model_name, f"a model for this {info.kind.family} machine: "
                         f"'wankel' needs a Wankel machine; use {' or '.join(fits)}")
    missing = [f for f in REQUIRES.get(name, ()) if getattr(info, f) is None]
    if missing:
        raise InputError(field, model_name,
                         f"a model this {info.kind.family} machine can feed: {name} needs the "
                         f"{' and '.join(f.removesuffix('_m') for f in missing)} (the machine file's [info] "
                         f"bore_mm/stroke_mm); use {' or '.join(fits) or 'constant'}")
    return name


def _constants(name: str, overrides: dict | None) -> dict[str, float]:
    return resolve(MODEL_CONSTANTS.get(name, {}), overrides, f"heat-model {name}")


def pack_wall_params(model_name: str, fluid, info: MachineInfo, T_wall: float, multiplier: float = 1.0, *,
                     condensation: bool | None = None, V_min: float | None = None,
                     V_swept: float | None = None, h_const: float | None = None,
                     constants: dict | None = None, h_cond: float | None = None,
                     h_evap: float | None = None, tau_evap_deg: float | None = None,
                     tau_drain_deg: float | None = None, A_adiabatic: float = 0.0) -> tuple[int, np.ndarray]:
    """Parameter row of one chamber for :func:`expander_sim.losses.wall.wall_exchange`.

    ``model_name``: ``none``, ``constant`` (needs ``h_const`` [W/m2/K]), ``woschni``, ``annand``, ``adair``,
    ``wankel`` (:func:`check_model`). ``fluid``: a :class:`~expander_sim.fluids.Fluid`. ``V_min``/``V_swept``
    [m3] of the chamber (Adair only; from the sampled V row). ``T_wall`` [K]; ``multiplier`` [-] on h
    (range 0.3..3, or 0 to switch convection off). ``condensation``: None = by fluid (water only).
    ``constants`` overrides MODEL_CONSTANTS defaults, e.g. ``{"a": 0.6}``. ``A_adiabatic`` [m2]: the part of
    the chamber's wetted area that exchanges nothing (the Wankel's rotor flank, machine file
    ``losses.rotor_flank = "adiabatic"``; :data:`expander_sim.losses.wall.P_A_ADIA`). Out-of-range values raise
    InputError. Returns ``(model_int, par)`` with ``par.shape == (N_PAR,)``.
    """
    name = check_model(model_name, info)
    model = W.MODEL_NUMBERS[name]
    par = np.zeros(W.N_PAR)
    if model == W.MODEL_NONE:
        return model, par
    check_range("T-wall", T_wall, 0.0, unit="K", lo_open=True)
    par[W.P_A_ADIA] = check_range("A_adiabatic", A_adiabatic, 0.0, unit="m2")
    WALL_PARAMS["multiplier"].check("calibration.heat_multiplier", multiplier, allow_zero=True)
    par[W.P_MULT] = multiplier
    consts = _constants(name, constants)
    if model == W.MODEL_CONSTANT_H:
        if h_const is None:
            raise InputError("heat-model constant: h_const", "missing", "a heat transfer coefficient >= 0 W/m2/K, "
                             "the machine file's [calibration.h_const] (value, min, max, source)")
        par[W.P_H0] = check_range("h_const", h_const, 0.0, unit="W/m2/K") * multiplier
    elif model == W.MODEL_WOSCHNI:
        par[W.P_LEN] = info.bore_m
        par[W.P_VEL] = consts["C1"] * info.mean_speed_per_omega()
        par[W.P_A] = consts["C0"]
    else:
        tr = transport_fit(fluid)
        par[W.P_MU0], par[W.P_NMU] = tr["mu"]
        par[W.P_K0], par[W.P_NK] = tr["k"]
        par[W.P_PR0], par[W.P_NPR] = tr["Pr"]
        par[W.P_TREF] = tr["T_ref"]
        par[W.P_A] = consts["a"]
        par[W.P_B] = consts["b"]
        if model == W.MODEL_ANNAND:
            par[W.P_LEN] = info.bore_m
            par[W.P_VEL] = info.mean_speed_per_omega()
        elif model == W.MODEL_ADAIR:
            par[W.P_C] = consts["c"]
            if V_min is None or V_swept is None or not V_swept > 0:
                raise InputError("heat-model", "adair", "a chamber with V_min and V_swept > 0 (a moving volume)")
            par[W.P_VMIN] = V_min
            par[W.P_VSW] = V_swept
        elif model == W.MODEL_WANKEL:
            par[W.P_VEL] = consts["C_w"] * info.mean_speed_per_omega()
    cond = has_condensation(fluid) if condensation is None else bool(condensation)
    if cond:
        hc = WALL_PARAMS["h_cond"].value if h_cond is None else h_cond
        he = hc if h_evap is None else h_evap
        te = WALL_PARAMS["tau_evap_deg"].value if tau_evap_deg is None else tau_evap_deg
        td = WALL_PARAMS["tau_drain_deg"].value if tau_drain_deg is None else tau_drain_deg
        WALL_PARAMS["h_cond"].check("calibration.h_cond", hc)
        WALL_PARAMS["h_evap"].check("h_evap", he)
        WALL_PARAMS["tau_evap_deg"].check("tau_evap_deg", te)
        WALL_PARAMS["tau_drain_deg"].check("calibration.tau_drain_deg", td, allow_zero=True)
        fit = saturation_fit(fluid, W.N_FIT - 1)
        par[W.P_COND] = 1.0
        par[W.P_HC] = hc
        par[W.P_HE] = he
        par[W.P_TAU_E] = math.radians(te)
        par[W.P_TAU_D] = math.radians(td)
        par[W.P_LNP_LO], par[W.P_LNP_HI] = fit["lnp_range"]
        par[W.P_TSAT:W.P_TSAT + W.N_FIT] = fit["inv_T_sat"]
        par[W.P_HV:W.P_HV + W.N_FIT] = fit["h_v"]
    _set_wall_temperature(par, T_wall, liquid_enthalpy(fluid, T_wall) if cond else 0.0)
    return model, par


def _set_wall_temperature(par: np.ndarray, T_wall: float, h_film: float) -> None:
    """The entries of a row that depend on the wall temperature T_wall [K]: T_wall itself and, where the row
    condenses, the film's enthalpy h_film [J/kg] (saturated liquid at T_wall)."""
    par[W.P_TW] = T_wall
    if par[W.P_COND] == 1.0:
        par[W.P_HFILM] = h_film


def rows_at_wall_temperature(heat_model: np.ndarray, heat_par: np.ndarray, fluid, T_wall: float) -> np.ndarray:
    """Rows of :func:`pack_machine_wall` moved to another wall temperature T_wall [K], the same numbers as
    packing them again at T_wall: a wall balance tries a temperature at every cycle, and the rest of a row
    (transport fits, saturation fits, the model's constants) does not depend on it."""
    out = np.array(heat_par, dtype=float)  # a copy: the case's own rows stay as they were packed
    live = np.asarray(heat_model) != W.MODEL_NONE
    if not live.any():
        return out
    check_range("T-wall", T_wall, 0.0, unit="K", lo_open=True)
    h_film = liquid_enthalpy(fluid, T_wall) if np.any(out[live, W.P_COND] == 1.0) else 0.0
    for i in np.flatnonzero(live):
        _set_wall_temperature(out[i], T_wall, h_film)
    return out


def pack_machine_wall(model_name: str, fluid, sm, T_wall: float, multiplier: float = 1.0,
                      **kw) -> tuple[np.ndarray, np.ndarray]:
    """``(heat_model[n_ch], heat_par[n_ch, N_PAR])`` for a SampledMachine ``sm`` (uses ``sm.info`` and,
    for Adair, each chamber's V_min / V_swept from ``sm.V``)."""
    n = sm.n_ch
    models = np.zeros(n, dtype=np.int64)
    pars = np.zeros((n, W.N_PAR))
    rows: dict[tuple[float, float], tuple[int, np.ndarray]] = {}  # chambers alike (a Wankel's three) packed once
    for i in range(n):
        Vi = np.asarray(sm.V[i])
        V_min, V_swept = float(Vi.min()), float(Vi.max() - Vi.min())
        try:
            if (V_min, V_swept) not in rows:
                rows[V_min, V_swept] = pack_wall_params(model_name, fluid, sm.info, T_wall, multiplier,
                                                        V_min=V_min, V_swept=V_swept, **kw)
            m, row = rows[V_min, V_swept]
        except InputError as e:
            if e.field != "heat-model" or n == 1:
                raise
            # which chamber the model cannot be fed for (a fixed-volume plenum beside a moving chamber, say)
            label = sm.chamber_names[i] if len(sm.chamber_names) == n else f"chamber {i + 1}"
            raise InputError(e.field, e.value, f"{e.allowed}, for every chamber (not so {label})") from None
        models[i] = m
        pars[i] = row
    return models, pars
