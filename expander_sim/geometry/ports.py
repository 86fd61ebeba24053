"""Port and window area laws: piston-uncovered cylinder-wall ports and generic crank-angle windows.

Every function returns a geometric area [m2] that is continuous in theta and never negative (except the
PDSim-compatible ``cosine_window`` with ``phase="absolute"``, see there). Angles [rad].
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from .slider_crank import piston_position


def wall_port_area(theta, stroke: float, rod: float, port_height: float, port_width: float):
    """Open area [m2] of exhaust ports in the cylinder wall, uncovered by the piston crown near BDC.

    The ports' upper edge lies ``port_height`` [m] above the crown's BDC position; their total
    circumferential width is ``port_width`` [m] (rectangular ports). The crown uncovers them when its
    distance below TDC x(theta) exceeds stroke - port_height:

        A(theta) = w * clip(x(theta) - (S - h_port), 0, h_port).

    Reference: G. P. Blair, *Design and Simulation of Two-Stroke Engines*, SAE 1996, ch. 1.3 (port area
    from the uncovered port height of rectangular ports; corner radii neglected here).
    """
    x = piston_position(theta, stroke, rod)
    h = np.clip(x - (stroke - port_height), 0.0, port_height)
    return port_width * h


def wall_port_open_angle(stroke: float, rod: float, port_height: float) -> float:
    """Crank angle [rad] (0..pi) at which the piston crown starts to uncover a wall port of height h [m].

    Solves x(theta) = S - h on 0..pi by bisection (x is monotonic there). The port closes at 2 pi - this.
    """
    return _wall_port_open_angle(float(stroke), float(rod), float(port_height))


@lru_cache(maxsize=64)
def _wall_port_open_angle(stroke: float, rod: float, port_height: float) -> float:
    # 80 bisection steps of numpy scalars (~1 ms), asked with the same three numbers by every sampled
    # operating point of a machine: cached
    target = stroke - port_height
    lo, hi = 0.0, np.pi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if piston_position(mid, stroke, rod) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _wrap(theta, period: float):
    return np.mod(np.asarray(theta, dtype=float), period)


def trapezoid_window(theta, open_rad: float, close_rad: float, ramp_rad: float, A_max: float,
                     period: float = 2 * np.pi):
    """Periodic trapezoidal window [m2]: linear ramps of width ``ramp_rad`` [rad] centred on the open
    and close angles (the 50 % points), full area ``A_max`` [m2] in between, 0 elsewhere.

    The exposure between the 50 % points is close - open (mod ``period``). Continuous and >= 0.
    Used for the Wankel's side exhaust ports. If the window is shorter than its ramp it becomes a
    triangle of reduced height (still continuous).
    """
    dur = np.mod(close_rad - open_rad, period)
    u = _wrap(np.asarray(theta, dtype=float) - open_rad + 0.5 * ramp_rad, period)  # 0 at ramp start
    r = max(ramp_rad, 1e-12)
    rise = np.clip(u / r, 0.0, 1.0)
    fall = np.clip((dur + r - u) / r, 0.0, 1.0)
    return A_max * np.minimum(rise, fall)


def cosine_window(theta, open_rad: float, close_rad: float, A_max: float, k: float,
                  phase: str = "relative", period: float = 2 * np.pi):
    """Window area [m2] open between ``open_rad`` and ``close_rad`` [rad] with A = A_max (1 - cos(k phi))/2.

    ``phase="relative"``: phi = theta - open (the law starts at zero area when the window opens; it is
    continuous at the close angle when k (close - open) is a multiple of 2 pi).
    ``phase="absolute"``: phi = theta, exactly PDSim's piston-expander example (I. Bell, PDSim
    ``examples/piston_expander.py``: ``pi*0.006**2/4*(1-cos(4*theta))/2`` for pi <= theta <= 7 pi/4), which
    is *not* continuous at 7 pi/4 (the area is A_max there and drops to 0); on a sampled grid that step
    becomes a one-cell linear ramp. Outside the window the area is 0.
    """
    th = _wrap(theta, period)
    dur = np.mod(close_rad - open_rad, period)
    if dur == 0.0:
        dur = period
    u = _wrap(th - open_rad, period)
    inside = u <= dur + 1e-12
    phi = u if phase == "relative" else th
    A = A_max * 0.5 * (1.0 - np.cos(k * phi))
    return np.where(inside, A, 0.0)
