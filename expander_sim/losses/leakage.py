"""Leakage as orifice flow through an effective gap area Cd * gap * seal length [m2].

The solver's flow paths are real-fluid isentropic nozzles (:mod:`expander_sim.flow.nozzle`) scaled by an
effective area Cd*A; a leak is such a path with a constant area row. :func:`leakage_paths` lists them for
a machine; the machine builder (or the API) appends them as ``FlowPathSample(name, a, b,
np.full(n_grid, CA))``.

Seals modelled (defaults and physical ranges in :data:`LEAKAGE_PARAMS`):

* Wankel apex seals: gap x rotor width B at each of the 3 apexes, between the two chambers it separates
  (chamber k's leading apex is chamber k-1's trailing apex, geometry/wankel.py), Cd_apex.
* Wankel side (face) seals / rotor side clearance: gap x (2 x flank arc length: front and back face) per
  chamber, to the rotor's inner space, taken at exhaust pressure (it is vented through the bearings to
  the casing; assumption).
* Piston blow-by: radial clearance (or ring gap equivalent) x bore circumference, chamber -> crankcase at
  exhaust pressure (assumption: the crankcase is vented). The O.S. model engines use lapped,
  ring-less or single-ring pistons; the hot radial clearance is a few micrometres.
* Solenoid/injector valve seat leakage: an equivalent seat gap x seat circumference pi d, from the supply
  into the chamber while the valve is shut (and chamber -> exhaust for a solenoid exhaust valve).

The orifice law overestimates the flow through a long narrow gap, where the flow is viscous: use
:func:`viscous_gap_cd` to see the equivalent Cd of a gap of a given length (it is a calibration guide;
the default Cd values are those of a short sharp-edged gap).

References: for the orifice treatment of seal leakage in positive-displacement machines, e.g. Bell et
al., PDSim, Int. J. Refrig. 2012 (flank and radial leakage as isentropic nozzles with effective areas);
for Wankel apex/side seal gaps as leakage areas, Eberle & Klomp, SAE 730117 (1973); the slot Poiseuille
law: White, Viscous Fluid Flow, 3rd ed., 2006, sec. 3-3.
"""
from __future__ import annotations

import math

from ..errors import InputError
from ..geometry.info import MachineInfo, MachineKind
from ..geometry.wankel import flank_arc_length
from ..parameter import Parameter

LEAKAGE_PARAMS: dict[str, Parameter] = {
    "apex_gap_m": Parameter(15e-6, 5e-6, 50e-6, "m", "apex seal tip clearance of a model-engine Wankel (seals grew and jammed hot "
                           "with steam: thesis 3.5.2, 3.6)"),
    "apex_closure_per_100K": Parameter(0.0, 0.0, 0.6, "1/(100 K)", "thermal growth of the apex seal tips towards the housing: the hot "
                                      "gap is apex_gap x (1 - c (T_seal - 303.15 K)/100 K), floored at 5 %; "
                                      "the tips grew and jammed with steam (thesis 3.4, 3.6)"),
    "Cd_apex": Parameter(0.7, 0.1, 1.0, "-", "short gap, sharp edge ~0.6-0.8"),
    "side_gap_m": Parameter(10e-6, 2e-6, 50e-6, "m", "rotor face to side housing (per face)"),
    "side_closure_per_100K": Parameter(0.0, 0.0, 0.6, "1/(100 K)", "thermal growth of the rotor's width against the side "
                                      "housings: the hot side gap is side_gap x (1 - c (T_seal - 303.15 K)/100 K), "
                                      "floored at 5 %"),
    "Cd_side": Parameter(0.5, 0.05, 1.0, "-", "long gap along the face: lower (viscous_gap_cd)"),
    "ring_gap_m": Parameter(5e-6, 1e-6, 30e-6, "m", "equivalent radial clearance around the bore (ring-less lapped piston)"),
    "Cd_ring": Parameter(0.3, 0.02, 1.0, "-", "piston land ~ 5-10 mm long: strongly viscous (viscous_gap_cd)"),
    "seat_gap_m": Parameter(1e-6, 0.0, 10e-6, "m", "equivalent seat gap of a closed solenoid valve (rated 10 bar, 100 C: thesis)"),
    "seat_diameter_m": Parameter(2e-3, 0.5e-3, 6e-3, "m", "valve seat diameter (not in the thesis; assumption)"),
    "Cd_seat": Parameter(0.6, 0.1, 1.0, "-", ""),
}

