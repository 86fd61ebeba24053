"""Brent's root bracketing (R. P. Brent, *Algorithms for Minimization without Derivatives*, 1973, ch. 4) in
the variant of scipy.optimize.brentq, step for step: its iterates and result are the same floats. Here so
that a run need not import scipy.optimize (half a second of every process's start) for one root."""
from __future__ import annotations

import math
from typing import Callable

_RTOL = 4 * 2.220446049250313e-16  # scipy's default and smallest rtol: 4 machine epsilons


def _value(f: Callable[[float], float], x: float) -> float:
    v = float(f(x))
    if math.isnan(v):  # as scipy: a NaN cannot be bracketed
        raise ValueError(f"The function value at x={x:f} is NaN; solver cannot continue.")
    return v


def _neg(v: float) -> bool:
    return math.copysign(1.0, v) < 0.0


def brentq(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12, rtol: float = _RTOL,
           maxiter: int = 100) -> float:
    """A root of ``f`` in [a, b] (f(a), f(b) of opposite signs), to within xtol + rtol |x|; ValueError
    when they are not, RuntimeError after ``maxiter`` iterations without convergence (scipy's rules)."""
    if not xtol > 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < _RTOL:
        raise ValueError(f"rtol too small ({rtol:g} < {_RTOL:g})")
    x_prev, x_cur = float(a), float(b)
    f_prev, f_cur = _value(f, x_prev), _value(f, x_cur)
    if f_prev == 0:
        return x_prev
    if f_cur == 0:
        return x_cur
    if _neg(f_prev) == _neg(f_cur):
        raise ValueError("f(a) and f(b) must have different signs")
    x_blk = f_blk = s_prev = s_cur = 0.0
    for _ in range(maxiter):
        if f_prev != 0 and f_cur != 0 and _neg(f_prev) != _neg(f_cur):
            x_blk, f_blk = x_prev, f_prev  # the other end of the bracket
            s_prev = s_cur = x_cur - x_prev
        if abs(f_blk) < abs(f_cur):  # keep the better end as the current one
            x_prev, x_cur, x_blk = x_cur, x_blk, x_cur
            f_prev, f_cur, f_blk = f_cur, f_blk, f_cur
        delta = (xtol + rtol * abs(x_cur)) / 2
        s_bis = (x_blk - x_cur) / 2
        if f_cur == 0 or abs(s_bis) < delta:
            return x_cur
        if abs(s_prev) > delta and abs(f_cur) < abs(f_prev):
            if x_prev == x_blk:  # secant
                s_try = -f_cur * (x_cur - x_prev) / (f_cur - f_prev)
            else:  # inverse quadratic
                d_prev = (f_prev - f_cur) / (x_prev - x_cur)
                d_blk = (f_blk - f_cur) / (x_blk - x_cur)
                s_try = -f_cur * (f_blk * d_blk - f_prev * d_prev) / (d_blk * d_prev * (f_blk - f_prev))
            if 2 * abs(s_try) < min(abs(s_prev), 3 * abs(s_bis) - delta):
                s_prev, s_cur = s_cur, s_try
            else:
                s_prev = s_cur = s_bis
        else:
            s_prev = s_cur = s_bis
        x_prev, f_prev = x_cur, f_cur
        x_cur += s_cur if abs(s_cur) > delta else (delta if s_bis > 0 else -delta)
        f_cur = _value(f, x_cur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {x_cur}.")
