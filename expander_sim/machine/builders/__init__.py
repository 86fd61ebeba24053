"""Per-type machine builders: turn a MachineSpec's data into sampled arrays at an operating point.

Types: ``uniflow`` (two-stroke slider-crank, head solenoid/injector inlet, piston-uncovered exhaust
ports), ``counterflow`` (four-stroke slider-crank, valves fired every revolution (360 deg) or every other
(720 deg), solenoid inlet and exhaust), ``wankel`` (three chambers, peripheral inlet ports alone or in
series with solenoids, side exhaust ports), and ``user`` (volume and area laws given in the TOML file:
see :mod:`.user`). Every missing or out-of-range field raises InputError naming ``<file>: <section>.<key>``.
"""
from __future__ import annotations

from .common import Builder
from .counterflow import Counterflow
from .uniflow import Uniflow
from .user import User
from .wankel import Wankel, wankel_geometry

BUILDERS: dict[str, type[Builder]] = {"uniflow": Uniflow, "counterflow": Counterflow, "wankel": Wankel,
                                      "user": User}



def has_commanded_exhaust(machine_type: str) -> bool:
    """Whether machines of this type have a commanded (timed) exhaust valve, whose timing a run may override."""
    return getattr(BUILDERS.get(machine_type), "commanded_exhaust", False)


__all__ = ["BUILDERS", "Builder", "has_commanded_exhaust", "wankel_geometry"]
