"""Compiled chamber kernel: the right-hand side of mass and energy for N chambers.

Each chamber is a 0-D control volume with uniform state (density, specific internal energy) whose
pressure, temperature and quality come from the real-fluid table, so wet steam is handled by equilibrium
thermodynamics. Conservation in crank angle theta [rad] at shaft speed omega [rad/s]:

    dm_i/dtheta = (sum mdot_in - sum mdot_out - mdot_cond) / omega
    dU_i/dtheta = (sum mdot_in h0_up - sum mdot_out h_i + Q_i - mdot_cond h_cond) / omega - p_i dV_i/dtheta

(e.g. Heywood, Internal Combustion Engine Fundamentals, 1988, sec. 14.4; Bell et al., PDSim,
Int. J. Refrig. 2012). Flow paths use the real-fluid isentropic nozzle of :mod:`expander_sim.flow.nozzle`
from the upstream stagnation state; the direction follows the pressure difference.

The state vector ``y`` (chamber mass, energy and film, then the path integrals) and the columns of the
chamber-state rows are laid out in :mod:`expander_sim.solver.state`; this module addresses them only
through its names.

The integrators over one machine cycle are in :mod:`.explicit` (Dormand-Prince 5(4)) and :mod:`.stiff`
(Kaps-Rentrop 4(3)), sharing the step control of :mod:`.steps`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..flow.nozzle import throat_flux_arrays, upstream_state_arrays
from ..fluids.kernels import ru_core
from ..jit_options import NO_REFCOUNT
# Numba keys the disk cache of rhs / rhs_part on this file alone: a change of the wall hook it inlines
# (losses/wall.py), the nozzle or the property kernels reaches it only when this file changes too (last: the
# wall area that exchanges nothing, losses.wall.P_A_ADIA); the integrators' files say the same of theirs
from ..losses.wall import wall_exchange
from .state import (COL_A_WALL, COL_DV, COL_H, COL_P, COL_RHO, COL_S, COL_T, COL_V, COL_X, i_energy,
                    i_film, i_film_enthalpy, i_heat, i_mass, i_path_back, i_path_enthalpy, i_path_mass, i_work)


class MachineArrays(NamedTuple):
    """One operating point of a machine as the kernel sees it (all SI)."""

    cycle: float            # length of one machine cycle [rad of shaft]
    omega: float            # shaft speed [rad/s]
    V: np.ndarray           # (n_ch, n_grid) chamber volume [m3]
    dV: np.ndarray          # (n_ch, n_grid) dV/dtheta [m3/rad]
    A_wall: np.ndarray      # (n_ch, n_grid) wall area [m2]
    path_a: np.ndarray      # (n_paths,) int64 node index of end a
    path_b: np.ndarray      # (n_paths,) int64 node index of end b
    CA: np.ndarray          # (n_paths, n_grid) effective area Cd*A [m2]
    res_p: np.ndarray       # (n_res,) reservoir pressure [Pa]
    res_h: np.ndarray       # (n_res,) reservoir enthalpy [J/kg]
    res_s: np.ndarray       # (n_res,) reservoir entropy [J/kg/K]
    heat_model: np.ndarray  # (n_ch,) int64 wall model number
    heat_par: np.ndarray    # (n_ch, N_PAR) wall model parameters
    # the angle one integration covers [rad]: 0 = the cycle; cycle / n for a machine whose n chambers repeat
    # every cycle / n (solver/symmetry.py: the steady state from one window and a relabelling)
    span: float = 0.0
    # angles [rad] in [0, cycle), sorted, where a path opens or closes (solver.steps.event_angles): the steps
    # land on them. Empty: none (the steps are then bounded by the largest step only)
    events: np.ndarray = np.zeros(0)


# Below this relative pressure difference the orifice flow is linearised in dp. The isentropic mass flux
# grows like sqrt(dp), whose infinite slope at dp = 0 makes any explicit integrator chatter around
# pressure equilibrium (a port wide open to a reservoir); the linear tail keeps the flux continuous and
# changes the cycle figures by far less than the solver tolerance (tests/test_solver.py).
DP_LINEAR = 2e-3

@njit(cache=True, inline="always")
def _grid_cell(n, cycle, theta):
    """Cell ``j`` (next node ``j1``, periodic), local coordinate and spacing of ``theta`` on the periodic
    grid of ``n`` nodes over ``cycle``."""
    h = cycle / n
    t = theta % cycle
    j = int(t / h)
    if j >= n:
        j = n - 1
    s = t / h - j
    j1 = j + 1 if j + 1 < n else 0
    return j, j1, s, h


@njit(cache=True, inline="always")
def _volume(V, dV, cycle, i, theta):
    """Volume [m3] and dV/dtheta [m3/rad] of chamber ``i`` by cubic Hermite interpolation of the sampled
    grids ``V``, ``dV`` (n_ch, n_grid)."""
    j, j1, s, h = _grid_cell(V.shape[1], cycle, theta)
    v0, v1 = V[i, j], V[i, j1]
    d0, d1 = dV[i, j] * h, dV[i, j1] * h
    s2 = s * s
    s3 = s2 * s
    v = (2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * d1
    dv = ((6 * s2 - 6 * s) * v0 + (3 * s2 - 4 * s + 1) * d0 + (-6 * s2 + 6 * s) * v1 + (3 * s2 - 2 * s) * d1) / h
    return v, dv


@njit(cache=True, inline="always")
def _row_linear(A, r, cycle, theta):
    """Periodic linear interpolation of row ``r`` of the sampled array ``A`` (read in place: a row view
    would cost a reference-count pair)."""
    j, j1, s, h = _grid_cell(A.shape[1], cycle, theta)
    return A[r, j] * (1.0 - s) + A[r, j1] * s


@njit(cache=True, inline="always")
def chamber_states(tab, mach, theta, y, st, only):
    """Fill ``st`` (n_ch, N_COL), columns named in :mod:`.state`, for every chamber (``only`` < 0) or for
    chamber ``only`` alone. Returns the worst table status."""
    # arrays out of the tuples once, not per chamber (each tuple read is a reference-count pair)
    V, dV, A_wall, cycle = mach.V, mach.dV, mach.A_wall, mach.cycle
    ru_blk, ru_bnd, ru_F, ru_lrmax = tab.ru_blk, tab.ru_bnd, tab.ru_F, tab.ru_lrmax
    n = V.shape[0]
    status = 0
    for i in range(n):
        if only >= 0 and i != only:
            continue
        v, dv = _volume(V, dV, cycle, i, theta)
        m = y[i_mass(n, i)]
        rho = m / v
        u = y[i_energy(n, i)] / m
        p, T, x, h, s, a, stat = ru_core(ru_blk, ru_bnd, ru_F, ru_lrmax, rho, u)
        if stat > status:
            status = stat
        st[i, COL_P] = p
        st[i, COL_T] = T
        st[i, COL_X] = x
        st[i, COL_H] = h
        st[i, COL_S] = s
        st[i, COL_RHO] = rho
        st[i, COL_V] = v
        st[i, COL_DV] = dv
        st[i, COL_A_WALL] = _row_linear(A_wall, i, cycle, theta)
    return status


# Columns of the per-node flow cache ``nodes`` (n_ch + n_res, NC_N): the parts of the nozzle flux that
# depend on the upstream node only, filled on first use. A chamber feeds several paths (exhaust and the
# leakage gaps on both sides), and a choked path's flux depends on its upstream state only, so one
# right-hand side needs far fewer (p, s) lookups than two per open path. NaN marks "not yet computed";
# the chamber rows are cleared by every right-hand side, the reservoir rows (constant states) only when
# an integrator allocates the array (:func:`new_node_cache`). The cached values are the very numbers the
# uncached nozzle computes, so the answers are unchanged bit for bit.
NC_HU = 0       # h(p0, s0) [J/kg] from the (p, s) table
NC_RSTAR = 1    # critical pressure ratio r* [-]
NC_CHOKED = 2   # choked mass flux [kg/m2/s] (throat at r* p0)
NC_TAIL = 3     # mass flux at the linear tail's anchor p0 (1 - DP_LINEAR) [kg/m2/s]
# A chamber's wall exchange (losses.wall.wall_exchange) depends on its own state and film only: kept in
# the same rows (always written, never read by :func:`rhs`) for :func:`rhs_part`
NC_Q = 4        # heat flow from the wall into the gas [W]
NC_MC = 5       # condensation rate [kg/s]
NC_HC = 6       # specific enthalpy of the condensing mass [J/kg]
NC_HF = 7       # specific enthalpy of the film [J/kg]
# A node often feeds two paths into the same node (a port and a leakage gap beside it, both into the exhaust
# reservoir; a supply valve and its seat leakage): the same unchoked flux twice. Kept for the last back
# pressure met (NaN never equals it).
NC_PBACK = 8    # back pressure of the last unchoked flux [Pa]
NC_GBACK = 9    # that mass flux [kg/m2/s]
NC_N = 10


@njit(cache=True)
def new_node_cache(mach):
    """The node flow cache of an integrator run on ``mach`` (all entries not yet computed)."""
    return np.full((mach.V.shape[0] + mach.res_p.shape[0], NC_N), np.nan)


@njit(cache=True, inline="always")
def _end_state(st, res_p, res_h, res_s, n, node):
    """Pressure, specific enthalpy and entropy of one end of a path: chamber ``node`` (< n) or reservoir."""
    if node < n:
        return st[node, COL_P], st[node, COL_H], st[node, COL_S]
    return res_p[node - n], res_h[node - n], res_s[node - n]


@njit(cache=True, inline="always")
def _path_flow(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, CA, path_a, path_b, res_p, res_h, res_s,
               cycle, n, k, theta, st, nodes):
    """Mass flow a -> b [kg/s] and the enthalpy flow it carries [W] through path ``k``, on the arrays of
    the (p, s) table and of the machine (taken out of the tuples once per right-hand side by
    :func:`rhs_part`: a tuple read per path is a reference-count pair each)."""
    ca = _row_linear(CA, k, cycle, theta)
    if ca <= 0.0:
        return 0.0, 0.0
    a = path_a[k]
    b = path_b[k]
    pa, ha, sa = _end_state(st, res_p, res_h, res_s, n, a)
    pb, hb, sb = _end_state(st, res_p, res_h, res_s, n, b)
    # one call site of the (inlined) nozzle: upstream state and sign first
    sign = 1.0
    up = a
    if pa < pb:
        sign = -1.0
        pa, pb = pb, pa
        ha, sa = hb, sb
        up = b
    md = sign * ca * _regular_flux_arrays(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, nodes, up, pa, sa, pb)
    return md, md * ha


@njit(cache=True, inline="always")
def _regular_flux(tab, nodes, up, p_up, s_up, p_down):
    """Nozzle mass flux [kg/m2/s] from node ``up`` with the linear tail below DP_LINEAR (see the constant)."""
    return _regular_flux_arrays(tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F, tab.ps_lpmax, tab.sp_x0, tab.sp_dx,
                                nodes, up, p_up, s_up, p_down)


@njit(cache=True, inline="always")
def _regular_flux_arrays(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, nodes, up, p_up, s_up, p_down):
    """:func:`_regular_flux` on the (p, s) table's arrays.

    One call site of :func:`_node_flux` (and there of each table lookup): every inlined copy of a lookup
    costs compile time on a fresh install."""
    r = 1.0 - p_down / p_up
    tail = r < DP_LINEAR
    if tail:
        g = nodes[up, NC_TAIL]
        if g == g:
            return (r / DP_LINEAR) * g
        p_down = p_up * (1.0 - DP_LINEAR)
    g = _node_flux(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, nodes, up, p_up, s_up, p_down)
    if tail:
        nodes[up, NC_TAIL] = g
        return (r / DP_LINEAR) * g
    return g


@njit(cache=True, inline="always")
def _node_flux(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, nodes, up, p0, s0, p_back):
    """:func:`expander_sim.flow.nozzle.mass_flux` from node ``up`` (state p0, s0), its upstream half and
    choked value taken from the node cache."""
    if not (p_back < p0):
        return 0.0
    hu = nodes[up, NC_HU]
    rstar = nodes[up, NC_RSTAR]
    if not (hu == hu):
        hu, rstar = upstream_state_arrays(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, p0, s0)
        nodes[up, NC_HU] = hu
        nodes[up, NC_RSTAR] = rstar
    pt = rstar * p0
    choked = not (p_back > pt)
    if choked:
        g = nodes[up, NC_CHOKED]
        if g == g:
            return g
    else:
        if nodes[up, NC_PBACK] == p_back:
            return nodes[up, NC_GBACK]
        pt = p_back
    g = throat_flux_arrays(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, hu, pt, s0)
    if choked:
        nodes[up, NC_CHOKED] = g
    else:
        nodes[up, NC_PBACK] = p_back
        nodes[up, NC_GBACK] = g
    return g


@njit(**NO_REFCOUNT)
def rhs(tab, mach, theta, y, f, st, flows, nodes):
    """dy/dtheta of the state vector (layout in the module docstring). Returns the table status.

    ``st`` (n_ch, N_COL), ``flows`` (n_paths,) and ``nodes`` (:func:`new_node_cache`) are work arrays."""
    # typed, not literal, "every chamber" arguments: Numba compiles rhs_part once, for this call and the stiff
    # Jacobian's one-chamber calls alike. Literal -1 and False made it a second specialisation with those
    # branches folded away: 2-5 % less time a right-hand side, 30-47 s more compile on a fresh install
    return rhs_part(tab, mach, theta, y, f, st, flows, nodes, np.int64(-1), np.bool_(False))


@njit(cache=True, inline="always")
def _upstream_h(st, res_p, res_h, res_s, n, a, b):
    """Specific enthalpy [J/kg] of the upstream end of the path a -> b (as :func:`_path_flow` picks it)."""
    pa, ha, sa = _end_state(st, res_p, res_h, res_s, n, a)
    pb, hb, sb = _end_state(st, res_p, res_h, res_s, n, b)
    if pa < pb:
        return hb
    return ha


@njit(**NO_REFCOUNT)
def rhs_part(tab, mach, theta, y, f, st, flows, nodes, only, film_only):
    """:func:`rhs` (``only`` < 0), or the same right-hand side at a state ``y`` that differs from the one
    ``st``, ``flows`` and ``nodes`` were last filled at (by :func:`rhs`, same ``theta``) in chamber ``only``
    alone: only that chamber's state, the paths that touch it and its wall exchange are evaluated again
    (with ``film_only`` its film alone differs: its wall exchange only). Every number is the one a full
    :func:`rhs` gives, bit for bit (the parts taken over were computed from the same inputs): the finite-
    difference Jacobian of the stiff integrator perturbs one chamber per column."""
    n = mach.V.shape[0]
    k = mach.CA.shape[0]
    status = 0
    if not film_only:
        status = chamber_states(tab, mach, theta, y, st, only)
        for i in range(n):
            if only < 0 or i == only:
                for c in range(NC_N):
                    nodes[i, c] = np.nan  # new chamber states: their cached flow parts are stale
    # the arrays out of the tuples once per call: a tuple read inside the loops below is a reference-count
    # increment/decrement pair per path and chamber (more than half of a Wankel right-hand side)
    om, cycle = mach.omega, mach.cycle
    CA, path_a, path_b = mach.CA, mach.path_a, mach.path_b
    res_p, res_h, res_s = mach.res_p, mach.res_h, mach.res_s
    heat_model, heat_par = mach.heat_model, mach.heat_par
    ps_blk, ps_bnd, ps_F, sp_F = tab.ps_blk, tab.ps_bnd, tab.ps_F, tab.sp_F
    ps_lpmax, sp_x0, sp_dx = tab.ps_lpmax, tab.sp_x0, tab.sp_dx
    for i in range(f.shape[0]):
        f[i] = 0.0
    for j in range(k):
        a = path_a[j]
        b = path_b[j]
        if only < 0 or ((a == only or b == only) and not film_only):
            md, hd = _path_flow(ps_blk, ps_bnd, ps_F, sp_F, ps_lpmax, sp_x0, sp_dx, CA, path_a, path_b,
                                res_p, res_h, res_s, cycle, n, j, theta, st, nodes)
            flows[j] = md
        else:
            md = flows[j]
            hd = md * _upstream_h(st, res_p, res_h, res_s, n, a, b)
        if a < n:
            f[i_mass(n, a)] -= md / om
            f[i_energy(n, a)] -= hd / om
        if b < n:
            f[i_mass(n, b)] += md / om
            f[i_energy(n, b)] += hd / om
        f[i_path_mass(n, k, j)] = md / om
        f[i_path_enthalpy(n, k, j)] = hd / om
        f[i_path_back(n, k, j)] = -md / om if md < 0.0 else 0.0
    for i in range(n):
        if only < 0 or i == only:
            q, mc, hc, hf = wall_exchange(heat_model[i], heat_par[i], st[i, COL_P], st[i, COL_T],
                                          st[i, COL_X], st[i, COL_H], st[i, COL_RHO], st[i, COL_V],
                                          st[i, COL_A_WALL], om, y[i_film(n, i)])
            nodes[i, NC_Q] = q
            nodes[i, NC_MC] = mc
            nodes[i, NC_HC] = hc
            nodes[i, NC_HF] = hf
        else:
            q, mc, hc, hf = nodes[i, NC_Q], nodes[i, NC_MC], nodes[i, NC_HC], nodes[i, NC_HF]
        pdv = st[i, COL_P] * st[i, COL_DV]
        f[i_mass(n, i)] -= mc / om
        f[i_energy(n, i)] += (q - mc * hc) / om - pdv
        f[i_film(n, i)] = mc / om
        f[i_work(n, k, i)] = pdv
        # the film holds liquid at h_film: what the gas gives up beyond that went into the wall
        f[i_heat(n, k, i)] = (q + mc * (hf - hc)) / om
        f[i_film_enthalpy(n, k, i)] = mc * hf / om
    return status
