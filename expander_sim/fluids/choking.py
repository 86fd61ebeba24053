"""The choking pressure ratio of the isentropic (HEM) nozzle, found with the fluid's own table at build
time and stored in it, so that the nozzle kernel (:mod:`expander_sim.flow.nozzle`) is consistent with
its own property lookups."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import B_DX, B_NSEG, B_PATCH, B_WET, B_X0, PS_RSTAR, FluidTable, ps_all_called

_GOLD = 0.6180339887498949  # 1 / golden ratio


@njit(cache=True, fastmath=False)
def _flux_at(tab, s0, hu, lpt):
    rt, ht, Tt, xt, rs, st = ps_all_called(tab, np.exp(lpt), s0)
    dh = hu - ht
    if not (dh > 0.0):
        return 0.0
    return rt * np.sqrt(2.0 * dh)


@njit(cache=True, fastmath=False)
def critical_ratio(tab, p0, s0):
    """Choking pressure ratio r* = p_t/p0 maximising the isentropic (HEM) mass flux [-].

    Args: tab: FluidTable; p0 [Pa], s0 [J/kg/K]: 1-D arrays. Golden-section search in ln p_t over
    [ln p_lo, ln p0] of the table (G(p_t) is unimodal); where the maximum lies below the table, r* is the
    ratio at the table edge. Used at build time to tabulate r*(p0, s0); see mass_flux.
    """
    out = np.empty(p0.shape[0])
    lmin = tab.ps_blk[0, 0]
    for k in range(p0.shape[0]):
        lp0 = np.log(p0[k])
        if lp0 - lmin < 1e-9:
            out[k] = 1.0
            continue
        rho0, hu, T0, x0, rs, st = ps_all_called(tab, p0[k], s0[k])
        a = lmin
        b = lp0
        c = b - _GOLD * (b - a)
        d = a + _GOLD * (b - a)
        fc = _flux_at(tab, s0[k], hu, c)
        fd = _flux_at(tab, s0[k], hu, d)
        for _ in range(60):
            if fc > fd:
                b = d
                d = c
                fd = fc
                c = b - _GOLD * (b - a)
                fc = _flux_at(tab, s0[k], hu, c)
            else:
                a = c
                c = d
                fc = fd
                d = a + _GOLD * (b - a)
                fd = _flux_at(tab, s0[k], hu, d)
            if b - a < 1e-12:
                break
        out[k] = np.exp(0.5 * (a + b) - lp0)
    return out


def fill_rstar(tab: FluidTable, node_t, hermite_2d) -> None:
    """Tabulate the choking pressure ratio r*(p0, s0) at every (p, s) node, in place.

    r* maximises the HEM mass flux G(p_t) = rho(p_t, s0) sqrt(2 (h(p0, s0) - h(p_t, s0))) (e.g. Henry &
    Fauske 1971, J. Heat Transfer 93(2) 179-187), found with the table itself so that the nozzle kernel
    is consistent with its own property lookups.
    """
    F = tab.ps_F
    n_p, n_s = F.shape[2], F.shape[3]
    blk = tab.ps_blk
    for ib in range(blk.shape[0]):
        lp = blk[ib, B_X0] + blk[ib, B_DX] * np.arange(n_p)
        for sg in range(int(blk[ib, B_NSEG])):
            pt = int(blk[ib, B_PATCH + sg])
            lo = tab.ps_bnd[ib, sg, :, 0]
            hi = tab.ps_bnd[ib, sg + 1, :, 0]
            ts = node_t(n_s, int(blk[ib, B_WET + sg]))
            S = lo[:, None] + ts[None, :] * (hi - lo)[:, None]
            P = np.exp(lp)[:, None] * np.ones_like(S)
            R = critical_ratio(tab, P.ravel(), S.ravel()).reshape(S.shape)
            F[pt, PS_RSTAR] = hermite_2d(R, blk[ib, B_DX], 1.0 / (n_s - 1))