# the parameters each machine's seals read (a user machine lists its own paths: none)
_PISTON = ("ring_gap_m", "Cd_ring", "seat_gap_m", "seat_diameter_m", "Cd_seat")
PARAMS_OF = {"wankel": ("apex_gap_m", "apex_closure_per_100K", "Cd_apex", "side_gap_m", "side_closure_per_100K",
                        "Cd_side"),
             "uniflow": _PISTON, "counterflow": _PISTON, "user": ()}

# the inlet whose closed seat leaks when the user names none
_DEFAULT_INLET = {MachineKind.UNIFLOW: "solenoid", MachineKind.COUNTERFLOW: "solenoid", MachineKind.WANKEL: "port"}
# the machine information each seal model reads
REQUIRES = {MachineKind.WANKEL: ("eccentricity_m", "generating_radius_m", "rotor_width_m"),
            MachineKind.UNIFLOW: ("bore_m",), MachineKind.COUNTERFLOW: ("bore_m",)}


def _param(params: dict | None, key: str) -> float:
    p = LEAKAGE_PARAMS[key]
    v = params.get(key, p.value) if params else p.value
    return p.check(f"leakage.{key}", v)


def gap_area(Cd: float, gap: float, length: float) -> float:
    """Effective area of a seal gap Cd * gap * length [m2]; gap [m] normal to the flow, length [m] along
    the seal (across the flow)."""
    return Cd * gap * length


T_SEAL_REF = 303.15  # [K] temperature at which apex_gap_m is the clearance (cold, nitrogen runs)


def hot_factor(params: dict, key: str, T_seal: float | None) -> float:
    """Fraction of a cold seal gap left when the seals run at T_seal [K]: 1 - c (T_seal - 303.15 K)/100 K,
    floored at 5 %, with c the closure ``key`` (thermal growth of the rotor against the housing)."""
    if T_seal is None:
        return 1.0
    c = _param(params, key)
    return max(0.05, 1.0 - c * max(0.0, float(T_seal) - T_SEAL_REF) / 100.0)


def apex_seal_area(params: dict, B: float, T_seal: float | None = None) -> float:
    """Cd*A of one Wankel apex seal [m2]: Cd_apex * apex_gap * rotor width B [m], the gap reduced by the
    seal's thermal growth at T_seal [K] (:func:`hot_factor`; None = cold)."""
    hot = hot_factor(params, "apex_closure_per_100K", T_seal)
    return gap_area(_param(params, "Cd_apex"), _param(params, "apex_gap_m") * hot, B)


def side_seal_area(params: dict, flank_length: float, T_seal: float | None = None) -> float:
    """Cd*A of the side clearance of one Wankel chamber [m2]: Cd_side * side_gap * 2 * flank arc [m], the gap
    reduced by the rotor's axial growth at T_seal [K] (:func:`hot_factor`; None = cold)."""
    hot = hot_factor(params, "side_closure_per_100K", T_seal)
    return gap_area(_param(params, "Cd_side"), _param(params, "side_gap_m") * hot, 2.0 * flank_length)


def blowby_area(params: dict, bore: float) -> float:
    """Cd*A of piston blow-by [m2]: Cd_ring * ring_gap * pi * bore [m]."""
    return gap_area(_param(params, "Cd_ring"), _param(params, "ring_gap_m"), math.pi * bore)


def seat_leakage_area(params: dict) -> float:
    """Cd*A of a closed solenoid valve seat [m2]: Cd_seat * seat_gap * pi * seat_diameter."""
    return gap_area(_param(params, "Cd_seat"), _param(params, "seat_gap_m"),
                    math.pi * _param(params, "seat_diameter_m"))


