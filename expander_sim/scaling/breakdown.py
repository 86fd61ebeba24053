"""Loss breakdown of one operating point, as fractions of the isentropic power of the mass admitted
(P_s = m_in dh_s / t_cycle), that close with the brake efficiency by construction:

    eta_brake + friction + leakage + heat + throttling + recompression + incomplete_expansion = 1

Definition (a cascade of three runs at the same point and command timing; docs/SCALING.md):

* run 0, every loss on (the point itself): eta_i0 = W_i0 / (m_in0 dh_s), eta_b0 = W_b0 / (m_in0 dh_s);
  ``friction`` = eta_i0 - eta_b0 (the friction torque over P_s, exact).
* run 1, leakage off (heat, condensation, friction on): ``leakage`` = eta_i1 - eta_i0.
* run 2, every loss off, with traces (an adiabatic, leak-free machine that still has its valves, ports and
  clearance): ``heat`` = eta_i2 - eta_i1 (wall heat and condensation together).
  What is left, 1 - eta_i2, is the loss of the ideal-gas-path cycle; it is split on run 2's p-V traces:
  - ``throttling``: the p-V area lost to the pressure drop across the inlet while the chamber fills,
    sum over chambers of the integral of (p_supply - p) dV where dV > 0 and a supply path flows in;
  - ``recompression``: work done on the gas above the back pressure while the volume shrinks,
    integral of (p - p_exhaust) (-dV) where dV < 0 and p > p_exhaust (includes exhaust pumping; the part
    of it the re-expansion gives back before the next admission is counted in the remainder);
  - ``incomplete_expansion``: the remainder, 1 - eta_i2 - throttling - recompression: the blow-down of
    the charge at release (exhaust opening above the back pressure) and the charge that blows straight
    through while the inlet is still open after the exhaust opened (``blow_through_mass_fraction``
    reports that mass), with everything the two areas above do not capture (so it can be negative where
    recompression work is recovered).
  Each of these three is over run 2's own isentropic work m_in2 dh_s.

Limits: the cascade is order dependent (leakage is removed first, then heat); each run has its own
admitted mass, so the terms are efficiency differences, not shares of one power; run 2's pV split is a
first-law area split, not an entropy-generation (exergy) accounting.
"""
from __future__ import annotations

import math

import numpy as np

from .optimise import isentropic_power

LOSS_KEYS = ("throttling", "incomplete_expansion", "recompression", "heat", "leakage", "friction")


def _eta_i(r: dict) -> float:
    ps = isentropic_power(r)
    return r["power_indicated_W"] / ps if ps > 0 else math.nan


def pv_areas(r2: dict, supply_paths: list[tuple[int, int]]) -> tuple[float, float]:
    """(throttling, recompression) work per cycle [J] from a run's traces (module docstring).
    ``supply_paths``: (path index, chamber index) of each path from the supply."""
    th = np.radians(np.asarray(r2["theta_deg"], dtype=float))
    flows = [np.asarray(p["mdot_kg_s"], dtype=float) for p in r2["paths"]]
    p_sup, p_ex = r2["p_supply_Pa"], r2["p_exhaust_Pa"]
    thr = rec = 0.0
    dth = np.diff(np.append(th, th[0] + math.radians(r2["cycle_deg"])))   # periodic grid spacing
    for i, ch in enumerate(r2["chambers"]):
        p = np.asarray(ch["p_Pa"], dtype=float)
        dV = np.asarray(ch["dV_m3_rad"], dtype=float)
        filling = np.zeros(th.size, dtype=bool)
        for j, k in supply_paths:
            if k == i:
                filling |= flows[j] > 0
        m_thr = filling & (dV > 0)
        thr += float(np.sum(((p_sup - p) * dV * dth)[m_thr]))
        m_rec = (dV < 0) & (p > p_ex)
        rec += float(np.sum(((p - p_ex) * (-dV) * dth)[m_rec]))
    return thr, rec


