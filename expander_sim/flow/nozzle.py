"""Isentropic real-fluid nozzle (homogeneous equilibrium model in the wet region).

G = rho_t sqrt(2 (h0 - h_t)) with the throat state on the isentrope s = s0 at p_t = max(p_back, r* p0),
r* being the pressure ratio that maximises G (choking). For an ideal gas this reduces to the textbook
formula (e.g. Shapiro 1953, The Dynamics and Thermodynamics of Compressible Fluid Flow, ch. 4); in the wet
region it is the homogeneous equilibrium model (HEM; Henry & Fauske 1971, J. Heat Transfer 93(2) 179-187;
Wallis 1969, One-dimensional Two-phase Flow). Properties come from the tables of
:mod:`expander_sim.fluids` (CoolProp HEOS, Bell et al. 2014, DOI 10.1021/ie4033999).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..fluids.kernels import ps_core


@njit(cache=True, fastmath=False, inline="always")
def mass_flux(tab, p0, h0, s0, p_back):
    """Isentropic (HEM) mass flux through a restriction [kg/m2/s], G >= 0.

    Args: tab: FluidTable; p0 [Pa], h0 [J/kg], s0 [J/kg/K]: upstream stagnation state; p_back [Pa].
    Returns 0 when p_back >= p0 (the caller swaps upstream and downstream for reverse flow).

    The enthalpy drop is taken as h(p0, s0) - h(p_t, s0), both from the (p, s) table, rather than
    h0 - h(p_t, s0): the two tables agree only to ~1e-7, and mixing them would give a spurious flux
    G ~ rho sqrt(2 * mismatch) at zero pressure difference. h0 is therefore unused (kept in the signature
    so that the contract carries the full stagnation state). G -> 0 as sqrt(p0 - p_back) for
    p_back -> p0, as for any orifice.
    """
    if not (p_back < p0):
        return 0.0
    hu, rstar = upstream_state(tab, p0, s0)
    pt = rstar * p0
    if p_back > pt:
        pt = p_back
    return throat_flux(tab, hu, pt, s0)


@njit(cache=True, fastmath=False, inline="always")
def upstream_state(tab, p0, s0):
    """The half of :func:`mass_flux` that depends on the upstream state only: (h(p0, s0) [J/kg], r* [-]).

    Split out so that the solver evaluates it once per upstream node and right-hand side, however many
    paths that node feeds."""
    return upstream_state_arrays(tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F, tab.ps_lpmax, tab.sp_x0, tab.sp_dx,
                                 p0, s0)


@njit(cache=True, fastmath=False, inline="always")
def throat_flux(tab, hu, pt, s0):
    """Mass flux [kg/m2/s] with the throat at pt [Pa] on the isentrope s0, hu = h(p0, s0) [J/kg]
    (:func:`upstream_state`); pt must already be max(p_back, r* p0)."""
    return throat_flux_arrays(tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F, tab.ps_lpmax, tab.sp_x0, tab.sp_dx,
                              hu, pt, s0)


# The two halves on the (p, s) table's arrays (the arguments of fluids.kernels.ps_core), for the chamber
# kernel, which takes them out of the table once per right-hand side: every read of an array from the
# FluidTable tuple costs a reference-count increment/decrement pair, and the kernel's path loop would
# otherwise pay several per path (about half of a Wankel right-hand side).
@njit(cache=True, fastmath=False, inline="always")
def upstream_state_arrays(blk, bnd, F, S, xmax, sx0, sdx, p0, s0):
    """:func:`upstream_state` on the (p, s) table's arrays."""
    rho0, hu, T0, x0, rstar, st0 = ps_core(blk, bnd, F, S, xmax, sx0, sdx, p0, s0, 2)
    return hu, rstar


@njit(cache=True, fastmath=False, inline="always")
def throat_flux_arrays(blk, bnd, F, S, xmax, sx0, sdx, hu, pt, s0):
    """:func:`throat_flux` on the (p, s) table's arrays."""
    rt, ht, Tt, xt, rs, st = ps_core(blk, bnd, F, S, xmax, sx0, sdx, pt, s0, 3)
    dh = hu - ht
    if not (dh > 0.0):
        return 0.0
    return rt * np.sqrt(2.0 * dh)


def mass_flux_array(fluid, p0, T0_or_state, p_back) -> np.ndarray:
    """Convenience (numpy) mass flux [kg/m2/s].

    Args: fluid: expander_sim.fluids.Fluid; p0 [Pa]; T0_or_state: upstream temperature T0 [K]
    (single phase) or a state dict with "h" [J/kg] and "s" [J/kg/K] (e.g. from Fluid.state_px for wet
    inlets); p_back [Pa]. Arrays broadcast. Returns the G array. Reference: as mass_flux.
    """
    if isinstance(T0_or_state, dict):
        h0, s0 = T0_or_state["h"], T0_or_state["s"]
    else:
        p0b, T0 = np.broadcast_arrays(np.asarray(p0, float), np.asarray(T0_or_state, float))
        st = fluid.state_pT(p0b, T0)
        h0, s0 = st["h"], st["s"]
    return mass_flux_states(fluid, p0, h0, s0, p_back)


def mass_flux_states(fluid, p0, h0, s0, p_back) -> np.ndarray:
    """Vectorised mass_flux [kg/m2/s] over arrays p0 [Pa], h0 [J/kg], s0 [J/kg/K], p_back [Pa]."""
    p0, h0, s0, p_back = np.broadcast_arrays(*(np.asarray(a, float) for a in (p0, h0, s0, p_back)))
    return _flux_vec(fluid.table, p0.ravel(), h0.ravel(), s0.ravel(), p_back.ravel()).reshape(p0.shape)


@njit(cache=True, fastmath=False)
def _flux_vec(tab, p0, h0, s0, pb):
    out = np.empty(p0.shape[0])
    for k in range(p0.shape[0]):
        out[k] = mass_flux(tab, p0[k], h0[k], s0[k], pb[k])
    return out
