"""Numba interpolation kernels over the real-fluid property tables.

Table layout (built by :mod:`expander_sim.fluids.build`, reference EOS: CoolProp HEOS, Bell et al. 2014,
Ind. Eng. Chem. Res. 53(6) 2498-2508, DOI 10.1021/ie4033999; IAPWS-95 for water):

* (rho, u) table: the ln(rho) axis is cut into *blocks* where the shape of the domain changes (e.g. where
  the vapour side of the saturation line leaves the table). Inside a block every density column is cut
  into one or two *segments* by smooth boundary curves u_k(ln rho) (the saturation line, an isotherm, an
  isentrope). A segment is a *patch*: a uniform grid in (ln rho, t) with t = (u - u_k)/(u_k+1 - u_k) in
  [0, 1]. Grid lines thus follow the saturation line, so no cell straddles the kink of the properties
  there (a plain (ln rho, u) grid stalls near 2e-3 relative error next to the saturation line).
* (p, s) table: the same construction on (ln p, s), cut at s_l(p), s_v(p).
* Single-phase patches place their nodes uniformly in sqrt(t), clustering them at the saturation line
  where the properties curve most; wet patches are uniform in t.
* Each patch stores, per quantity, f, df/dx, df/dy, d2f/dxdy at the nodes (from tensor cubic splines), so a
  lookup is a bicubic Hermite patch evaluation -- C1, fourth-order accurate.
* 1-D saturation curves in ln p and in T are cubic Hermite tables too.

Every kernel clamps its input to the table and reports status 1 instead of returning NaN.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

# quantities of the (rho, u) patches
RU_LNP = 0
RU_T = 1
RU_S = 2
RU_A = 3
RU_X = 4
RU_NQ = 5
# quantities of the (p, s) patches
PS_LNRHO = 0
PS_H = 1
PS_T = 2
PS_RSTAR = 3
PS_NQ = 4
# columns of ru_blk / ps_blk
B_X0 = 0
B_DX = 1
B_NSEG = 2
B_PATCH = 3
B_WET = 5
B_NCOL = 7
# saturation curves vs ln p
SP_T = 0
SP_VL = 1
SP_VV = 2
SP_HL = 3
SP_HV = 4
SP_SL = 5
SP_SV = 6
SP_NQ = 7
# saturation curves vs T
ST_LNP = 0
ST_VL = 1
ST_VV = 2
ST_UL = 3
ST_UV = 4
ST_SL = 5
ST_SV = 6
ST_NQ = 7


class FluidTable(NamedTuple):
    """All arrays of one fluid's tables; passed as the first argument of every kernel.

    Shapes: nb blocks, NR x NT nodes per (rho, u) patch, NP x NS per (p, s) patch, n1 nodes per 1-D curve.
    The last axis of size 4 holds (f, df/dx, df/dy, d2f/dxdy); of size 2, (f, df/dx).
    """

    ru_blk: np.ndarray      # [nb, 7] per block: ln rho [kg/m3] of its first column, column spacing,
    #                         number of segments (1/2), patch of segment 0 and 1, wet flag of segment
    #                         0 and 1. Packed in one array because every array read from the tuple costs
    #                         a refcount increment/decrement pair (~15 ns) inside the kernels.
    ru_bnd: np.ndarray      # [nb, 3, NR, 2] segment boundaries u [J/kg]
    ru_F: np.ndarray        # [npatch, RU_NQ, NR, NT, 4]
    ru_lrmax: float         # ln rho at the last column
    ps_blk: np.ndarray      # [nbp, 7] as ru_blk, on ln(p [Pa])
    ps_bnd: np.ndarray      # [nbp, 3, NP, 2] boundaries s [J/kg/K]
    ps_F: np.ndarray        # [npatch_ps, PS_NQ, NP, NS, 4]
    ps_lpmax: float
    sp_x0: float            # saturation vs ln p: first node
    sp_dx: float
    sp_F: np.ndarray        # [SP_NQ, n1, 2]
    st_x0: float            # saturation vs T [K]: first node
    st_dx: float
    st_F: np.ndarray        # [ST_NQ, n1, 2]
    has_dome: int           # 1 if the wet region is tabulated
    p_lo: float             # [Pa] lowest tabulated pressure of the (p, s) table
    p_hi: float             # [Pa] highest
    p_dome: float           # [Pa] highest tabulated saturation pressure
    T_lo: float             # [K] saturation temperature at p_lo
    T_dome: float           # [K] saturation temperature at p_dome
    T_max: float            # [K]
    s_A: float              # [J/kg/K] entropy of the isentrope bounding the gas block (gas mode)
    T_crit: float           # [K]
    p_crit: float           # [Pa]


@njit(cache=True, fastmath=False, inline="always")
def _hweights(t, d):
    """Cubic Hermite weights on the unit interval; derivative weights scaled by the node spacing d."""
    t2 = t * t
    t3 = t2 * t
    return (2.0 * t3 - 3.0 * t2 + 1.0, -2.0 * t3 + 3.0 * t2, (t3 - 2.0 * t2 + t) * d, (t3 - t2) * d)


@njit(cache=True, fastmath=False, inline="always")
def _locate(x, x0, dx, n):
    """Cell index and local coordinate of x on a uniform grid of n nodes (x already clamped)."""
    f = (x - x0) / dx
    i = int(np.floor(f))
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    return i, f - i


@njit(cache=True, fastmath=False, inline="always")
def _curve3(arr, b, k, i, w0, w1, d0, d1):
    """1-D Hermite value of boundary curve k of block b in cell i."""
    return w0 * arr[b, k, i, 0] + d0 * arr[b, k, i, 1] + w1 * arr[b, k, i + 1, 0] + d1 * arr[b, k, i + 1, 1]


@njit(cache=True, fastmath=False, inline="always")
def _curve2(arr, q, i, w0, w1, d0, d1):
    """1-D Hermite value of curve q in cell i."""
    return w0 * arr[q, i, 0] + d0 * arr[q, i, 1] + w1 * arr[q, i + 1, 0] + d1 * arr[q, i + 1, 1]


@njit(cache=True, fastmath=False, inline="always")
def _patch(F, pt, q, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1):
    """Bicubic Hermite value of quantity q of patch pt in cell (i, j)."""
    r0 = (wy0 * F[pt, q, i, j, 0] + dy0 * F[pt, q, i, j, 2]
          + wy1 * F[pt, q, i, j + 1, 0] + dy1 * F[pt, q, i, j + 1, 2])
    r0x = (wy0 * F[pt, q, i, j, 1] + dy0 * F[pt, q, i, j, 3]
           + wy1 * F[pt, q, i, j + 1, 1] + dy1 * F[pt, q, i, j + 1, 3])
    r1 = (wy0 * F[pt, q, i + 1, j, 0] + dy0 * F[pt, q, i + 1, j, 2]
          + wy1 * F[pt, q, i + 1, j + 1, 0] + dy1 * F[pt, q, i + 1, j + 1, 2])
    r1x = (wy0 * F[pt, q, i + 1, j, 1] + dy0 * F[pt, q, i + 1, j, 3]
           + wy1 * F[pt, q, i + 1, j + 1, 1] + dy1 * F[pt, q, i + 1, j + 1, 3])
    return wx0 * r0 + dx0 * r0x + wx1 * r1 + dx1 * r1x


@njit(cache=True, fastmath=False, inline="always")
def _segment(blk, bnd, xmax, n, x, y):
    """Shared block/segment search of both tables.

    x: ln rho (or ln p), y: u (or s). Returns the clamped x, y, block, cell i, the x weights, the patch
    and wet flag of the segment, its normalised coordinate t, and status (1 = input was clamped).
    """
    st = 0
    if not (x >= blk[0, B_X0]):
        x = blk[0, B_X0]
        st = 1
    if not (x <= xmax):
        x = xmax
        st = 1
    nb = blk.shape[0]
    b = 0
    while b < nb - 1 and x >= blk[b + 1, B_X0]:
        b += 1
    dx = blk[b, B_DX]
    i, tx = _locate(x, blk[b, B_X0], dx, n)
    wx0, wx1, dx0, dx1 = _hweights(tx, dx)
    ns = int(blk[b, B_NSEG])
    lo = _curve3(bnd, b, 0, i, wx0, wx1, dx0, dx1)
    top = _curve3(bnd, b, ns, i, wx0, wx1, dx0, dx1)
    if not (y >= lo):
        y = lo
        st = 1
    if not (y <= top):
        y = top
        st = 1
    seg = 0
    hi = top
    if ns == 2:
        mid = _curve3(bnd, b, 1, i, wx0, wx1, dx0, dx1)
        if y > mid:
            seg = 1
            lo = mid
        else:
            hi = mid
    w = hi - lo
    t = 0.0
    # a segment collapses to zero width where it is born (first column of a block)
    if w > 1e-13 * (abs(hi) + abs(lo)) and w > 0.0:
        t = (y - lo) / w
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    pt = int(blk[b, B_PATCH + seg])
    wet = blk[b, B_WET + seg] > 0.5
    return x, y, i, wx0, wx1, dx0, dx1, pt, wet, t, st


@njit(cache=True, fastmath=False, inline="always")
def ru_core(blk, bnd, F, lrmax, rho, u):
    """:func:`props_rho_u` on unpacked table arrays (for callers that take them out of the table once)."""
    lr = np.log(rho) if rho > 0.0 else -1e300
    lr, u, i, wx0, wx1, dx0, dx1, pt, wet, t, st = _segment(blk, bnd, lrmax, F.shape[2], lr, u)
    if not wet:
        t = np.sqrt(t)  # single-phase nodes are uniform in sqrt(t) (clustered at the saturation line)
    nt = F.shape[3]
    dy = 1.0 / (nt - 1)
    j, ty = _locate(t, 0.0, dy, nt)
    wy0, wy1, dy0, dy1 = _hweights(ty, dy)
    p = np.exp(_patch(F, pt, RU_LNP, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1))
    T = _patch(F, pt, RU_T, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
    s = _patch(F, pt, RU_S, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
    a = _patch(F, pt, RU_A, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
    x = -1.0
    if wet:
        x = _patch(F, pt, RU_X, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
        if x < 0.0:
            x = 0.0
        elif x > 1.0:
            x = 1.0
    if st == 1:
        rho = np.exp(lr)
    h = u + p / rho
    return p, T, x, h, s, a, st


@njit(cache=True, fastmath=False, inline="always")
def props_rho_u(tab, rho, u):
    """State from density and specific internal energy.

    Args: tab (FluidTable), rho [kg/m3], u [J/kg].
    Returns (p [Pa], T [K], x [-] (0..1 wet, -1.0 single phase), h [J/kg], s [J/kg/K],
    a [m/s] (homogeneous-equilibrium sound speed in the wet region), status (0 inside, 1 clamped to the
    table edge)). Reference: CoolProp HEOS (Bell et al. 2014, DOI 10.1021/ie4033999), IAPWS-95 for water.
    """
    return ru_core(tab.ru_blk, tab.ru_bnd, tab.ru_F, tab.ru_lrmax, rho, u)


@njit(cache=True, fastmath=False, inline="always")
def _sat_p_weights(x0, dx, n, lp):
    """Cell and Hermite weights on the saturation-vs-ln p curves (lp clamped to their range)."""
    top = x0 + dx * (n - 1)
    if lp < x0:
        lp = x0
    elif lp > top:
        lp = top
    i, tx = _locate(lp, x0, dx, n)
    w0, w1, d0, d1 = _hweights(tx, dx)
    return i, w0, w1, d0, d1


@njit(cache=True, fastmath=False, inline="always")
def ps_core(blk, bnd, F, S, xmax, sx0, sdx, p, s, mode):
    """(p, s) lookup on unpacked table arrays (see ps_all).

    mode (a compile-time constant at every call site, so the unused branches fold away):
    0 rho, h, T; 1 rho, h, T, r*; 2 h, r* only; 3 rho, h only. Skipped outputs are returned as 0 (r*: 1).
    """
    lp = np.log(p) if p > 0.0 else -1e300
    lp, s, i, wx0, wx1, dx0, dx1, pt, wet, t, st = _segment(blk, bnd, xmax, F.shape[2], lp, s)
    n_s = F.shape[3]
    dy = 1.0 / (n_s - 1)
    # single-phase nodes are uniform in sqrt(t); wet ones uniform in t = quality
    j, ty = _locate(t if wet else np.sqrt(t), 0.0, dy, n_s)
    wy0, wy1, dy0, dy1 = _hweights(ty, dy)
    rstar = 1.0
    rho = 0.0
    T = 0.0
    if mode == 1 or mode == 2:
        rstar = _patch(F, pt, PS_RSTAR, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
    if wet:
        # wet: v and h are exactly linear in the quality x = t at fixed p, so use the 1-D curves
        k, w0, w1, d0, d1 = _sat_p_weights(sx0, sdx, S.shape[1], lp)
        hl = _curve2(S, SP_HL, k, w0, w1, d0, d1)
        hv = _curve2(S, SP_HV, k, w0, w1, d0, d1)
        h = hl + t * (hv - hl)
        if mode != 2:
            vl = _curve2(S, SP_VL, k, w0, w1, d0, d1)
            vv = _curve2(S, SP_VV, k, w0, w1, d0, d1)
            rho = 1.0 / (vl + t * (vv - vl))
        if mode <= 1:
            T = _curve2(S, SP_T, k, w0, w1, d0, d1)
        x = t
    else:
        h = _patch(F, pt, PS_H, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
        if mode != 2:
            rho = np.exp(_patch(F, pt, PS_LNRHO, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1))
        if mode <= 1:
            T = _patch(F, pt, PS_T, i, j, wx0, wx1, dx0, dx1, wy0, wy1, dy0, dy1)
        x = -1.0
    return rho, h, T, x, rstar, st


@njit(cache=True, fastmath=False, inline="always")
def ps_all(tab, p, s):
    """(p, s) lookup returning everything the nozzle needs.

    Args: p [Pa], s [J/kg/K]. Returns (rho [kg/m3], h [J/kg], T [K], x [-] (-1 single phase),
    rstar [-] critical (choking) pressure ratio of an isentropic HEM nozzle fed at (p, s), status).
    """
    return ps_core(tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F, tab.ps_lpmax, tab.sp_x0, tab.sp_dx, p, s, 1)


@njit(cache=True, fastmath=False)
def ps_all_called(tab, p, s):
    """:func:`ps_all` as a called kernel, not inlined: for the kernels outside the solver's right-hand side
    (the table build's choking search, Fluid's vector lookups), which call it several times each. Every
    inlined copy of a lookup costs seconds of compile time on a fresh install; the numbers are the same."""
    return ps_all(tab, p, s)


@njit(cache=True, fastmath=False, inline="always")
def props_p_s(tab, p, s):
    """Density and enthalpy from pressure and entropy (isentropic expansions, nozzle throat).

    Args: tab (FluidTable), p [Pa], s [J/kg/K]. Returns (rho [kg/m3], h [J/kg], status 0/1).
    Wet states are homogeneous-equilibrium mixtures. Reference: CoolProp HEOS (Bell et al. 2014).
    """
    rho, h, T, x, rstar, st = ps_core(tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F, tab.ps_lpmax, tab.sp_x0,
                                      tab.sp_dx, p, s, 3)
    return rho, h, st


@njit(cache=True, fastmath=False)
def sat_of_p(tab, p):
    """Saturation state at pressure p [Pa]: (T [K], v_l, v_v [m3/kg], h_l, h_v [J/kg], s_l, s_v [J/kg/K],
    status 0/1)."""
    lp = np.log(p) if p > 0.0 else -1e300
    st = 0
    S = tab.sp_F
    n = S.shape[1]
    if not (lp >= tab.sp_x0 and lp <= tab.sp_x0 + tab.sp_dx * (n - 1)):
        st = 1
    k, w0, w1, d0, d1 = _sat_p_weights(tab.sp_x0, tab.sp_dx, n, lp)
    return (_curve2(S, SP_T, k, w0, w1, d0, d1), _curve2(S, SP_VL, k, w0, w1, d0, d1),
            _curve2(S, SP_VV, k, w0, w1, d0, d1), _curve2(S, SP_HL, k, w0, w1, d0, d1),
            _curve2(S, SP_HV, k, w0, w1, d0, d1), _curve2(S, SP_SL, k, w0, w1, d0, d1),
            _curve2(S, SP_SV, k, w0, w1, d0, d1), st)


@njit(cache=True, fastmath=False)
def psat_of_T(tab, T):
    """Saturation pressure [Pa] at T [K] and status 0/1 (clamped outside the tabulated curve)."""
    n = tab.st_F.shape[1]
    top = tab.st_x0 + tab.st_dx * (n - 1)
    st = 0
    if not (T >= tab.st_x0):
        T = tab.st_x0
        st = 1
    if not (T <= top):
        T = top
        st = 1
    i, tx = _locate(T, tab.st_x0, tab.st_dx, n)
    w0, w1, d0, d1 = _hweights(tx, tab.st_dx)
    return np.exp(_curve2(tab.st_F, ST_LNP, i, w0, w1, d0, d1)), st