def blow_through_fraction(r2: dict, supply_paths: list[tuple[int, int]],
                          exhaust_paths: list[tuple[int, int]]) -> float:
    """Fraction of the admitted mass that enters a chamber while it is discharging to the exhaust (the
    inlet still open after the exhaust opened): it passes through without expanding. A diagnostic inside
    ``incomplete_expansion``, not a separate term."""
    th = np.radians(np.asarray(r2["theta_deg"], dtype=float))
    dth = np.diff(np.append(th, th[0] + math.radians(r2["cycle_deg"])))
    flows = [np.asarray(p["mdot_kg_s"], dtype=float) for p in r2["paths"]]
    m_in = m_thru = 0.0
    for j, k in supply_paths:
        out = np.zeros(th.size, dtype=bool)
        for je, ke in exhaust_paths:
            if ke == k:
                out |= flows[je] > 0
        dm = np.clip(flows[j], 0.0, None) * dth
        m_in += float(dm.sum())
        m_thru += float(dm[out].sum())
    return m_thru / m_in if m_in > 0 else math.nan


def exhaust_path_chambers(case_kw: dict) -> list[tuple[int, int]]:
    """(path index, chamber) of the paths to the exhaust of the loss-free case."""
    case = _loss_free_case(case_kw)
    return [(j, int(case.mach.path_a[j])) for j in case.exhaust_paths]


def _loss_free_case(case_kw: dict):
    import inspect

    from ..assemble import assemble

    names = inspect.signature(assemble).parameters
    return assemble(**{k: v for k, v in _without_losses(case_kw).items() if k in names}, losses="none")


# the keywords of a wall that a loss-free run has none of (assemble refuses them without heat or friction)
_WALL_KEYS = ("losses", "T_wall", "heat_model", "wall")


def _without_losses(case_kw: dict) -> dict:
    """``case_kw`` for a loss-free run: without the losses and the wall's keywords."""
    return {k: v for k, v in case_kw.items() if k not in _WALL_KEYS}


def supply_path_chambers(case_kw: dict) -> list[tuple[int, int]]:
    """(path index, chamber) of the paths from the supply of the loss-free case (as run 2 has them)."""
    case = _loss_free_case(case_kw)
    return [(j, int(case.mach.path_b[j])) for j in case.supply_paths]


def loss_breakdown(case_kw: dict, r0: dict) -> dict:
    """Fractions of :data:`LOSS_KEYS` for the point ``case_kw`` (run_case keywords without ``losses``,
    with the command timing fixed) whose all-losses Result dict is ``r0``; plus ``eta_brake`` and the
    ``closure`` eta_brake + sum(fractions) (1 by construction; a check of the bookkeeping)."""
    from ..api import run_case

    kw = {k: v for k, v in case_kw.items() if k not in ("losses", "traces")}
    r1 = run_case(losses="heat,condensation,friction", **kw).to_dict()
    r2 = run_case(losses="none", traces=True, **_without_losses(kw)).to_dict()
    ps0 = isentropic_power(r0)
    eta_b0 = r0["power_brake_W"] / ps0 if ps0 > 0 else math.nan
    eta_i0, eta_i1, eta_i2 = _eta_i(r0), _eta_i(r1), _eta_i(r2)
    sp = supply_path_chambers(kw)
    thr_J, rec_J = pv_areas(r2, sp)
    blow = blow_through_fraction(r2, sp, exhaust_path_chambers(kw))
    ws2 = isentropic_power(r2) * (math.radians(r2["cycle_deg"]) / (r2["rpm"] * 2 * math.pi / 60.0))
    thr = thr_J / ws2 if ws2 > 0 else math.nan
    rec = rec_J / ws2 if ws2 > 0 else math.nan
    fr = {
        "friction": eta_i0 - eta_b0,
        "leakage": eta_i1 - eta_i0,
        "heat": eta_i2 - eta_i1,
        "throttling": thr,
        "recompression": rec,
        "incomplete_expansion": 1.0 - eta_i2 - thr - rec,
    }
    return {"loss_fractions": {k: fr[k] for k in LOSS_KEYS}, "eta_brake": eta_b0,
            "isentropic_power_W": ps0, "closure": eta_b0 + sum(fr.values()),
            "eta_indicated_no_leakage": eta_i1, "eta_indicated_ideal_gas_path": eta_i2,
            "blow_through_mass_fraction": blow,
            "converged_breakdown": bool(r1["converged"] and r2["converged"]),
            "breakdown_reason": "; ".join(f"loss breakdown, {what} run: {r['convergence_reason']}"
                                          for what, r in (("leak-free", r1), ("loss-free ideal-path", r2))
                                          if not r["converged"]) or None}
