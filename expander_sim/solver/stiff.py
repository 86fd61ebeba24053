"""The linearly implicit integrator of one machine cycle for stiff cycles: the W-method ROS34PW2."""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernel import new_node_cache, rhs, rhs_part
from .state import N_COL, i_film, n_controlled
from .steps import _accept, _cycle_span, _start, _grow, _shrink, _next_h, _record_dense, _track_peak, _trial_norm


def _transformed(gamma: float, alpha: np.ndarray, gam: np.ndarray, b: np.ndarray, b_hat: np.ndarray) -> tuple:
    """The coefficients of a Rosenbrock (W-)method in the form without products by the Jacobian (Hairer &
    Wanner, Solving ODEs II, 2nd ed., 1996, IV.7 (7.25)): with u_i = sum_j gamma_ij k_j the stages solve
    (I/(gamma h) - J) u_i = f(t + a_i h, y + sum_j A_ij u_j) + sum_j C_ij u_j / h + g_i h f_t and
    y_new = y + sum_i m_i u_i. Returns (A, C, m, m_hat, a_i, g_i) as plain floats for numba to freeze."""
    G = gam + gamma * np.eye(len(b))
    Gi = np.linalg.inv(G)
    A = alpha @ Gi
    C = np.diag(np.full(len(b), 1.0 / gamma)) - Gi
    return A, C, b @ Gi, b_hat @ Gi, alpha.sum(axis=1), G.sum(axis=1)


# ROS34PW2 (Rang & Angermann, BIT Numer. Math. 45, 2005, 761-787): a W-method, order 3 (embedded 2) with any
# approximation of the Jacobian, L-stable and stiffly accurate. Its order does not rest on the Jacobian
# being exact, so one Jacobian serves several steps (refreshed as _JAC_MAX_AGE and rejections say).
_A, _C, _M, _MH, _AX, _GX = _transformed(
    0.4358665215084589994160194,
    np.array([[0.0, 0.0, 0.0, 0.0],
              [0.87173304301691799883203890, 0.0, 0.0, 0.0],
              [0.84457060015369423349002680, -0.11299064236484185560591000, 0.0, 0.0],
              [0.0, 0.0, 1.0, 0.0]]),
    np.array([[0.0, 0.0, 0.0, 0.0],
              [-0.87173304301691799883203890, 0.0, 0.0, 0.0],
              [-0.90338057013044082126179600, 0.054180672388095326842528200, 0.0, 0.0],
              [0.24212380706095346799671500, -1.2232505839045147342411700, 0.54526025533510214547704800, 0.0]]),
    np.array([0.24212380706095346799671500, -1.2232505839045147342411700, 1.5452602553351021454770000,
              0.43586652150845899941601900]),
    np.array([0.37810903145819369082604100, -0.096042292212423178226400000, 0.5, 0.21793326075422949970800900]))
_GAM = 0.4358665215084589994160194
_A21, _A31, _A32, _A41, _A42, _A43 = (float(_A[1, 0]), float(_A[2, 0]), float(_A[2, 1]), float(_A[3, 0]),
                                      float(_A[3, 1]), float(_A[3, 2]))
_C21, _C31, _C32, _C41, _C42, _C43 = (float(_C[1, 0]), float(_C[2, 0]), float(_C[2, 1]), float(_C[3, 0]),
                                      float(_C[3, 1]), float(_C[3, 2]))
_M1, _M2, _M3, _M4 = (float(x) for x in _M)
_E1, _E2, _E3, _E4 = (float(x) for x in _M - _MH)
_A2X, _A3X, _A4X = float(_AX[1]), float(_AX[2]), float(_AX[3])
_G1X, _G2X, _G3X, _G4X = (float(x) for x in _GX)
# Accepted steps one Jacobian serves at most. A stale Jacobian costs neither order nor the conservation of
# mass and energy (any finite-difference Jacobian has the invariants' zero row sums), only stability and step
# size: a rejected step with a Jacobian older than its start refreshes it anyway.
_JAC_MAX_AGE = 4


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _w_solve(LU, piv, J, ginv, r, out, n_ctrl):
    """out = (I/(gamma h) - J)^-1 r for J = [[J11, 0], [J21, 0]]: accumulators never feed back.

    ``LU`` holds the factors of I/(gamma h) - J11 and ``ginv`` = 1/(gamma h)."""
    ny = r.shape[0]
    b = np.empty(n_ctrl)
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
    """Copy the right-hand side's parts (chamber states, path flows, node cache) into the ``_to`` arrays."""
    st_to[:, :] = st
    flows_to[:] = flows
    nodes_to[:, :] = nodes


