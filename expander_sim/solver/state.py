"""Named views of the solver's arrays: the layout of the state vector ``y`` and the chamber-state columns.

The one place that says where each quantity lives; the kernel (compiled) and the driver (Python) both
address ``y`` and the chamber-state rows through these names instead of bare offsets.

State vector, ``n`` chambers and ``k`` flow paths, blocks in this order::

    mass            n   chamber gas mass m [kg]
    energy          n   chamber internal energy U [J]
    film            n   wall condensate film mass [kg]
    path_mass       k   mass through each path, a -> b positive [kg]                (accumulator)
    path_enthalpy   k   enthalpy through each path, a -> b positive [J]             (accumulator)
    work            n   boundary work of each chamber, integral of p dV [J]         (accumulator)
    heat            n   heat from the wall into the chamber's fluid, gas and film [J] (accumulator)
    film_enthalpy   n   enthalpy carried into the film, integral of mdot_cond h_film [J] (accumulator)
    path_back       k   mass through each path against its direction, b -> a only [kg] (accumulator): with
                        path_mass, the gross flows each way (a mean state of a net flow small against them
                        means nothing: result.exhaust_enthalpy)

The first three blocks are the controlled states (the integrators' error norm, the Jacobian, the
Anderson map); the rest are path integrals reset to zero at the start of every cycle.

Numba freezes these integers into the compiled kernel, and its on-disk cache is keyed on the kernel's
own source file only: after changing this layout, clear NUMBA_CACHE_DIR (or touch kernel.py).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

from numba import njit

# Columns of one chamber's row of the chamber-state array (kernel ``st`` (n_ch, N_COL), the driver's
# ``CycleResult.states`` (n_out, n_ch, N_COL)). Module-level ints so that @njit code can use them.
COL_P = 0        # pressure [Pa]
COL_T = 1        # temperature [K]
COL_X = 2        # vapour quality [-], negative outside the dome
COL_H = 3        # specific enthalpy [J/kg]
COL_S = 4        # specific entropy [J/kg/K]
COL_RHO = 5      # density [kg/m3]
COL_V = 6        # volume [m3]
COL_DV = 7       # dV/dtheta [m3/rad]
COL_A_WALL = 8   # wall area [m2]
N_COL = 9


class Col:
    """The chamber-state columns by name for Python callers (``states[:, :, Col.P]``)."""

    P = COL_P
    T = COL_T
    X = COL_X
    H = COL_H
    S = COL_S
    RHO = COL_RHO
    V = COL_V
    DV = COL_DV
    A_WALL = COL_A_WALL
    N = N_COL


# Index of element ``i`` of each block of y (chamber i, or path j for the path blocks).
@njit(cache=True, inline="always")
def i_mass(n: int, i: int) -> int:
    return i


@njit(cache=True, inline="always")
def i_energy(n: int, i: int) -> int:
    return n + i


@njit(cache=True, inline="always")
def i_film(n: int, i: int) -> int:
    return 2 * n + i


@njit(cache=True, inline="always")
def i_path_mass(n: int, k: int, j: int) -> int:
    return 3 * n + j


@njit(cache=True, inline="always")
def i_path_enthalpy(n: int, k: int, j: int) -> int:
    return 3 * n + k + j


@njit(cache=True, inline="always")
def i_work(n: int, k: int, i: int) -> int:
    return 3 * n + 2 * k + i


@njit(cache=True, inline="always")
def i_heat(n: int, k: int, i: int) -> int:
    return 4 * n + 2 * k + i


@njit(cache=True, inline="always")
def i_film_enthalpy(n: int, k: int, i: int) -> int:
    return 5 * n + 2 * k + i


@njit(cache=True, inline="always")
def i_path_back(n: int, k: int, j: int) -> int:
    return 6 * n + 2 * k + j


@njit(cache=True, inline="always")
def n_controlled(n: int) -> int:
    """Length of the controlled head of y (mass, energy, film); the accumulators follow it."""
    return 3 * n


@njit(cache=True, inline="always")
def n_state(n: int, k: int) -> int:
    """Length of y."""
    return 6 * n + 3 * k


def _block(index: Callable, head: tuple, count: int) -> slice:
    # the compiled index functions' plain-Python bodies: the same arithmetic, no dispatch from Python
    start = index.py_func(*head, 0)
    return slice(start, start + count)


class Layout(NamedTuple):
    """Slices of the blocks of y for ``n`` chambers and ``k`` paths (Python side: driver, tests)."""

    n: int
    k: int

    @property
    def size(self) -> int:
        return n_state.py_func(self.n, self.k)

    @property
    def controlled(self) -> slice:
        return slice(0, n_controlled.py_func(self.n))

    @property
    def accumulators(self) -> slice:
        return slice(n_controlled.py_func(self.n), self.size)

    @property
    def mass(self) -> slice:
        return _block(i_mass, (self.n,), self.n)

    @property
    def energy(self) -> slice:
        return _block(i_energy, (self.n,), self.n)

    @property
    def film(self) -> slice:
        return _block(i_film, (self.n,), self.n)

    @property
    def path_mass(self) -> slice:
        return _block(i_path_mass, (self.n, self.k), self.k)

    @property
    def path_enthalpy(self) -> slice:
        return _block(i_path_enthalpy, (self.n, self.k), self.k)

    @property
    def work(self) -> slice:
        return _block(i_work, (self.n, self.k), self.n)

    @property
    def heat(self) -> slice:
        return _block(i_heat, (self.n, self.k), self.n)

    @property
    def film_enthalpy(self) -> slice:
        return _block(i_film_enthalpy, (self.n, self.k), self.n)

    @property
    def path_back(self) -> slice:
        return _block(i_path_back, (self.n, self.k), self.k)