def leakage_paths(info: MachineInfo, params: dict | None = None) -> list[tuple]:
    """Constant-area leakage paths of a machine: list of ``(name, a, b, CA)``.

    ``a``/``b`` are chamber indices or ``"supply"``/``"exhaust"``; ``CA`` the effective area [m2] (the
    direction of the flow follows the pressure difference). ``info``: the machine (pistons: bore; Wankel:
    eccentricity, generating radius, rotor width, seal temperature). ``params``: overrides of
    :data:`LEAKAGE_PARAMS` and ``inlet`` (``solenoid``/``injector`` add the seat leak; default: the
    machine's usual inlet). Paths of zero area are omitted; a user machine has none (its file lists its
    own paths).

    Wankel with solenoid inlets: the valve feeds a port that each chamber uncovers in turn, so its seat
    leak is not a constant chamber path; floor the inlet valve's area row with :func:`seat_leakage_area`
    instead (README).
    """
    kind = info.kind
    if kind not in REQUIRES:
        return []
    info.require("leakage", REQUIRES[kind])
    params = dict(params or {})
    inlet = str(params.pop("inlet", None) or _DEFAULT_INLET[kind]).lower()
    for k in params:
        if k not in LEAKAGE_PARAMS:
            raise InputError("leakage parameter", k, "one of " + ", ".join(LEAKAGE_PARAMS))
    out: list[tuple] = []
    if kind is MachineKind.WANKEL:
        e, R, B = info.eccentricity_m, info.generating_radius_m, info.rotor_width_m
        ca_apex = apex_seal_area(params, B, info.seal_temperature_K)
        ca_side = side_seal_area(params, float(flank_arc_length(e, R)), info.seal_temperature_K)
        for k in range(3):
            # chamber k's trailing apex separates it from chamber k+1 (which it leads)
            out.append((f"apex_seal_{k}{(k + 1) % 3}", k, (k + 1) % 3, ca_apex))
        for k in range(3):
            out.append((f"side_seal_{k}", k, "exhaust", ca_side))
    else:
        out.append(("blowby", 0, "exhaust", blowby_area(params, info.bore_m)))
        if inlet in ("solenoid", "injector"):
            ca = seat_leakage_area(params)
            out.append(("inlet_seat_leak", "supply", 0, ca))
            if kind is MachineKind.COUNTERFLOW:
                out.append(("exhaust_seat_leak", 0, "exhaust", ca))
    return [p for p in out if p[3] > 0.0]


def viscous_gap_cd(gap: float, flow_length: float, p_up: float, p_down: float, T_up: float, R_gas: float,
                   mu: float, kappa: float = 1.3) -> float:
    """Equivalent discharge coefficient of a long narrow slot [-] (calibration guide, not used by default).

    Ratio of the isothermal compressible Poiseuille slot flow per unit seal length,
    m' = gap^3 (p_up^2 - p_down^2) / (24 mu L R T) (White 2006, sec. 3-3, with rho = p / (R T)), to the
    isentropic orifice flow through the same gap, gap * G(p_up, p_down) (ideal gas, choked or not).
    gap [m], flow_length L [m] (along the flow), pressures [Pa], T_up [K], R_gas [J/kg/K], mu [Pa s].
    Capped at 1 (the short-gap limit is the orifice with its own Cd).
    """
    if p_up <= p_down:
        return 0.0
    m_slot = gap ** 3 * (p_up ** 2 - p_down ** 2) / (24.0 * mu * flow_length * R_gas * T_up)
    k = kappa
    pr = max(p_down / p_up, (2.0 / (k + 1.0)) ** (k / (k - 1.0)))
    G = p_up / math.sqrt(R_gas * T_up) * math.sqrt(2.0 * k / (k - 1.0) * (pr ** (2.0 / k) - pr ** ((k + 1.0) / k)))
    return min(1.0, m_slot / (gap * G))
