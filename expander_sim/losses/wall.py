"""Wall exchange hook of the chamber kernel: convective heat, film condensation, re-evaporation, drainage.

The solver calls :func:`wall_exchange` once per chamber and right-hand-side evaluation. ``model`` picks
the convective correlation (numbers below); the condensation film is switched by ``par[P_COND]`` for any
of them. The parameter row is built by :func:`expander_sim.losses.wall_params.pack_wall_params`; its layout is
the ``P_*`` indices here (unused entries zero). Model 0 is an adiabatic dry wall; model 1 a constant
coefficient ``par[0]`` [W/m2/K] to a wall at ``par[1]`` [K] (kept as before for tests with an analytic
answer; the multiplier is not applied to it).

Physics of the film (one film per chamber, mass m_film a solver state, film liquid at h_l(T_w)):

* condensation where the wall is colder than saturation, T_w < T_sat(p):
  latent heat to the wall q = h_c A (T_sat - T_w), mdot_c = q / (h_out - h_l), h_out = min(h, h_v(p))
  (vapour leaves a superheated gas at the saturated vapour enthalpy, a wet gas at its own enthalpy);
  the gas then sees a liquid surface at T_sat: sensible Q = h_conv A (T_sat - T);
* re-evaporation where T_sat(p) < T_w and film is present: boiling rate r = h_e A (T_w - T_sat) /
  (h_v - h_l), limited smoothly by the film, mdot_e = r m / (m + r tau_e) (-> r for a thick film,
  -> m / tau_e as m -> 0, so m_film >= 0 and the rate is Lipschitz, eigenvalue at most 1/tau_e);
  the gas sees the dry wall: Q = h_conv A (T_w - T);
* drainage: the film is swept / sheared off as droplets into the chamber fluid at h_l(T_w) at the rate
  m / tau_d (tau_d = 0: no drainage); the liquid then leaves with the exhaust as wet steam (the measured
  exhaust was wet, x = 0.91-0.98, App. Tables 3, 5). Without it a wall colder than T_sat(p_exhaust)
  would accumulate film forever and no cyclic steady state would exist.

Bookkeeping: the hook returns ``h_cond = h_film`` and folds the latent exchange into ``Q_gas`` so that
one (mdot, h) pair carries condensation, evaporation and drainage at once:
    Q_gas = Q_sens - mdot_c (h_out - h_l) + mdot_e (h_v - h_l),   mdot_cond = mdot_c - mdot_e - mdot_d.
The gas then gains Q_gas - mdot_cond h_l = Q_sens - mdot_c h_out + mdot_e h_v + mdot_d h_l exactly, and
the solver's wall-heat accumulator (Q_gas + mdot_cond (h_film - h_cond)) is the total heat from the wall
into gas and film. Time constants are stored as crank angles [rad] and divided by omega.
"""
from __future__ import annotations

import math

from numba import njit

from ..jit_options import NO_REFCOUNT
from .correlations import adair_h, adair_swirl, annand_h, poly_ln_p, power_law, wankel_h, woschni_h

MODEL_NONE = 0
MODEL_CONSTANT_H = 1
MODEL_WOSCHNI = 2
MODEL_ANNAND = 3
MODEL_ADAIR = 4
MODEL_WANKEL = 5

MODEL_NUMBERS = {"none": MODEL_NONE, "constant": MODEL_CONSTANT_H, "woschni": MODEL_WOSCHNI,
                 "annand": MODEL_ANNAND, "adair": MODEL_ADAIR, "wankel": MODEL_WANKEL}

# parameter row layout
P_H0 = 0        # constant h of model 1 [W/m2/K]
P_TW = 1        # wall temperature [K]
P_MULT = 2      # multiplier on the correlation's h [-]
P_LEN = 3       # characteristic length: bore [m] (Woschni, Annand); unused by Adair/Wankel (6V/A, 4V/A)
P_VEL = 4       # characteristic velocity per shaft speed [m/rad]: w = par[P_VEL] * omega
P_A = 5         # correlation constant (Woschni C0, Annand a, Adair a, Wankel a)
P_B = 6         # Reynolds exponent
P_C = 7         # Prandtl exponent (Adair)
P_MU0 = 8       # viscosity power law mu0 (T / T_ref)^n [Pa s]
P_NMU = 9
P_K0 = 10       # conductivity power law [W/m/K]
P_NK = 11
P_PR0 = 12      # Prandtl power law [-]
P_NPR = 13
P_TREF = 14     # reference temperature of the power laws [K]
P_VMIN = 15     # chamber minimum volume [m3] (Adair's crank-angle recovery)
P_VSW = 16      # chamber swept volume [m3]
P_COND = 17     # 1: condensation film active, 0: dry wall
P_HC = 18       # condensation coefficient [W/m2/K]
P_HE = 19       # re-evaporation (film boiling-off) coefficient [W/m2/K]
P_TAU_E = 20    # evaporation limiter time constant as a crank angle [rad]
P_TAU_D = 21    # film drainage (entrainment) time constant as a crank angle [rad]; 0 = none
P_HFILM = 22    # film liquid enthalpy h_l(T_w) [J/kg]
P_LNP_LO = 23   # validity of the saturation fits, ln(p / 1 bar)
P_LNP_HI = 24
P_TSAT = 25     # 6 coefficients: 1 / T_sat = sum c_j ln(p/1bar)^j   [1/K]
N_FIT = 6
P_HV = P_TSAT + N_FIT   # 6 coefficients: h_v(p) = sum d_j ln(p/1bar)^j [J/kg]
# the part of the wetted area [m2] that exchanges no heat and takes no film (a Wankel's rotor flank, which soaks at
# the fluid's temperature with no path to the room): the wall node's exchange is over A_wall - this; the
# correlation's length scale (4V/A, 6V/A) stays the whole wetted area's
P_A_ADIA = P_HV + N_FIT
N_PAR = P_A_ADIA + 1    # 38 columns of the per-chamber parameter row; unused columns are zero

