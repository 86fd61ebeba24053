"""The linearly implicit integrator of one machine cycle for stiff cycles: Kaps-Rentrop 4(3)."""
from __future__ import annotations

import numpy as np
from numba import njit

# Numba's disk cache of this integrator is keyed on this file alone, yet holds the right-hand side compiled
# into it: a change of kernel.py (or fluids/kernels.py, flow/nozzle.py, steps.py) reaches it only when this file
# changes too (last: the path_back accumulators of solver.state)
from ..jit_options import NO_REFCOUNT
from .kernel import new_node_cache, rhs, rhs_part
from .state import N_COL, i_film, n_controlled
from .steps import _accept, _cycle_span, _start, _grow, _shrink, _next_h, _record_dense, _track_peak, _trial_norm


# Kaps-Rentrop 4(3) Rosenbrock constants with Shampine's parameters (Kaps & Rentrop, Numer. Math. 33,
# 1979, 55-68; Shampine, ACM TOMS 8, 1982, 93-113; as in Press et al., Numerical Recipes, 2nd ed., 16.6)
_KR_GAM = 0.5
_KR_A21, _KR_A31, _KR_A32 = 2.0, 48.0 / 25.0, 6.0 / 25.0
_KR_C21, _KR_C31, _KR_C32 = -8.0, 372.0 / 25.0, 12.0 / 5.0
_KR_C41, _KR_C42, _KR_C43 = -112.0 / 125.0, -54.0 / 125.0, -2.0 / 5.0
_KR_B1, _KR_B2, _KR_B3, _KR_B4 = 19.0 / 9.0, 0.5, 25.0 / 108.0, 125.0 / 108.0
_KR_E1, _KR_E2, _KR_E3, _KR_E4 = 17.0 / 54.0, 7.0 / 36.0, 0.0, 125.0 / 108.0
_KR_C1X, _KR_C2X, _KR_C3X, _KR_C4X = 0.5, -1.5, 121.0 / 50.0, 29.0 / 250.0
_KR_A2X, _KR_A3X = 1.0, 3.0 / 5.0


@njit(**NO_REFCOUNT)
def _lu_factor(A, piv):
    """In-place LU with partial pivoting of a small dense matrix (Golub & Van Loan, alg. 3.4.1)."""
    n = A.shape[0]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                t = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = t
        if A[k, k] == 0.0:
            A[k, k] = 1e-300
        for i in range(k + 1, n):
            A[i, k] /= A[k, k]
            for j in range(k + 1, n):
                A[i, j] -= A[i, k] * A[k, j]