@njit(cache=True)
def integrate_cycle_stiff(tab, mach, theta0, y0, rtol, scale_abs, h0, max_step, n_out, record,
                          out_st, out_flow, film_max, p_max, max_rhs):
    """Integrate one machine cycle with the ROS34PW2 W-method.

    Same arguments and returns as :func:`integrate_cycle`. For a chamber that sits on a wide-open port
    (a small Wankel chamber on its inlet, a cylinder on its exhaust ports) pressure equalisation is
    orders of magnitude faster than the cycle, and explicit steps are bound by stability rather than
    accuracy; the linearly implicit step is not. The Jacobian of the controlled states (3 per chamber) and
    the time derivative are formed by finite differences and kept over up to ``_JAC_MAX_AGE`` accepted
    steps (a W-method keeps its order with an outdated Jacobian), refreshed at once when a step is rejected
    with a Jacobian from before its start. W- and Rosenbrock methods keep linear invariants whenever the
    matrix has the invariants in its left null space, as every finite-difference Jacobian of this
    right-hand side has, so mass and energy stay conserved to round-off as with the explicit method. A
    column perturbs one chamber, so it re-evaluates that chamber alone (:func:`rhs_part`, from the parts
    at the Jacobian's state kept in ``st0``, ``flows0``, ``nodes0``): the same Jacobian, bit for bit, for a
    fraction of n_ctrl full right-hand sides.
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
    st0 = np.empty((n, N_COL))
    flows0 = np.empty(k)
    nodes0 = np.empty_like(nodes)
    y = y0.copy()
    theta = theta0
    theta_end, d_out, h_min = _cycle_span(mach, theta0, n_out)
    n_steps = n_rej = j_out = 0
    status = _start(tab, mach, theta, y, F0, st, flows, nodes, p_max)
    _keep_parts(st, flows, nodes, st0, flows0, nodes0)
    n_rhs = 1
    h_prop = h0
    need_jac = True
    jac_age = 0  # accepted steps since the Jacobian was formed (0: at this step's start)
    oob = False
    while theta < theta_end - 1e-12 * mach.cycle:
        if n_rhs > max_rhs:
            status = 3
            break
        h, landed = _next_h(h_prop, max_step, theta, theta_end, mach.cycle)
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
            jac_age = 0
        ginv = 1.0 / (_GAM * h)
        for i in range(n_ctrl):
            for j in range(n_ctrl):
                LU[i, j] = -J[i, j]
            LU[i, i] += ginv
        _lu_factor(LU, piv)
        for i in range(ny):
            r[i] = F0[i] + h * _G1X * Tt[i]
        _w_solve(LU, piv, J, ginv, r, k1, n_ctrl)
        for i in range(ny):
            yt[i] = y[i] + _A21 * k1[i]
        rhs(tab, mach, theta + _A2X * h, yt, F1, st, flows, nodes)
        for i in range(ny):
            r[i] = F1[i] + h * _G2X * Tt[i] + _C21 * k1[i] / h
        _w_solve(LU, piv, J, ginv, r, k2, n_ctrl)
        for i in range(ny):
            yt[i] = y[i] + _A31 * k1[i] + _A32 * k2[i]
        rhs(tab, mach, theta + _A3X * h, yt, F1, st, flows, nodes)
        for i in range(ny):
            r[i] = F1[i] + h * _G3X * Tt[i] + (_C31 * k1[i] + _C32 * k2[i]) / h
        _w_solve(LU, piv, J, ginv, r, k3, n_ctrl)
        for i in range(ny):
            yt[i] = y[i] + _A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i]
        rhs(tab, mach, theta + _A4X * h, yt, F1, st, flows, nodes)
        for i in range(ny):
            r[i] = F1[i] + h * _G4X * Tt[i] + (_C41 * k1[i] + _C42 * k2[i] + _C43 * k3[i]) / h
        _w_solve(LU, piv, J, ginv, r, k4, n_ctrl)
        for i in range(ny):
            ynew[i] = y[i] + _M1 * k1[i] + _M2 * k2[i] + _M3 * k3[i] + _M4 * k4[i]
        stat2 = rhs(tab, mach, theta + h, ynew, F2, st, flows, nodes)
        n_rhs += 4
        for i in range(n_ctrl):
            err[i] = _E1 * k1[i] + _E2 * k2[i] + _E3 * k3[i] + _E4 * k4[i]
        en = _trial_norm(y, ynew, err, n, n_ctrl, scale_abs, rtol, stat2)
        if en > 1.0 and stat2 != 0:
            oob = True
        if en <= 1.0:
            _track_peak(st, p_max)  # st holds the states at ynew (the last rhs); before dense output
            jac_age += 1
            if jac_age >= _JAC_MAX_AGE:
                need_jac = True
            _keep_parts(st, flows, nodes, st0, flows0, nodes0)  # the next step's start (a Jacobian's state)
            if record:
                j_out = _record_dense(tab, mach, theta0, d_out, n_out, j_out, theta, h, y, F0, ynew, F2, yt,
                                      err, st, flows, nodes, out_st, out_flow)
            theta = theta + h
            _accept(y, ynew, F0, F2, film_max, n)
            if stat2 > status:
                status = stat2
            n_steps += 1
            h_prop = _grow(h, en, landed, h_prop, -1.0 / 3.0)
        else:
            n_rej += 1
            if jac_age > 0:
                # the Jacobian is from before this step, and the error may be its age rather than the
                # step's length: form it at the step's start and try the same step again
                need_jac = True
            else:
                h_prop = _shrink(h, en, -1.0 / 3.0)
            if h_prop < h_min:
                status = 1 if oob else 2
                break
    return y, h_prop, n_steps, n_rej, n_rhs, status