_DH_MIN = 1e4   # [J/kg] floor of the latent enthalpy difference (never reached for water: >= 1.2e6)


@njit(**NO_REFCOUNT)
def convective_h(model, par, p, T, rho, V, A_wall, omega):
    """Convective heat transfer coefficient [W/m2/K] of the chamber, multiplier applied (model 1: not)."""
    if model == MODEL_CONSTANT_H:
        return par[P_H0]
    w = par[P_VEL] * omega
    if w < 0.0:
        w = -w
    hc = 0.0
    if model == MODEL_WOSCHNI:
        hc = woschni_h(p, T, par[P_LEN], w, par[P_A])
    else:
        Tref = par[P_TREF]
        if Tref <= 0.0 or T <= 0.0:
            return 0.0
        mu = power_law(T, par[P_MU0], par[P_NMU], Tref)
        k = power_law(T, par[P_K0], par[P_NK], Tref)
        if model == MODEL_ANNAND:
            hc = annand_h(rho, par[P_LEN], w, mu, k, par[P_A], par[P_B])
        elif model == MODEL_ADAIR:
            if A_wall <= 0.0:
                return 0.0
            D_e = 6.0 * V / A_wall
            xi = (V - par[P_VMIN]) / par[P_VSW] if par[P_VSW] > 0.0 else 0.5
            og = adair_swirl(abs(omega), xi)
            Pr = power_law(T, par[P_PR0], par[P_NPR], Tref)
            hc = adair_h(rho, D_e, og, mu, k, Pr, par[P_A], par[P_B], par[P_C])
        elif model == MODEL_WANKEL:
            if A_wall <= 0.0:
                return 0.0
            hc = wankel_h(rho, 4.0 * V / A_wall, w, mu, k, par[P_A], par[P_B])
    return par[P_MULT] * hc


@njit(**NO_REFCOUNT)
def saturation(par, p):
    """T_sat(p) [K] and h_v(p) [J/kg] from the pack-time fits (ln p clamped to the fit's range)."""
    lnp = math.log(p * 1e-5) if p > 0.0 else par[P_LNP_LO]
    if lnp < par[P_LNP_LO]:
        lnp = par[P_LNP_LO]
    elif lnp > par[P_LNP_HI]:
        lnp = par[P_LNP_HI]
    inv = poly_ln_p(par, P_TSAT, N_FIT, lnp)
    T_sat = 1.0 / inv if inv > 0.0 else 1e9
    h_v = poly_ln_p(par, P_HV, N_FIT, lnp)
    return T_sat, h_v


@njit(cache=True, inline="always")
def wall_exchange(model, par, p, T, x, h, rho, V, A_wall, omega, m_film):
    """Heat to the gas and condensation rate for one chamber.

    Parameters: ``model`` [-], ``par`` row of N_PAR floats, chamber pressure p [Pa], temperature T [K],
    quality x [-] (-1 single phase), enthalpy h [J/kg], density rho [kg/m3], volume V [m3], wall area
    A_wall [m2] (of which ``par[P_A_ADIA]`` exchanges nothing), shaft speed omega [rad/s], film mass m_film [kg].

    Returns ``(Q_gas, mdot_cond, h_cond, h_film)``: heat flow from the wall into the gas [W]; rate at
    which chamber fluid turns into wall film [kg/s] (negative: the film evaporates or drains into the
    gas); the specific enthalpy that mass carries out of (or into) the gas [J/kg]; the specific enthalpy
    of the film liquid [J/kg]. The solver books ``mdot_cond * (h_cond - h_film)`` as heat into the wall,
    so energy is conserved whatever the model. With the film active the latent heat is folded into
    ``Q_gas`` and ``h_cond = h_film`` (module docstring).
    """
    if model == MODEL_NONE:
        return 0.0, 0.0, h, h
    Tw = par[P_TW]
    hconv = convective_h(model, par, p, T, rho, V, A_wall, omega)
    A = A_wall - par[P_A_ADIA]
    if A < 0.0:
        A = 0.0
    if par[P_COND] < 0.5:
        return hconv * A * (Tw - T), 0.0, h, h
    om = abs(omega) if abs(omega) > 1e-9 else 1e-9
    hf = par[P_HFILM]
    T_sat, h_v = saturation(par, p)
    mf = m_film if m_film > 0.0 else 0.0
    md_c = 0.0
    md_e = 0.0
    q_lat = 0.0
    if T_sat > Tw:
        # film-wise condensation; the gas sees the condensate surface at T_sat
        h_out = h if h < h_v else h_v
        dh = h_out - hf
        if dh < _DH_MIN:
            dh = _DH_MIN
        q_c = par[P_HC] * A * (T_sat - Tw)
        md_c = q_c / dh
        q_lat = -md_c * (h_out - hf)
        T_if = T_sat
    else:
        T_if = Tw
        if mf > 0.0:
            dh = h_v - hf
            if dh < _DH_MIN:
                dh = _DH_MIN
            r = par[P_HE] * A * (Tw - T_sat) / dh
            if r > 0.0:
                tau = par[P_TAU_E] / om
                md_e = r * mf / (mf + r * tau) if tau > 0.0 else r
                q_lat = md_e * (h_v - hf)
    md_d = 0.0
    if par[P_TAU_D] > 0.0:
        md_d = mf * om / par[P_TAU_D]
    Q = hconv * A * (T_if - T) + q_lat
    return Q, md_c - md_e - md_d, hf, hf
