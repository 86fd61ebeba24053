"""Typed records at the machine layer's boundary: the operating point asked for, and the machine sampled
at it (the arrays the solver needs, the flow paths, the geometry record, the valve timings)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.info import MachineInfo

DEFAULT_DEG_PER_POINT = 0.25  # a run's grid resolution [shaft deg], 1440 points per 360 deg


@dataclass
class OperatingPoint:
    """One operating point: speed [rpm], supply and exhaust pressure [Pa], inlet kind (``solenoid``,
    ``port``, ``injector``; None = the machine's default), optional commanded timing override [crank deg
    before / after TDC], the fluid name (chooses the steam or the gas timing table), the supply
    temperature [K] (None: the project's conventions, see machine/builders.py), and whether leakage is
    modelled (the API's ``--losses`` switch: a hot valve seat leak is part of it)."""

    rpm: float
    p_supply: float
    p_exhaust: float
    inlet: str | None = None
    open_deg: float | None = None
    close_deg: float | None = None
    fluid_name: str = "Water"
    T_supply: float | None = None
    leakage: bool = True


@dataclass
class FlowPathSample:
    """A flow path between node ``a`` and node ``b`` (chamber index or ``"supply"``/``"exhaust"``) with its
    effective area Cd*A [m2] on the machine's grid (>= 0, continuous, periodic)."""

    name: str
    a: int | str
    b: int | str
    CA: np.ndarray


@dataclass
class SampledMachine:
    """A machine sampled on a uniform grid ``theta`` [rad] over ``[0, cycle_rad)`` (shaft angle).

    Its geometry grids may be shared read-only with other samples of the same machine (the Wankel's are
    memoised on its geometry): copy before changing them."""

    name: str
    inlet: str
    theta: np.ndarray
    cycle_rad: float
    n_ch: int
    V: np.ndarray          # (n_ch, n) [m3]
    dV: np.ndarray         # (n_ch, n) [m3/rad], exact derivative of V
    A_wall: np.ndarray     # (n_ch, n) [m2]
    paths: list[FlowPathSample]
    displacement_m3: float  # swept volume per chamber
    info: MachineInfo | None = None
    timing: dict = field(default_factory=dict)
    chamber_names: list[str] = field(default_factory=list)


def inlet_timing(timing: dict | None) -> tuple[float | None, float | None]:
    """(open before TDC, close after TDC) [deg] of a sampled machine's commanded inlet (its ``timing``
    record, or a Result's), or (None, None) when its inlet is not a commanded valve (ports, a user
    machine's area laws)."""
    for k, v in (timing or {}).items():
        if isinstance(v, dict) and "open_before_tdc_deg" in v and not k.startswith("exhaust"):
            return float(v["open_before_tdc_deg"]), float(v["close_after_tdc_deg"])
    return None, None
