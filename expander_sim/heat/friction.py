"""Mechanical friction: a Chen-Flynn type friction mean effective pressure and the friction torque.

Chen & Flynn, "Development of a single cylinder compression ignition research engine", SAE 650733
(1965): FMEP = A + B p_max + C c_m + D c_m^2, with p_max the peak cylinder pressure and c_m the mean
piston speed (the form GT-POWER uses for its "EngFrictionCF"). Units here: A [Pa], B [-], C [Pa s/m],
D [Pa s2/m2], p_max [Pa], c_m [m/s].

Bookkeeping (the same as the API's imep = W_cycle / (V_d n_ch)): the friction work of one machine cycle
is FMEP * V_d * n_ch, so the mean friction torque is

    T_f = FMEP * V_d * n_ch / cycle_rad      [N m]

uni-flow 2-stroke: n_ch = 1, cycle 2 pi (360 deg); counter-flow: n_ch = 1, cycle 2 pi (valves fired every
revolution; 4 pi when its file says cycle_deg = 720: the machine's ``cycle_rad`` always wins);
Wankel: n_ch = 3 chambers of V_d each, cycle 6 pi (1080 shaft deg = one rotor turn). Each Wankel chamber
sweeps V_d twice per rotor turn, so this mep is twice a per-stroke mep; only T_f is physical.

Defaults from the thesis (3.5.1, Figure 3-11): "the friction torque for the uni-flow expander is, on
average, -0.3 N m, this equates to a fmep of 7.2 bar". With V_d = 4.3 cc and a 2-stroke cycle 0.3 N m is
FMEP = 0.3 * 2 pi / 4.3e-6 = 4.38 bar (7.2 bar does not follow from 0.3 N m with either 360 or 720 deg
bookkeeping: 4-stroke gives 8.77 bar); the measured torque is kept and the 7.2 bar recorded as an
inconsistency. Figure 3-11 also holds the Wankel and counter-flow curves, but the text gives no numbers:
by assumption they default to the same mean friction torque, 0.3 N m (machines of the same maker, size
and bearings), until the figure is digitised. The speed terms C, D default to 0 (only a speed average
is known); B = 0.005 is the peak-pressure factor usually quoted for Chen-Flynn; A is set so that the
friction torque is 0.3 N m with the peak pressure of the friction test, taken as 1 atm (the friction
curves were recorded without supply pressure: assumption).
"""
from __future__ import annotations

import math

from .info import info_value
from .leakage import machine_kind

CYCLE = {"uniflow": (1, 2 * math.pi), "counterflow": (1, 2 * math.pi), "wankel": (3, 6 * math.pi)}

FRICTION_PARAMS: dict[str, dict] = {
    "T_ref_Nm": {"default": 0.3, "range": (0.0, 1.5), "unit": "N m",
                 "note": "mean friction torque at p_ref (thesis 3.5.1 uni-flow; others assumed)"},
    "A_Pa": {"default": None, "range": (0.0, 20e5), "unit": "Pa", "note": "default from T_ref_Nm"},
    "B": {"default": 0.005, "range": (0.0, 0.03), "unit": "-", "note": "peak-pressure factor"},
    "C_Pa_s_m": {"default": 0.0, "range": (0.0, 2e6), "unit": "Pa s/m", "note": "mean piston speed"},
    "D_Pa_s2_m2": {"default": 0.0, "range": (0.0, 2e6), "unit": "Pa s2/m2", "note": "speed squared"},
    "p_ref_Pa": {"default": 1.01325e5, "range": (0.0, 50e5), "unit": "Pa",
                 "note": "peak pressure of the friction test (motored, no supply: assumption)"},
}


def chen_flynn_fmep(p_max: float, c_m: float, A: float, B: float, C: float, D: float) -> float:
    """FMEP = A + B p_max + C c_m + D c_m^2 [Pa] (Chen & Flynn 1965, SAE 650733); p_max [Pa], c_m [m/s]."""
    return A + B * p_max + C * c_m + D * c_m * c_m


