"""The explicit integrator of one machine cycle: Dormand-Prince 5(4) (Dormand & Prince, J. Comput. Appl.
Math. 6, 1980, 19-26) with dense output."""
from __future__ import annotations

import numpy as np
from numba import njit

# Numba's disk cache of this integrator is keyed on this file alone, yet holds the right-hand side compiled
# into it: a change of kernel.py (or fluids/kernels.py, flow/nozzle.py, steps.py) reaches it only when this file
# changes too (last: the path_back accumulators of solver.state)
from .kernel import new_node_cache, rhs
from .state import N_COL, n_controlled
from .steps import _accept, _cycle_span, _start, _grow, _shrink, _next_h, _record_dense, _track_peak, _trial_norm


# Dormand-Prince 5(4) tableau
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                                22.0 / 525.0, -1.0 / 40.0)

_BUDGET_SLACK = 0.03  # fraction of the cycle's right-hand-side budget allowed ahead of its running share


@njit(cache=True)
def integrate_cycle(tab, mach, theta0, y0, rtol, scale_abs, h0, max_step, n_out, record,
                    out_st, out_flow, film_max, p_max, max_rhs, theta_from, j_from):
    """Integrate one machine cycle from ``theta0`` with Dormand-Prince 5(4), starting at ``theta_from`` (the
    cycle start ``theta0``, or where another integrator stopped part-way: ``y0`` is then its state there and
    ``j_from`` the next output index to record).

    ``scale_abs`` holds the absolute tolerance of each controlled state (chamber mass, energy, film).
    With ``record``, chamber states at ``n_out`` equally spaced angles are written to ``out_st``
    (n_out, n_ch, N_COL) and path flows to ``out_flow`` (n_out, n_paths), interpolated inside the steps.

    ``film_max`` (n_ch,) is raised to the largest film mass met at the accepted steps, ``p_max`` (n_ch,)
    to the largest chamber pressure at the cycle start and the accepted steps' ends (:func:`_track_peak`).

    Returns ``(y_end, h_last, n_steps, n_rejected, n_rhs, status, theta_end, j_out)``; ``status`` is 0 when
    every state stayed inside the property table, 1 when a state left it, 2 when the step size collapsed, 3
    when more than ``max_rhs`` right-hand sides were needed, or more than its running share of them
    (``max_rhs`` x (the fraction of the cycle done + 0.03)) part-way: the driver then goes on with the stiff
    method from ``theta_end``, the angle the steps reached, where ``y_end`` is the state (the cycle end
    otherwise), and ``j_out`` the next output index.
    """
    n = mach.V.shape[0]
    k = mach.CA.shape[0]
    ny = y0.shape[0]
    n_ctrl = n_controlled(n)
    st = np.empty((n, N_COL))
    flows = np.empty(k)
    nodes = new_node_cache(mach)
    k1 = np.empty(ny)
    k2 = np.empty(ny)
    k3 = np.empty(ny)
    k4 = np.empty(ny)
    k5 = np.empty(ny)
    k6 = np.empty(ny)
    k7 = np.empty(ny)
    yt = np.empty(ny)
    ynew = np.empty(ny)
    err = np.empty(ny)
    y = y0.copy()
    theta = theta_from
    theta_end, d_out, h_min = _cycle_span(mach, theta0, n_out)
    n_steps = n_rej = 0
    j_out = j_from
    status = _start(tab, mach, theta, y, k1, st, flows, nodes, p_max)
    n_rhs = 1
    h_prop = h0
    oob = False
    while theta < theta_end - 1e-12 * mach.cycle:
        # the budget is judged as it is spent, not only at the cycle's end: a cycle that has used more than
        # its share up to here plus 3 % of the cycle in hand will not come in under it, and the driver goes on
        # from here with the stiff method (the steps taken so far are kept), so switching early only saves
        # explicit steps that would be bound by stability
        if n_rhs > max_rhs * min(1.0, (theta - theta0) / mach.cycle + _BUDGET_SLACK):
            status = 3
            break
        h, landed = _next_h(h_prop, max_step, theta, theta_end, mach.cycle, mach.events)
        for i in range(ny):
            yt[i] = y[i] + h * _A21 * k1[i]
        rhs(tab, mach, theta + _C2 * h, yt, k2, st, flows, nodes)
        for i in range(ny):
            yt[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
        rhs(tab, mach, theta + _C3 * h, yt, k3, st, flows, nodes)
        for i in range(ny):
            yt[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
        rhs(tab, mach, theta + _C4 * h, yt, k4, st, flows, nodes)
        for i in range(ny):
            yt[i] = y[i] + h * (_A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
        rhs(tab, mach, theta + _C5 * h, yt, k5, st, flows, nodes)
        for i in range(ny):
            yt[i] = y[i] + h * (_A61 * k1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i] + _A65 * k5[i])
        rhs(tab, mach, theta + h, yt, k6, st, flows, nodes)
        for i in range(ny):
            ynew[i] = y[i] + h * (_B1 * k1[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i] + _B6 * k6[i])
        stat7 = rhs(tab, mach, theta + h, ynew, k7, st, flows, nodes)
        n_rhs += 6
        for i in range(n_ctrl):
            err[i] = h * (_E1 * k1[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i] + _E7 * k7[i])
        en = _trial_norm(y, ynew, err, n, n_ctrl, scale_abs, rtol, stat7)
        if en > 1.0 and stat7 != 0:
            oob = True
        if en <= 1.0:
            _track_peak(st, p_max)  # st holds the states at ynew (the last rhs); before dense output
            if record:
                j_out = _record_dense(tab, mach, theta0, d_out, n_out, j_out, theta, h, y, k1, ynew, k7, yt,
                                      err, st, flows, nodes, out_st, out_flow)
            theta = theta + h
            _accept(y, ynew, k1, k7, film_max, n)
            if stat7 > status:
                status = stat7
            n_steps += 1
            h_prop = _grow(h, en, landed, h_prop, -0.2)
        else:
            n_rej += 1
            h_prop = _shrink(h, en, -0.2)
            if h_prop < h_min:
                status = 1 if oob else 2
                break
    return y, h_prop, n_steps, n_rej, n_rhs, status, theta, j_out
