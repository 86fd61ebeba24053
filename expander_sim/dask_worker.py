"""Preload for the workers of a dask cluster: ``dask worker tcp://HOST:8786 --preload expander_sim.dask_worker``.

A worker started with it imports expsim and loads the cycle kernels from the Numba disk cache (compiling
them on a fresh install) when it starts, instead of on the first point it is sent: without it the first
sweep sent to a new cluster waits ~1-1.5 s per worker for that (imports, Numba's start-up, the kernels),
which a local pool does not pay (its workers are forked from a caller that has loaded them). Later sweeps
find the workers loaded either way. The answers do not depend on it.
"""
from __future__ import annotations

import importlib
from typing import Any


def dask_setup(worker: Any = None) -> None:
    """Called by ``distributed`` when a worker starts with ``--preload expander_sim.dask_worker``."""
    importlib.import_module(".api", __package__)  # the points' functions: the first task would import it
    from .solver.first_run import load_cycle_kernels

    load_cycle_kernels()
