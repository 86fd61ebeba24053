"""Wall heat transfer correlations and the condensation film coefficient: one small function per model.

Every function is ``@njit(cache=True)`` (the wall hook calls them ~10^4 times per cycle), SI units, and
returns a heat transfer coefficient h [W/m2/K] before the per-machine multiplier. The constants and their
physical ranges live in :data:`expander_sim.losses.wall_params.MODEL_CONSTANTS`; the functions take them as
arguments so that calibration can move them.

References
----------
[W67]  G. Woschni, "A universally applicable equation for the instantaneous heat transfer coefficient in
       the internal combustion engine", SAE 670931, 1967. SI form as in Heywood (1988) Eqs. 12.18-12.20.
[A63]  W. J. D. Annand, "Heat transfer in the cylinders of reciprocating internal combustion engines",
       Proc. IMechE 177 (36), 1963, 973-996; Heywood (1988) Eqs. 12.13-12.14 (radiation term omitted:
       no flame in an expander).
[AQP72] R. P. Adair, E. B. Qvale, J. T. Pearson, "Instantaneous heat transfer to the cylinder wall in
       reciprocating compressors", Proc. Int. Compressor Eng. Conf., Purdue, 1972, paper 86, 521-526
       (Eq. 15 for the swirl speed omega_g; equivalent diameter 6V/A).
[H88]  J. B. Heywood, Internal Combustion Engine Fundamentals, McGraw-Hill, 1988, ch. 12.
[N16]  W. Nusselt, "Die Oberflaechenkondensation des Wasserdampfes", Z. VDI 60, 1916, 541-546, 569-575;
       laminar film condensation on a vertical plate, e.g. Incropera & DeWitt, Fundamentals of Heat and
       Mass Transfer, 6th ed., Eq. 10.30 (h_L = 0.943 [...]^(1/4)), with h'_fg = h_fg + 0.68 c_p,l dT.
[WK]   Wankel variant: Woschni's Nusselt form Nu = C Re^0.8 [W67, H88 Eq. 12.18] with the chamber's
       hydraulic diameter 4V/A as length and the rotor apex speed relative to the housing as velocity,
       the adaptation used in the MIT Wankel cycle models (Danieli, Ferguson, Heywood, Keck, SAE 740186,
       1974; Roberts, Norman, Ekchian, Heywood, SAE 860613, 1986). The exact constants of those papers
       were not available to us; C is a calibration parameter with the range of MODEL_CONSTANTS.
"""
from __future__ import annotations

from numba import njit

from ..jit_options import NO_REFCOUNT


@njit(cache=True)
def power_law(T, y0, n, T_ref):
    """y0 (T / T_ref)^n: transport property fitted at pack time [unit of y0]; T, T_ref [K]."""
    return y0 * (T / T_ref) ** n


@njit(cache=True)
def woschni_h(p, T, bore, w, C0):
    """Woschni [W67] motored/expander form, SI (Heywood 1988 Eq. 12.19, combustion term dropped):

        h = C0 B^-0.2 p^0.8 T^-0.55 w^0.8   [W/m2/K],

    B = ``bore`` [m], p [Pa] (used in kPa inside, as in Heywood's form), T gas temperature [K],
    w characteristic gas velocity [m/s] = C1 * mean piston speed (C1 = 2.28 compression/expansion,
    6.18 gas exchange, Heywood Eq. 12.20), C0 = 3.26 in these units.
    """
    if p <= 0.0 or T <= 0.0 or w <= 0.0 or bore <= 0.0:
        return 0.0
    return C0 * bore ** -0.2 * (p * 1e-3) ** 0.8 * T ** -0.55 * w ** 0.8


@njit(cache=True)
def annand_h(rho, L, w, mu, k, a, b):
    """Annand [A63] convective part: Nu = a Re^b, Re = rho w L / mu, h = Nu k / L   [W/m2/K].

    rho gas density [kg/m3], L = bore [m], w = mean piston speed [m/s], mu dynamic viscosity [Pa s],
    k thermal conductivity [W/m/K] at the gas temperature; a = 0.35..0.8, b = 0.7 (Heywood Eq. 12.13).
    """
    if rho <= 0.0 or L <= 0.0 or w <= 0.0 or mu <= 0.0:
        return 0.0
    Re = rho * w * L / mu
    return a * Re ** b * k / L


