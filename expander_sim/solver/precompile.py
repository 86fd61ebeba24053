"""Compile the cycle kernels into Numba's disk cache without running them: ``python -m
expander_sim.solver.precompile [KERNEL ...]`` (:data:`KERNELS`, default all, in that order), printing each
name on stdout once its compile is cached. The first run after an install starts this for ``rhs`` and
``explicit`` in a second process (:mod:`.first_run`) while it builds its property table, compiles the
property kernels and then ``stiff`` itself.

``rhs`` is the chamber right-hand side (:func:`.kernel.rhs_part`, one specialisation: the integrators' stages
call it for every chamber through :func:`.kernel.rhs`, the stiff kernel's Jacobian for one chamber, both on
typed arguments). It is most of each integrator's compile time; with it cached, each integrator loads it
instead of compiling it again.

The signatures are those of the driver's calls (:func:`expander_sim.solver.driver.solve_cycles`), built
from typed stand-ins: Numba keys its cache on argument types only (dtype, rank, layout), not on sizes.
"""
from __future__ import annotations

import sys

import numpy as np
from numba import typeof

from ..fluids.kernels import FluidTable
from .explicit import integrate_cycle
from .kernel import MachineArrays, rhs, rhs_part
from .stiff import integrate_cycle_stiff

KERNELS = ("rhs", "explicit", "stiff")
_RANKS = {"ru_blk": 2, "ru_bnd": 4, "ru_F": 5, "ps_blk": 2, "ps_bnd": 4, "ps_F": 5, "sp_F": 3, "st_F": 3}
_INT_ARRAYS = ("path_a", "path_b", "heat_model")


def _stand_in(cls, ranks: dict) -> tuple:
    """An instance of NamedTuple ``cls`` with zero-size C arrays of the given ranks and 0 / 0.0 scalars."""
    vals = {}
    for f, ann in cls.__annotations__.items():
        ann = getattr(ann, "__forward_arg__", ann)
        ann = getattr(ann, "__name__", ann)
        if f in ranks:
            vals[f] = np.zeros((0,) * ranks[f], dtype=np.int64 if f in _INT_ARRAYS else float)
        else:
            vals[f] = 0 if ann == "int" else 0.0
    return cls(**vals)


def _tables() -> tuple:
    tab = _stand_in(FluidTable, _RANKS)
    mach = _stand_in(MachineArrays, {"V": 2, "dV": 2, "A_wall": 2, "path_a": 1, "path_b": 1, "CA": 2,
                                     "res_p": 1, "res_h": 1, "res_s": 1, "heat_model": 1, "heat_par": 2,
                                     "events": 1})
    return tab, mach


def cycle_signature() -> tuple:
    """Numba argument types of the driver's ``integrate_cycle`` / ``integrate_cycle_stiff`` call."""
    tab, mach = _tables()
    a1, a2, a3 = np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1, 1))
    args = (tab, mach, 0.0, a1, 0.0, a1, np.float64(0.0), np.float64(0.0), 1, False, a3, a2, a1, a1, 1, 0.0, 0)
    return tuple(typeof(a) for a in args)


def rhs_signature() -> tuple:
    """Numba argument types of the integrators' :func:`.kernel.rhs` calls."""
    tab, mach = _tables()
    a1, a2 = np.zeros(1), np.zeros((1, 1))
    return tuple(typeof(a) for a in (tab, mach, 0.0, a1, a1, a2, a1, a2))


def rhs_part_signature() -> tuple:
    """Numba argument types of every :func:`.kernel.rhs_part` call (``rhs``'s and the stiff kernel's): the
    chamber selection typed, not literal."""
    return rhs_signature() + (typeof(np.int64(0)), typeof(np.bool_(False)))


def compile_kernel(name: str) -> None:
    """Compile (or load from the disk cache) kernel ``name`` of :data:`KERNELS`."""
    if name == "rhs":
        rhs_part.compile(rhs_part_signature())
        rhs.compile(rhs_signature())
    elif name == "explicit":
        integrate_cycle.compile(cycle_signature())
    elif name == "stiff":
        integrate_cycle_stiff.compile(cycle_signature())
    else:
        raise ValueError(f"kernel {name!r} is not one of {', '.join(KERNELS)}")


def main(argv: list[str] | None = None) -> None:
    for name in (argv if argv is not None else sys.argv[1:]) or KERNELS:
        compile_kernel(name)
        print(name, flush=True)


if __name__ == "__main__":
    main()
