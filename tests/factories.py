"""Test factories: the kernel's ``MachineArrays`` and the small piston machine several tests integrate.

Each test states only what it varies; everything else is a sealed, rigid, adiabatic chamber over one
2 pi cycle. The kernel's array layout (shapes, int64 indices, contiguous float rows) lives here once.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from expander_sim.losses.wall import N_PAR
from expander_sim.solver.kernel import MachineArrays
from expander_sim.solver.steps import event_angles

Grid = float | np.ndarray


def _grid(value: Grid, rows: int, n_grid: int) -> np.ndarray:
    """A (rows, n_grid) float array from a scalar, one row to repeat, or the full array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full((rows, n_grid), float(a))
    if a.ndim == 1:
        return np.array(np.broadcast_to(a, (rows, a.size)))   # a writable copy: numba types a read-only
    return np.ascontiguousarray(a)                            # view differently (one more compilation)


def _n_grid(n_grid: int | None, *arrays: Grid | None) -> int:
    """The grid length: given, or read from the first sampled array, else 720 (0.5 deg)."""
    if n_grid is not None:
        return n_grid
    for a in arrays:
        if a is not None and np.ndim(a) > 0:
            return np.shape(a)[-1]
    return 720


def machine_arrays(*, n_ch: int = 1, n_grid: int | None = None, cycle: float = 2 * math.pi,
                   omega: float = 100.0, V: Grid = 1e-5, dV: Grid = 0.0, A_wall: Grid = 0.0,
                   paths: Sequence[tuple[int, int]] = (), CA: Grid | None = None,
                   res_p: Sequence[float] = (), res_h: Sequence[float] | None = None,
                   res_s: Sequence[float] | None = None, heat_model: int | Sequence[int] = 0,
                   heat_par: np.ndarray | None = None) -> MachineArrays:
    """A ``MachineArrays`` for the kernel; defaults: ``n_ch`` sealed rigid 10 cc chambers, no wall heat.

    ``V``, ``dV``, ``A_wall``: scalar, one sampled row (used for every chamber) or (n_ch, n_grid).
    ``paths``: (node a, node b) per flow path; nodes 0..n_ch-1 are chambers, n_ch.. the reservoirs.
    ``CA``: scalar or (n_paths, n_grid) effective areas [m2] (default zero). ``res_h``/``res_s`` default
    to zeros (the tests that use them pass a real state). ``heat_par``: one row of N_PAR for every
    chamber or (n_ch, N_PAR); default zeros.
    """
    n = _n_grid(n_grid, V, dV, A_wall, CA)
    n_res = len(res_p)
    par = np.zeros((n_ch, N_PAR)) if heat_par is None else _grid(heat_par, n_ch, N_PAR)
    CA = _grid(0.0 if CA is None else CA, len(paths), n)
    return MachineArrays(
        cycle=float(cycle), omega=float(omega),
        V=_grid(V, n_ch, n), dV=_grid(dV, n_ch, n), A_wall=_grid(A_wall, n_ch, n),
        path_a=np.array([a for a, _ in paths], dtype=np.int64),
        path_b=np.array([b for _, b in paths], dtype=np.int64),
        CA=CA, events=event_angles(CA, float(cycle)),
        res_p=np.array(res_p, dtype=float),
        res_h=np.zeros(n_res) if res_h is None else np.array(res_h, dtype=float),
        res_s=np.zeros(n_res) if res_s is None else np.array(res_s, dtype=float),
        heat_model=np.array(np.broadcast_to(heat_model, (n_ch,)), dtype=np.int64),
        heat_par=par)


# the small two-valve piston machine (after PDSim's example): 20 cc swept, 3 cc clearance, a 6 mm
# suction port open 0-45 deg and a discharge port open 180-315 deg, 377 rad/s
PISTON_VD, PISTON_V0, PISTON_PORT_D = 20e-6, 3e-6, 0.006


def piston_volume(n: int = 1440) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crank angle, volume and dV/dtheta of the piston test machine (cosine stroke)."""
    th = np.arange(n) * 2 * math.pi / n
    return th, PISTON_V0 + PISTON_VD / 2 * (1 - np.cos(th)), PISTON_VD / 2 * np.sin(th)


def piston_machine(fl, *, n: int = 1440, p_sup: float = 501325.0, p_ex: float = 50132.5,
                   T_sup: float = 298.15, A_wall: Grid = 1e-3, heat_model: int = 0,
                   heat_par: np.ndarray | None = None):
    """The piston test machine between a supply and an exhaust reservoir (both at ``T_sup``).

    Returns (mach, y0, rho_supply, h_supply, dh_isentropic): the arguments ``solve_cycles`` needs, the
    chamber starting at the exhaust state.
    """
    th, V, dV = piston_volume(n)
    A = math.pi * PISTON_PORT_D ** 2 / 4
    CAs = np.where(th <= math.pi / 4, A * (1 - np.cos(8 * th)) / 2, 0.0)
    CAd = np.where((th >= math.pi) & (th <= 7 * math.pi / 4), A * (1 - np.cos(4 * th)) / 2, 0.0)
    sup = fl.state_pT(p_sup, T_sup)
    ex = fl.state_pT(p_ex, T_sup)
    f = lambda d: float(np.asarray(d))  # noqa: E731 - the fluid returns 0-d arrays
    mach = machine_arrays(omega=377.0, V=V, dV=dV, A_wall=A_wall, paths=[(1, 0), (0, 2)],
                          CA=np.vstack([CAs, CAd]), res_p=[p_sup, p_ex], res_h=[f(sup["h"]), f(ex["h"])],
                          res_s=[f(sup["s"]), f(ex["s"])], heat_model=heat_model, heat_par=heat_par)
    y0 = np.array([f(ex["rho"]) * V[0], f(ex["rho"]) * V[0] * f(ex["u"]), 0.0])
    dh = f(sup["h"]) - f(fl.h_ps(p_ex, f(sup["s"])))
    return mach, y0, f(sup["rho"]), f(sup["h"]), dh


def data_root_copy(tmp_path, monkeypatch, edits: dict | None = None):
    """A copy of the data root (machines, valves, measured tables) under ``tmp_path``, made the run's data root
    (EXPSIM_DATA), with ``edits``: {relative path: (old text, new text)} applied once each. Returns its path."""
    import shutil

    from expander_sim.paths import data_root

    for d in ("geometries", "valves", "validation_data"):
        shutil.copytree(data_root() / d, tmp_path / d)
    for rel, (old, new) in (edits or {}).items():
        f = tmp_path / rel
        text = f.read_text(encoding="utf-8")
        assert old in text, (rel, old)
        f.write_text(text.replace(old, new, 1), encoding="utf-8")
    monkeypatch.setenv("EXPSIM_DATA", str(tmp_path))
    return tmp_path
