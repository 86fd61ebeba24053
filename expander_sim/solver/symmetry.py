"""Rotational symmetry of a machine's chambers: the cyclic steady state from one 1/n of the cycle.

The Wankel's three chambers are one chamber three times: chamber c + 1 passes every port and seal 360 shaft
degrees after chamber c (a third of the 1080 degree cycle) and has the same volume, wall and paths. Its
cyclic steady state has the same symmetry, x_(c+1)(theta) = x_c(theta - cycle/n), so at the end of a window of
cycle/n the chambers hold each other's start states, x_(c+1)(cycle/n) = x_c(0). The cyclic steady state is
then the fixed point of a shorter map: integrate all chambers over one window and relabel them, chamber c
starting the next window from chamber c + 1's end state. Each map costs 1/n of a cycle; the settled state
and the figures are those of the full cycle (the same fixed point), because over one window the n
chambers together pass every phase of the chamber cycle once:

    full-cycle integral of chamber c's work, heat, film enthalpy = the window integrals summed over chambers
    full-cycle integral of path j = the window integrals summed over j's orbit j, s(j), s(s(j)), ...

with s the path that chamber-shifted path j becomes. The mass and energy residuals over a window are as
exact a test as over the cycle: at the symmetric steady state the chambers' end states are their start
states relabelled, so the stored mass and energy are the same at both ends of the window.

The symmetry is read off the sampled arrays (volumes, areas, every path's effective area row and its ends,
the wall model rows), not assumed from the machine's name: a machine that is not symmetric to round-off (a
user file with one odd port) runs full cycles. The same idea is the periodic boundary condition of
scroll and screw simulators, whose pockets repeat by a fraction of a shaft turn (e.g. Bell et al., PDSim,
Int. J. Refrig. 2012; Ziviani et al., Appl. Energy 181, 2016, 155-170).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernel import MachineArrays
from .state import Layout

# relative tolerance of "the same" for two sampled rows (they are computed the same way from shifted angles:
# equal to round-off)
SAME_REL = 1e-9


@dataclass(frozen=True)
class Symmetry:
    """The machine's chambers repeat every cycle/n: chamber c + 1 is chamber c shifted by ``cycle / n``.

    ``path_next[j]``: the path chamber-shifted path j becomes; ``orbit[j]``: the paths j, s(j), ... (n each)."""

    n: int
    path_next: np.ndarray
    orbit: np.ndarray

    def window(self, mach: MachineArrays) -> MachineArrays:
        """``mach`` integrated over one window (cycle / n) instead of the cycle."""
        return mach._replace(span=mach.cycle / self.n)

    def relabel(self, y: np.ndarray, lay: Layout) -> np.ndarray:
        """The state to start the next window from: chamber c takes chamber c + 1's end state (controlled
        states; the accumulators are reset at every window start)."""
        out = y.copy()
        nxt = (np.arange(self.n) + 1) % self.n
        for block in (lay.mass, lay.energy, lay.film):
            out[block] = y[block][nxt]
        return out

    def unfold(self, figs: dict, lay: Layout) -> dict:
        """The full-cycle figures of a window's (see the module docstring); relative residuals unchanged."""
        out = dict(figs)
        for key in ("work_J", "m_in_kg", "m_out_kg", "m_back_kg", "H_in_J", "H_out_J", "film_change_kg"):
            out[key] = figs[key] * self.n
        for key in ("work_chamber_J", "heat_J"):
            out[key] = np.full(self.n, figs[key].sum())
        for key in ("path_mass_kg", "path_enthalpy_J", "path_back_kg"):
            out[key] = figs[key][self.orbit].sum(axis=1)
        return out


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), 1e-300)
    return bool(np.max(np.abs(a - b)) <= SAME_REL * scale)


def _same_walls(mach: MachineArrays) -> bool:
    n = mach.V.shape[0]
    return not np.any(mach.heat_model != mach.heat_model[0]) and all(_same(mach.heat_par[c], mach.heat_par[0])
                                                                   for c in range(n))


# the sampled arrays the symmetry is read from besides the wall model's rows
_GEOMETRY = ("V", "dV", "A_wall", "path_a", "path_b", "CA")


def rotational_symmetry(mach: MachineArrays, supply: list[int], exhaust: list[int],
                        known: tuple[MachineArrays, Symmetry | None] | None = None) -> Symmetry | None:
    """The chambers' rotational symmetry (chamber c + 1 = chamber c shifted by cycle/n, n the number of
    chambers), or None when the sampled arrays do not have it to round-off (then the cycle is integrated
    whole). ``supply``/``exhaust``: the paths the mass in and out are counted on (they must map onto
    themselves). ``known``: arrays already read and their answer; when ``mach`` holds the same geometry
    arrays (the same objects: a machine with a new wall temperature) only its wall rows are checked."""
    if known is not None and all(getattr(mach, f) is getattr(known[0], f) for f in _GEOMETRY):
        return known[1] if known[1] is not None and _same_walls(mach) else None
    n, n_grid = mach.V.shape
    if n < 2 or n_grid % n:
        return None
    shift = n_grid // n
    nxt = (np.arange(n) + 1) % n
    for rows in (mach.V, mach.dV, mach.A_wall):
        if not all(_same(rows[nxt[c]], np.roll(rows[c], shift)) for c in range(n)):
            return None
    if not _same_walls(mach):
        return None

    def moved(node: int) -> int:
        return int(nxt[node]) if node < n else int(node)  # reservoirs stay

    k = mach.CA.shape[0]
    path_next = np.full(k, -1, dtype=np.int64)
    taken = np.zeros(k, dtype=bool)
    for j in range(k):
        a, b = moved(int(mach.path_a[j])), moved(int(mach.path_b[j]))
        row = np.roll(mach.CA[j], shift)
        for i in range(k):
            if not taken[i] and mach.path_a[i] == a and mach.path_b[i] == b and _same(mach.CA[i], row):
                path_next[j] = i
                taken[i] = True
                break
        if path_next[j] < 0:
            return None
    for counted in (supply, exhaust):
        if set(int(path_next[j]) for j in counted) != set(counted):
            return None
    orbit = np.empty((k, n), dtype=np.int64)
    for j in range(k):
        orbit[j, 0] = j
        for r in range(1, n):
            orbit[j, r] = path_next[orbit[j, r - 1]]
        if path_next[orbit[j, n - 1]] != j:  # the orbit must close after n shifts
            return None
    return Symmetry(n=n, path_next=path_next, orbit=orbit)
