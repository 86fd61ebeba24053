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

Running friction (issue 10): the motored test measures the friction of a cold machine; the rig's two
readings of the same work imply a running friction (p-V torque minus transducer) of 0.28-0.41 N m on the
uni-flow's nitrogen runs, rising with speed, and 0.10-0.16 N m on its steam runs, whose wall is 110-120 K
hotter (torque.csv). A journal bearing or ring face in full film lubrication rubs with a shear stress
mu U / h (Petroff; e.g. Hamrock, Schmid & Jacobson, Fundamentals of Fluid Film Lubrication, 2004, ch. 8),
proportional to the oil's viscosity and the sliding speed; boundary and mixed friction hardly depend on
either. So a share phi (``viscous_fraction``) of the motored friction T_ref at the test's oil temperature
T_oil_ref and speed rpm_ref is taken as hydrodynamic:

    T_f = T_CF + phi T_ref (nu(T_oil) / nu(T_oil_ref) x rpm / rpm_ref - 1)

with T_CF the Chen-Flynn torque above, T_ref its value in the motored test (T_ref_Nm with A from it) and the oil at the machine's wall temperature (lumped wall, its heat
balance solved in steam). phi = 0 (the default) is the Chen-Flynn torque alone.
"""
from __future__ import annotations

import math

from ..geometry.info import MachineInfo, MachineKind
from ..parameter import Parameter, resolve

FRICTION_PARAMS: dict[str, Parameter] = {
    "T_ref_Nm": Parameter(0.3, 0.0, 1.5, "N m", "mean friction torque at p_ref (thesis 3.5.1 uni-flow; others assumed)"),
    "A_Pa": Parameter(None, 0.0, 20e5, "Pa", "default from T_ref_Nm"),
    "B": Parameter(0.005, 0.0, 0.03, "-", "peak-pressure factor"),
    "C_Pa_s_m": Parameter(0.0, 0.0, 2e6, "Pa s/m", "mean piston speed"),
    "D_Pa_s2_m2": Parameter(0.0, 0.0, 2e6, "Pa s2/m2", "speed squared"),
    "p_ref_Pa": Parameter(1.01325e5, 0.0, 50e5, "Pa", "peak pressure of the friction test (motored, no supply: assumption)"),
    # the hydrodynamic part (module docstring, "Running friction"): 0 = none, the friction of the motored test
    # at every oil temperature and speed (the model before issue 10's friction)
    "viscous_fraction": Parameter(0.0, 0.0, 1.0, "-", "share of T_ref_Nm that is hydrodynamic at T_oil_ref_K, rpm_visc_ref"),
    "T_oil_ref_K": Parameter(303.15, 250.0, 450.0, "K", "oil temperature of the motored friction test (cold rig: assumption)"),
    "rpm_visc_ref": Parameter(400.0, 1.0, 1e5, "1/min", "speed the motored mean friction stands for (mid tested range: assumption)"),
}

# The lubricant: "a steam lubricant which was fed into the input of each expander configuration" (thesis,
# 3.6); its grade is not named. Assumption: a compounded steam cylinder oil of ISO VG 460 (ISO 3448: 414-506
# mm2/s at 40 C), 460 mm2/s at 40 C and 30 mm2/s at 100 C (viscosity index about 95, ASTM D2270), the grade
# usual for saturated steam at 10 bar. Only the ratio nu(T)/nu(T_oil_ref) enters: at the steam runs' 405-435 K
# walls it is 0.006-0.035 for grades from VG 100 (100/11 mm2/s) to VG 1000 (1000/50 mm2/s), so the hot running
# friction hardly hangs on the grade chosen (tests/test_friction_viscosity.py).
LUBRICANT_NU_40C_MM2_S = 460.0
LUBRICANT_NU_100C_MM2_S = 30.0


def walther_viscosity(T: float, nu1: float = LUBRICANT_NU_40C_MM2_S, nu2: float = LUBRICANT_NU_100C_MM2_S,
                      T1: float = 313.15, T2: float = 373.15) -> float:
    """Kinematic viscosity [mm2/s] of a mineral oil at T [K] by the Walther equation (ASTM D341):
    log10 log10(nu + 0.7) = A - B log10 T, through (T1, nu1) and (T2, nu2)."""
    ll1, ll2 = math.log10(math.log10(nu1 + 0.7)), math.log10(math.log10(nu2 + 0.7))
    B = (ll1 - ll2) / (math.log10(T2) - math.log10(T1))
    A = ll1 + B * math.log10(T1)
    return 10.0 ** (10.0 ** (A - B * math.log10(T))) - 0.7


def viscosity_ratio(T_oil: float, T_ref: float) -> float:
    """nu(T_oil) / nu(T_ref) of the lubricant [-] (the dynamic viscosity's ratio within the oil's few per
    cent of density change over the range)."""
    return walther_viscosity(T_oil) / walther_viscosity(T_ref)


# friction is modelled on the machines whose bearings and seals the thesis measured; a user machine's
# file describes no rubbing parts
KINDS = (MachineKind.UNIFLOW, MachineKind.COUNTERFLOW, MachineKind.WANKEL)


def chen_flynn_fmep(p_max: float, c_m: float, A: float, B: float, C: float, D: float) -> float:
    """FMEP = A + B p_max + C c_m + D c_m^2 [Pa] (Chen & Flynn 1965, SAE 650733); p_max [Pa], c_m [m/s]."""
    return A + B * p_max + C * c_m + D * c_m * c_m


def _mean_speed(info: MachineInfo, rpm: float) -> float:
    c = info.mean_speed_m_s(rpm)
    if c is None:
        info.require("friction speed terms", ("stroke_m",))
    return c


def fmep_coefficients(info: MachineInfo, params: dict | None, rpm_ref: float = 600.0) -> dict:
    """The Chen-Flynn coefficients A [Pa], B, C, D after defaults; A from T_ref_Nm when not given."""
    return _coefficients(info, resolve(FRICTION_PARAMS, params, "friction"), rpm_ref)


def _coefficients(info: MachineInfo, v: dict, rpm_ref: float = 600.0) -> dict:
    """:func:`fmep_coefficients` from the resolved parameters ``v``."""
    B, C, D, A = v["B"], v["C_Pa_s_m"], v["D_Pa_s2_m2"], v["A_Pa"]
    if A is None:
        fmep_ref = fmep_from_torque(info, v["T_ref_Nm"])
        c_ref = _mean_speed(info, rpm_ref) if (C or D) else 0.0
        A = max(fmep_ref - B * v["p_ref_Pa"] - C * c_ref - D * c_ref ** 2, 0.0)
    return {"A_Pa": A, "B": B, "C_Pa_s_m": C, "D_Pa_s2_m2": D}


def _chen_flynn_torque(info: MachineInfo, co: dict, p_max: float, rpm: float) -> float:
    """FMEP x V_d x n_ch / cycle_rad [N m] of the coefficients ``co`` at p_max [Pa] and rpm [1/min]."""
    c_m = _mean_speed(info, rpm) if (co["C_Pa_s_m"] or co["D_Pa_s2_m2"]) else 0.0
    fmep = chen_flynn_fmep(p_max, c_m, co["A_Pa"], co["B"], co["C_Pa_s_m"], co["D_Pa_s2_m2"])
    return fmep * info.displacement_m3 * info.n_chambers / info.cycle_rad


def friction_torque(info: MachineInfo, params: dict | None, p_max: float, rpm: float,
                    T_oil: float | None = None) -> float:
    """Mean friction torque T_f [N m] (positive = loss) of a machine at peak chamber pressure p_max [Pa],
    speed rpm [1/min] and oil temperature T_oil [K] (the wall's; None: that of the motored test): the
    Chen-Flynn FMEP x V_d x n_ch / cycle_rad, its hydrodynamic share moved with the oil's viscosity and the
    speed (module docstring, "Running friction"). ``params``: overrides of FRICTION_PARAMS. Brake torque =
    indicated torque - T_f.
    """
    v = resolve(FRICTION_PARAMS, params, "friction")
    co = _coefficients(info, v)
    T_f = _chen_flynn_torque(info, co, p_max, rpm)
    phi = v["viscous_fraction"]
    if phi > 0.0:
        # the share is of the motored test's Chen-Flynn torque (T_ref_Nm, or the A_Pa of a scaled machine's file)
        ratio = 1.0 if T_oil is None else viscosity_ratio(T_oil, v["T_oil_ref_K"])
        T_f += phi * _motored(info, co, v) * (ratio * rpm / v["rpm_visc_ref"] - 1.0)
    return T_f


def _motored(info: MachineInfo, co: dict, v: dict) -> float:
    """The Chen-Flynn torque [N m] of the coefficients ``co`` at the motored test's peak pressure and speed."""
    return _chen_flynn_torque(info, co, v["p_ref_Pa"], v["rpm_visc_ref"])


def motored_torque(info: MachineInfo, params: dict | None) -> float:
    """The friction torque [N m] of the motored test the parameters describe: at its peak pressure
    p_ref_Pa and speed rpm_visc_ref, with the oil at that test's temperature the hydrodynamic share is as
    measured, so this is the Chen-Flynn torque there (T_ref_Nm when A_Pa is not given). The thesis added it
    back to its transducer readings (3.5.1: table torque = reading + motored friction), so brake + motored is
    the model's figure of the table's torque."""
    v = resolve(FRICTION_PARAMS, params, "friction")
    return _motored(info, _coefficients(info, v), v)


def fmep_from_torque(info: MachineInfo, T_f: float) -> float:
    """FMEP [Pa] equivalent to a mean friction torque T_f [N m] with the bookkeeping above."""
    return T_f * info.cycle_rad / (info.displacement_m3 * info.n_chambers)


# ------------------------------------------------------------------------- size law (scaling studies)
# Patton, Nitschke & Heywood, "Development and evaluation of a friction model for spark-ignition
# engines", SAE 890836 (1989), in the form of Sandoval & Heywood, "An improved friction model for
# spark-ignition engines", SAE 2003-01-0725 (D. Sandoval, B.S. thesis, MIT 2002, eqs. 7.b and 8.b):
# the rubbing friction of the crankshaft and of the reciprocating parts, each term derived from
# lubrication scaling (hydrodynamic terms) or fitted to measured components (seals, ring tension), with
# its bore and stroke dependence explicit. Units as published: lengths [mm], N [rev/min], piston speed
# [m/s], fmep [kPa] (returned here in Pa). Left out: the rings' gas-pressure loading (eq. 9.b; the
# friction model's B p_max term carries the pressure part), the valve train (eq. 10.b; the expanders'
# valves are solenoids, no cam) and the auxiliaries (eq. 11: oil and water pumps the test machines have
# not). The oil-viscosity and ring-tension ratios are the references' 1.
PNH_TERMS = ("crank_seals", "main_bearings", "main_turbulent", "piston_skirt", "ring_tension", "rod_bearings")


def pnh_fmep_terms(bore_mm: float, stroke_mm: float, rpm: float, main_d_mm: float, main_l_mm: float,
                   n_main: int, rod_d_mm: float, rod_l_mm: float, n_cyl: int = 1) -> dict[str, float]:
    """The motored rubbing fmep of a slider-crank machine by term [Pa], Patton-Nitschke-Heywood (SAE
    890836) as revised by Sandoval & Heywood (SAE 2003-01-0725, eqs. 7.b, 8.b; see the comment above).

    crank_seals    1.22e5 D_b / (B^2 S n_c)                    boundary friction of the main seals
    main_bearings  3.03e-4 N D_b^3 L_b n_b / (B^2 S n_c)       hydrodynamic journal bearings
    main_turbulent 1.35e-10 D_b^2 N^2 n_b / n_c                turbulent dissipation (oil pumped round)
    piston_skirt   2.94e2 V_p / B                              hydrodynamic skirt
    ring_tension   4.06e4 (1 + 500 / N) / B^2                  rings without gas loading (mixed)
    rod_bearings   3.03e-4 N D_r^3 L_r n_c / (B^2 S n_c)       hydrodynamic big-end bearings
    """
    B, S, N = float(bore_mm), float(stroke_mm), float(rpm)
    if not (B > 0 and S > 0 and N > 0):
        raise ValueError(f"bore, stroke and speed must be > 0 (got {B}, {S}, {N})")
    v_p = 2.0 * S * 1e-3 * N / 60.0
    kpa = {
        "crank_seals": 1.22e5 * main_d_mm / (B * B * S * n_cyl),
        "main_bearings": 3.03e-4 * N * main_d_mm ** 3 * main_l_mm * n_main / (B * B * S * n_cyl),
        "main_turbulent": 1.35e-10 * main_d_mm ** 2 * N * N * n_main / n_cyl,
        "piston_skirt": 2.94e2 * v_p / B,
        "ring_tension": 4.06e4 * (1.0 + 500.0 / N) / (B * B),
        "rod_bearings": 3.03e-4 * N * rod_d_mm ** 3 * rod_l_mm * n_cyl / (B * B * S * n_cyl),
    }
    return {k: v * 1e3 for k, v in kpa.items()}


# Bearing proportions of the size law (ASSUMPTION: not measured on the test machines): main journal
# diameter and length, big-end diameter and length as fractions of the bore, two main bearings (single
# cylinder). Kept under geometric similarity, so they set only the weights of the terms at the base size;
# the ratio at 1 litre moves by < 10 % between 0.5 and 0.67 B journals (docs/SCALING.md).
PNH_PROPORTIONS = {"main_d": 0.6, "main_l": 0.3, "rod_d": 0.35, "rod_l": 0.3, "n_main": 2}


def pnh_size_ratio(bore_m: float, stroke_m: float, rpm: float, lam: float,
                   proportions: dict | None = None) -> float:
    """fmep of the machine scaled by ``lam`` at equal mean piston speed (rpm / lam) over the base
    machine's at ``rpm`` [-], from :func:`pnh_fmep_terms` with every length x lam and the bearing
    proportions :data:`PNH_PROPORTIONS`. Under this similarity the seal and ring terms fall as
    lam^-2 (the ring's as lam^-2 (1 + 500 lam / N) / (1 + 500 / N)), the skirt's as lam^-1, the bearing
    terms stay."""
    p = {**PNH_PROPORTIONS, **(proportions or {})}

    def total(scale: float) -> float:
        B, S = bore_m * 1e3 * scale, stroke_m * 1e3 * scale
        return sum(pnh_fmep_terms(B, S, rpm / scale, p["main_d"] * B, p["main_l"] * B, p["n_main"],
                                  p["rod_d"] * B, p["rod_l"] * B).values())

    return total(lam) / total(1.0)