@njit(**NO_REFCOUNT)
def _lu_solve(A, piv, b):
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for i in range(n):
        for j in range(i):
            b[i] -= A[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= A[i, j] * b[j]
        b[i] /= A[i, i]


@njit(**NO_REFCOUNT)
def _w_solve(LU, piv, J, ginv, r, out, n_ctrl, b):
    """out = (I/(gamma h) - J)^-1 r for J = [[J11, 0], [J21, 0]]: accumulators never feed back.

    ``LU`` holds the factors of I/(gamma h) - J11 and ``ginv`` = 1/(gamma h); ``b`` (n_ctrl,) is work space."""
    ny = r.shape[0]
    for i in range(n_ctrl):
        b[i] = r[i]
    _lu_solve(LU, piv, b)
    for i in range(n_ctrl):
        out[i] = b[i]
    for i in range(n_ctrl, ny):
        acc = r[i]
        for j in range(n_ctrl):
            acc += J[i, j] * b[j]
        out[i] = acc / ginv


@njit(cache=True, inline="always")
def _keep_parts(st, flows, nodes, st_to, flows_to, nodes_to):
    """Copy the right-hand side's parts (chamber states, path flows, node cache) into the ``_to`` arrays
    (element loops: a slice assignment makes array views, reference-counted, ten times a step)."""
    for i in range(st.shape[0]):
        for c in range(st.shape[1]):
            st_to[i, c] = st[i, c]
    for j in range(flows.shape[0]):
        flows_to[j] = flows[j]
    for i in range(nodes.shape[0]):
        for c in range(nodes.shape[1]):
            nodes_to[i, c] = nodes[i, c]


@njit(cache=True)
def integrate_cycle_stiff(tab, mach, theta0, y0, rtol, scale_abs, h0, max_step, n_out, record,
                          out_st, out_flow, film_max, p_max, max_rhs, theta_from, j_from):
    """Integrate one machine cycle with the Kaps-Rentrop 4(3) Rosenbrock method.

    Same arguments and returns as :func:`integrate_cycle`. For a chamber that sits on a wide-open port
    (a small Wankel chamber on its inlet, a cylinder on its exhaust ports) pressure equalisation is
    orders of magnitude faster than the cycle, and explicit steps are bound by stability rather than
    accuracy; the linearly implicit step is not. The Jacobian of the controlled states (3 per chamber)
    is formed by finite differences at every step; Rosenbrock methods keep linear invariants, so mass
    and energy stay conserved to round-off as with the explicit method. A column perturbs one chamber,
    so it re-evaluates that chamber alone (:func:`rhs_part`, from the step start's parts kept in ``st0``,
    ``flows0``, ``nodes0``): the same Jacobian, bit for bit, for a fraction of n_ctrl full right-hand sides.
    """
    n = mach.V.shape[0]
    k = mach.CA.shape[0]
    ny = y0.shape[0]
    n_ctrl = n_controlled(n)
    st = np.empty((n, N_COL))
    flows = np.empty(k)
    nodes = new_node_cache(mach)
    F0 = np.empty(ny)
    F1 = np.empty(ny)
    F2 = np.empty(ny)
    Ft = np.empty(ny)
    Tt = np.empty(ny)
    k1 = np.empty(ny)
    k2 = np.empty(ny)
    k3 = np.empty(ny)
    k4 = np.empty(ny)
    r = np.empty(ny)
    yt = np.empty(ny)
    ynew = np.empty(ny)
    err = np.empty(ny)
    J = np.zeros((ny, n_ctrl))
    live = np.ones(n_ctrl, dtype=np.bool_)
    LU = np.empty((n_ctrl, n_ctrl))
    piv = np.zeros(n_ctrl, dtype=np.int64)
    wb = np.empty(n_ctrl)
    st0 = np.empty((n, N_COL))
    flows0 = np.empty(k)
    nodes0 = np.empty_like(nodes)
    y = y0.copy()
    theta = theta_from
    theta_end, d_out, h_min = _cycle_span(mach, theta0, n_out)
    n_steps = n_rej = 0
    j_out = j_from
    status = _start(tab, mach, theta, y, F0, st, flows, nodes, p_max)
    _keep_parts(st, flows, nodes, st0, flows0, nodes0)
    n_rhs = 1
    h_prop = h0
    need_jac = True
    oob = False
    while theta < theta_end - 1e-12 * mach.cycle:
        if n_rhs > max_rhs:
            status = 3
            break
        h, landed = _next_h(h_prop, max_step, theta, theta_end, mach.cycle, mach.events)
        if need_jac:
            for j in range(n_ctrl):
                if not live[j]:
                    continue
                dy = 1e-7 * abs(y[j]) + 1e-3 * scale_abs[j] / rtol
                for i in range(ny):
                    yt[i] = y[i]
                yt[j] = y[j] + dy
                _keep_parts(st0, flows0, nodes0, st, flows, nodes)  # the parts at the step start
                rhs_part(tab, mach, theta, yt, Ft, st, flows, nodes, j % n, j >= i_film(n, 0))
                n_rhs += 1
                nz = False
                for i in range(ny):
                    J[i, j] = (Ft[i] - F0[i]) / dy
                    if J[i, j] != 0.0:
                        nz = True
                if not nz and j >= i_film(n, 0):
                    live[j] = False  # a film mass nothing depends on (no condensation model): skip it
            dth = 1e-7 * mach.cycle
            rhs(tab, mach, theta + dth, y, Ft, st, flows, nodes)
            for i in range(ny):
                Tt[i] = (Ft[i] - F0[i]) / dth
            n_rhs += 1
            need_jac = False
        ginv = 1.0 / (_KR_GAM * h)
        for i in range(n_ctrl):
            for j in range(n_ctrl):
                LU[i, j] = -J[i, j]
            LU[i, i] += ginv
        _lu_factor(LU, piv)
        for i in range(ny):
            r[i] = F0[i] + h * _KR_C1X * Tt[i]
        _w_solve(LU, piv, J, ginv, r, k1, n_ctrl, wb)
        for i in range(ny):
            yt[i] = y[i] + _KR_A21 * k1[i]
        rhs(tab, mach, theta + _KR_A2X * h, yt, F1, st, flows, nodes)
        for i in range(ny):
            r[i] = F1[i] + h * _KR_C2X * Tt[i] + _KR_C21 * k1[i] / h
        _w_solve(LU, piv, J, ginv, r, k2, n_ctrl, wb)
        for i in range(ny):
            yt[i] = y[i] + _KR_A31 * k1[i] + _KR_A32 * k2[i]
        rhs(tab, mach, theta + _KR_A3X * h, yt, F1, st, flows, nodes)
        for i in range(ny):
            r[i] = F1[i] + h * _KR_C3X * Tt[i] + (_KR_C31 * k1[i] + _KR_C32 * k2[i]) / h
        _w_solve(LU, piv, J, ginv, r, k3, n_ctrl, wb)
        for i in range(ny):
            r[i] = F1[i] + h * _KR_C4X * Tt[i] + (_KR_C41 * k1[i] + _KR_C42 * k2[i] + _KR_C43 * k3[i]) / h
        _w_solve(LU, piv, J, ginv, r, k4, n_ctrl, wb)
        for i in range(ny):
            ynew[i] = y[i] + _KR_B1 * k1[i] + _KR_B2 * k2[i] + _KR_B3 * k3[i] + _KR_B4 * k4[i]
        stat2 = rhs(tab, mach, theta + h, ynew, F2, st, flows, nodes)
        n_rhs += 3
        for i in range(n_ctrl):
            err[i] = _KR_E1 * k1[i] + _KR_E2 * k2[i] + _KR_E3 * k3[i] + _KR_E4 * k4[i]
        en = _trial_norm(y, ynew, err, n, n_ctrl, scale_abs, rtol, stat2)
        if en > 1.0 and stat2 != 0:
            oob = True
        if en <= 1.0:
            _track_peak(st, p_max)  # st holds the states at ynew (the last rhs); before dense output
            _keep_parts(st, flows, nodes, st0, flows0, nodes0)  # the next step's start
            if record:
                j_out = _record_dense(tab, mach, theta0, d_out, n_out, j_out, theta, h, y, F0, ynew, F2, yt,
                                      err, st, flows, nodes, out_st, out_flow)
            theta = theta + h
            _accept(y, ynew, F0, F2, film_max, n)
            if stat2 > status:
                status = stat2
            n_steps += 1
            need_jac = True  # a Rosenbrock method needs the Jacobian of the step's own start
            h_prop = _grow(h, en, landed, h_prop, -0.25)
        else:
            n_rej += 1
            h_prop = _shrink(h, en, -1.0 / 3.0)
            if h_prop < h_min:
                status = 1 if oob else 2
                break
    return y, h_prop, n_steps, n_rej, n_rhs, status, theta, j_out