def _p(params: dict, key: str):
    spec = FRICTION_PARAMS[key]
    v = params.get(key, spec["default"])
    if v is None:
        return None
    lo, hi = spec["range"]
    if not (math.isfinite(float(v)) and lo <= float(v) <= hi):
        raise ValueError(f"friction {key} = {v} outside its physical range [{lo}, {hi}] {spec['unit']}")
    return float(v)


def mean_speed(kind: str, rpm: float, info: dict) -> float:
    """Mean rubbing speed c_m [m/s]: pistons 2 S N / 60 (stroke S); Wankel the mean apex speed."""
    k = machine_kind(kind)
    omega = rpm * 2 * math.pi / 60.0
    if k == "wankel":
        from .params import mean_apex_speed_per_omega  # noqa: PLC0415

        return omega * mean_apex_speed_per_omega(info_value(info, ("e_m", "eccentricity_m", "e")),
                                                 info_value(info, ("R_m", "generating_radius_m", "R")))
    return 2.0 * info_value(info, ("stroke_m", "stroke")) * rpm / 60.0


def _geometry(kind: str, info: dict):
    n_ch, cyc = CYCLE[kind]
    n_ch = int(info.get("n_ch", n_ch))
    cyc = float(info.get("cycle_rad", cyc))
    V_d = info_value(info, ("displacement_m3", "V_d_m3", "V_d"))
    return n_ch, cyc, V_d


def fmep_coefficients(kind: str, params: dict | None, info: dict, rpm_ref: float = 600.0) -> dict:
    """The Chen-Flynn coefficients A [Pa], B, C, D after defaults; A from T_ref_Nm when not given."""
    k = machine_kind(kind)
    params = dict(params or {})
    for key in params:
        if key not in FRICTION_PARAMS:
            raise ValueError(f"unknown friction parameter {key!r}: {', '.join(FRICTION_PARAMS)}")
    B, C, D = _p(params, "B"), _p(params, "C_Pa_s_m"), _p(params, "D_Pa_s2_m2")
    A = _p(params, "A_Pa")
    if A is None:
        n_ch, cyc, V_d = _geometry(k, info)
        fmep_ref = _p(params, "T_ref_Nm") * cyc / (V_d * n_ch)
        c_ref = mean_speed(k, rpm_ref, info) if (C or D) else 0.0
        A = max(fmep_ref - B * _p(params, "p_ref_Pa") - C * c_ref - D * c_ref ** 2, 0.0)
    return {"A_Pa": A, "B": B, "C_Pa_s_m": C, "D_Pa_s2_m2": D}


def friction_torque(kind: str, params: dict | None, p_max: float, rpm: float, info: dict) -> float:
    """Mean friction torque T_f [N m] (positive = loss) of a machine at peak chamber pressure p_max [Pa]
    and speed rpm [1/min]. ``kind``: uniflow / counterflow / wankel; ``info``: ``displacement_m3`` (per
    chamber), pistons ``stroke_m``, Wankel ``e_m``, ``R_m`` (only needed with speed terms); optional
    ``n_ch``, ``cycle_rad`` overrides. ``params``: overrides of FRICTION_PARAMS.
    Brake torque = indicated torque - T_f.
    """
    k = machine_kind(kind)
    co = fmep_coefficients(k, params, info)
    c_m = mean_speed(k, rpm, info) if (co["C_Pa_s_m"] or co["D_Pa_s2_m2"]) else 0.0
    fmep = chen_flynn_fmep(p_max, c_m, co["A_Pa"], co["B"], co["C_Pa_s_m"], co["D_Pa_s2_m2"])
    n_ch, cyc, V_d = _geometry(k, info)
    return fmep * V_d * n_ch / cyc


def fmep_from_torque(kind: str, T_f: float, info: dict) -> float:
    """FMEP [Pa] equivalent to a mean friction torque T_f [N m] with the bookkeeping above."""
    n_ch, cyc, V_d = _geometry(machine_kind(kind), info)
    return T_f * cyc / (V_d * n_ch)