@njit(cache=True)
def adair_swirl(omega, xi):
    """Swirl angular speed omega_g [rad/s] of Adair et al. [AQP72] Eq. 15, crank angle from the volume.

    omega_g = 2 omega (1.04 + cos 2 theta) in the half cycle about TDC (cos theta > 0), and half of that in
    the half about BDC. The hook does not know theta, so cos theta = 1 - 2 xi is recovered from the
    volume fraction xi = (V - V_min) / V_swept in [0, 1] (exact for an infinite connecting rod; the
    rod-ratio correction is neglected). The switch at mid-stroke jumps only between 0.08 and 0.04 omega.
    """
    if xi < 0.0:
        xi = 0.0
    elif xi > 1.0:
        xi = 1.0
    c = 1.0 - 2.0 * xi
    c2 = 2.0 * c * c - 1.0
    f = 1.04 + c2
    if c >= 0.0:
        return 2.0 * omega * f
    return omega * f


@njit(cache=True)
def adair_h(rho, D_e, omega_g, mu, k, Pr, a, b, c):
    """Adair et al. [AQP72]: h = a (k / D_e) Re^b Pr^c with a = 0.053, b = 0.8, c = 0.6   [W/m2/K].

    Re = rho (omega_g D_e / 2) D_e / mu; D_e = 6 V / A equivalent diameter [m]; omega_g from
    :func:`adair_swirl` [rad/s]; rho [kg/m3], mu [Pa s], k [W/m/K], Pr [-].
    """
    if rho <= 0.0 or D_e <= 0.0 or omega_g <= 0.0 or mu <= 0.0:
        return 0.0
    Re = rho * 0.5 * omega_g * D_e * D_e / mu
    return a * k / D_e * Re ** b * Pr ** c


@njit(cache=True)
def wankel_h(rho, D_h, w, mu, k, a, b):
    """Wankel variant [WK]: Nu = a Re^b (Woschni's Nusselt form, a ~ 0.035, b = 0.8), h = Nu k / D_h.

    Re = rho w D_h / mu with D_h = 4 V / A the chamber's hydraulic diameter [m] and w [m/s] a multiple of
    the mean rotor apex speed relative to the housing; rho [kg/m3], mu [Pa s], k [W/m/K].
    """
    if rho <= 0.0 or D_h <= 0.0 or w <= 0.0 or mu <= 0.0:
        return 0.0
    Re = rho * w * D_h / mu
    return a * Re ** b * k / D_h


def nusselt_film_h(rho_l: float, rho_v: float, h_fg: float, k_l: float, mu_l: float, cp_l: float,
                   L: float, dT: float, g: float = 9.80665) -> float:
    """Laminar film condensation on a vertical wall of height L [m] (Nusselt [N16]), mean h [W/m2/K].

    h = 0.943 [g rho_l (rho_l - rho_v) k_l^3 h'_fg / (mu_l L dT)]^(1/4), h'_fg = h_fg + 0.68 cp_l dT;
    densities [kg/m3], h_fg [J/kg], k_l [W/m/K], mu_l [Pa s], cp_l [J/kg/K], dT = T_sat - T_w [K].
    Used to justify the default and range of the condensation coefficient (not called by the hook: the
    film in a machine is swept and sheared, not gravity-drained).
    """
    hfg = h_fg + 0.68 * cp_l * dT
    return 0.943 * (g * rho_l * (rho_l - rho_v) * k_l ** 3 * hfg / (mu_l * L * dT)) ** 0.25


@njit(**NO_REFCOUNT)
def poly_ln_p(c, i0, n, lnp):
    """Horner evaluation of sum_j c[i0 + j] lnp^j, j = 0..n-1 (saturation fits in ln(p / 1 bar))."""
    acc = 0.0
    for j in range(n - 1, -1, -1):
        acc = acc * lnp + c[i0 + j]
    return acc


__all__ = ["power_law", "woschni_h", "annand_h", "adair_swirl", "adair_h", "wankel_h", "nusselt_film_h",
           "poly_ln_p"]
