"""Step control shared by both integrators: error norms, dense output, acceptance, step-size choice and the
peak-pressure tracker. Both control the error on the chamber states only: the accumulators are exact
integrals of the same stages, so mass and energy are conserved to round-off by construction (linear
invariants of Runge-Kutta and Rosenbrock methods)."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..jit_options import NO_REFCOUNT
from .kernel import rhs
from .state import COL_P, i_energy, i_film, i_mass


@njit(**NO_REFCOUNT)
def _error_norm(y, ynew, err, n_ctrl, scale_abs, rtol):
    acc = 0.0
    for i in range(n_ctrl):
        yi = abs(y[i])
        yn = abs(ynew[i])
        sc = scale_abs[i] + rtol * (yi if yi > yn else yn)
        e = err[i] / sc
        acc += e * e
    return np.sqrt(acc / n_ctrl)


@njit(cache=True, inline="always")
def _trial_norm(y, ynew, err, n, n_ctrl, scale_abs, rtol, stat):
    """Error norm of a trial step; 1e10 for a state with no mass, a NaN, or outside the table (a step
    too long, not yet an error)."""
    en = _error_norm(y, ynew, err, n_ctrl, scale_abs, rtol)
    bad = stat != 0
    for i in range(n):
        if ynew[i_mass(n, i)] <= 0.0 or not (ynew[i_energy(n, i)] == ynew[i_energy(n, i)]):
            bad = True
    if bad or not (en == en):
        return 1e10
    return en


@njit(cache=True, inline="always")
def _record_dense(tab, mach, theta0, d_out, n_out, j_out, theta, h, y, f0, ynew, f1, yt, fbuf, st, flows, nodes,
                  out_st, out_flow):
    """Write the output angles inside the accepted step [theta, theta + h] by cubic Hermite interpolation
    (so that recording does not change the step sequence: the recorded cycle is the converged discrete
    cycle). Returns the next output index."""
    ny = y.shape[0]
    while j_out < n_out and theta0 + j_out * d_out <= theta + h + 1e-12 * mach.cycle:
        th_o = theta0 + j_out * d_out
        sig = (th_o - theta) / h
        h00 = 2 * sig ** 3 - 3 * sig ** 2 + 1
        h10 = sig ** 3 - 2 * sig ** 2 + sig
        h01 = -2 * sig ** 3 + 3 * sig ** 2
        h11 = sig ** 3 - sig ** 2
        for i in range(ny):
            yt[i] = h00 * y[i] + h10 * h * f0[i] + h01 * ynew[i] + h11 * h * f1[i]
        rhs(tab, mach, th_o, yt, fbuf, st, flows, nodes)
        # element loops: a slice assignment copies its source first (it might alias), an allocation
        for i in range(st.shape[0]):
            for c in range(st.shape[1]):
                out_st[j_out, i, c] = st[i, c]
        for j in range(flows.shape[0]):
            out_flow[j_out, j] = flows[j]
        j_out += 1
    return j_out


@njit(cache=True, inline="always")
def _accept(y, ynew, f0, f1, film_max, n):
    """Take the trial state (and its derivative, first-same-as-last) and track the largest film."""
    for i in range(y.shape[0]):
        y[i] = ynew[i]
        f0[i] = f1[i]
    for i in range(n):
        if y[i_film(n, i)] > film_max[i]:
            film_max[i] = y[i_film(n, i)]


@njit(cache=True, inline="always")
def _track_peak(st, p_max):
    """Raise ``p_max`` (n_ch,) to the chamber pressures of ``st``.

    Called with the states the integrator has just evaluated at the cycle start and at the end of every
    accepted step (the last right-hand side of the trial, before dense output overwrites ``st``), so the
    peak costs no property evaluation. Those points are the solution's own nodes: the steps shorten
    where pressure changes fast (valve events), and at most ``max_step`` separates two of them.
    """
    for i in range(p_max.shape[0]):
        if st[i, COL_P] > p_max[i]:
            p_max[i] = st[i, COL_P]


# an event this close ahead of the step's start [fraction of the cycle] is the one just landed on (round-off)
EVENT_TOL = 1e-9

# a node within this share of its row's range above the row's least value is closed: a valve whose closed area
# is a seat leak (a floor, not zero: the row's least value exactly, np.maximum(CA, leak)) opens and closes as one
# that shuts. Round-off only: at 1e-3 the events of a cosine window moved half a degree into it, and a loss-free
# PDSim piston's torque by 0.1 %
EVENT_FLOOR = 1e-9


def event_angles(CA: np.ndarray, cycle: float) -> np.ndarray:
    """The angles [rad], sorted in [0, cycle), where a flow path opens or closes: the grid nodes at which a row
    of the effective areas ``CA`` (n_paths, n_grid; linear between the nodes of a periodic grid over ``cycle``)
    is closed beside an open cell, closed meaning at its row's least value (to :data:`EVENT_FLOOR` of the row's
    range: a valve's seat leak is a floor, not zero). A constant row (a leakage gap) has none. The steps
    land on them (:func:`_next_h`), so that no step straddles a valve event: one shorter than a step could
    otherwise fall between the stages and never be seen, and a kink in the flow inside a step costs rejected
    trials."""
    CA = np.asarray(CA, dtype=float)
    if CA.ndim != 2 or CA.shape[1] == 0:
        return np.zeros(0)
    lo, hi = CA.min(axis=1, keepdims=True), CA.max(axis=1, keepdims=True)
    closed = (CA <= lo + EVENT_FLOOR * (hi - lo)) & (hi > lo)
    edge = closed & ~(np.roll(closed, -1, axis=1) & np.roll(closed, 1, axis=1))
    return np.flatnonzero(edge.any(axis=0)) * (cycle / CA.shape[1])


@njit(cache=True, inline="always")
def _next_h(h_prop, max_step, theta, theta_end, cycle, events):
    """The step to try: the proposal, capped at ``max_step`` and cut to land on the next valve event
    (``events``, :func:`event_angles`) or the cycle end; and whether it was cut to land."""
    h = h_prop if h_prop < max_step else max_step
    landed = False
    ne = events.shape[0]
    if ne > 0:
        t = theta % cycle
        base = theta - t
        tol = EVENT_TOL * cycle
        for m in range(2 * ne):  # this cycle's events, then the next cycle's: the first one ahead
            e = base + (m // ne) * cycle + events[m % ne]
            if e > theta + tol:
                if e <= theta + h + tol:
                    h, landed = e - theta, True
                break
    if theta + h >= theta_end - 1e-12 * cycle:
        return theta_end - theta, True
    return h, landed


@njit(cache=True, inline="always")
def _grow(h, en, landed, h_prop, expo):
    """Next proposed step after an accepted one (``expo`` = -1/(order+1) of the error estimate)."""
    fac = 0.9 * en ** expo if en > 1e-10 else 5.0
    if fac > 5.0:
        fac = 5.0
    if landed and fac >= 1.0:
        # a step cut short to land on the cycle end says little about the step the error allows
        return h * fac if h * fac > h_prop else h_prop
    return h * fac


@njit(cache=True, inline="always")
def _shrink(h, en, expo):
    """Next trial step after a rejected one: 0.9 en^expo of it, at least a fifth."""
    fac = 0.9 * en ** expo
    if fac < 0.2:
        fac = 0.2
    return h * fac


@njit(cache=True, inline="always")
def _cycle_span(mach, theta0, n_out):
    """End angle of the integration (one cycle, or ``mach.span`` when set), output spacing and smallest
    step [rad]."""
    span = mach.span if mach.span > 0.0 else mach.cycle
    return theta0 + span, span / n_out, 1e-12 * mach.cycle


@njit(cache=True, inline="always")
def _start(tab, mach, theta, y, f, st, flows, nodes, p_max):
    """Right-hand side at the cycle start (into ``f``), peak tracking from it; returns the table status."""
    stat = rhs(tab, mach, theta, y, f, st, flows, nodes)
    _track_peak(st, p_max)
    return max(stat, 0)
