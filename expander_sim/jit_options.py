"""Compile options of the kernels that run inside every right-hand side of the cycle integrators.

``NO_REFCOUNT`` compiles a kernel without Numba's runtime (NRT, its reference counting). With the runtime,
a compiled function increments the reference count of every array it is passed, and of every array it
reads out of a tuple argument, and decrements them on return: two atomic calls per array. The chamber
right-hand side is passed the fluid table and the machine, about 25 arrays, so on a one-chamber machine
these calls were half of its cost (uni-flow 2.0 -> 1.0 us, Wankel 4.1 -> 1.7 us a right-hand side,
``python benches/profile_solver.py``; the same numbers bit for bit).

A kernel compiled so must not allocate (no ``np.empty``: it does not compile) nor raise an exception with
values known only at run time (Numba then raises "NRT required but not enabled"); it works on the arrays
its caller allocated and holds no reference to them past its return, which is what the right-hand side
kernels do. ``_nrt`` is Numba's own switch for this (numba/core/options.py ``DefaultOptions._nrt``; used
in its test suite, ``tests/test_exceptions.py::test_disable_nrt``); ``tests/test_kernel_speedups.py``
checks that the kernels carry it.
"""
from __future__ import annotations


def _runtime_switch() -> bool:
    """Whether this Numba has the ``_nrt`` option (a private one: a release without it gets the counted kernels,
    slower, the same numbers, rather than an error at the first compile)."""
    try:
        from numba.core.options import DefaultOptions
    except ImportError:
        return False
    return hasattr(DefaultOptions, "_nrt")


NO_REFCOUNT = {"cache": True, "_nrt": False} if _runtime_switch() else {"cache": True}
