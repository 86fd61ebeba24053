"""The thesis's maximum powers at speeds its torque tables do not cover: compared, never fitted, never gated.

Table 3-10 (steam) and App. Table 16 (nitrogen) give each configuration's maximum power, and the text the
speed it occurred at (``other_measurements.csv``, ``max_power``). Where that speed has no row in the
series' torque table, P / (2 pi n) is the only measured torque there: the Wankel with ports at 2000 rpm in
10 and 15 bar steam and at 1500 rpm in nitrogen (its tables stop at 700 rpm), the uni-flow's injector at
10 bar (no torque table at all). They test how the model, fitted at 100-700 rpm, carries over in speed.

Why the power is read as the table's torque x omega (transducer + motored friction, compare.table_torque):
where a maximum power falls on a tabulated speed it matches that row's table torque within 0-5.1 % (the
Wankel's solenoid configuration, 46.70 W against 0.9063 N m at 500 rpm; the uni-flow's nitrogen, 21.12 W
against 0.3361 N m at 600 rpm) but for the uni-flow's steam, 47.70 W against 0.5062 N m at 600 rpm
(validation_data/README, item 20), so a figure here carries a few per cent of that doubt. Each point runs
at its series' operating conditions (operating_conditions.csv; a series without a row, at those of the
nearest supply pressure of the same configuration and fluid, with its own supply pressure).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from . import data
from .compare import simulate_tasks


@dataclass(frozen=True)
class SummaryPower:
    """A maximum power at a speed outside its series' torque table, and the torque it implies."""

    machine: str
    inlet: str
    fluid: str
    p_supply_bar: float
    rpm: float
    power_W: float
    source: str
    conditions_bar: float  # the supply pressure of the operating-conditions row the point runs with

    @property
    def torque_Nm(self) -> float:
        """P / omega [N m]: the table torque at that speed (module docstring; compare.table_torque is the
        model's figure of it)."""
        return self.power_W / (2.0 * math.pi * self.rpm / 60.0)

    @property
    def row(self) -> dict:
        """The point as a torque.csv-like row (the series whose conditions it runs with)."""
        return {"machine": self.machine, "inlet": self.inlet, "fluid": self.fluid,
                "p_supply_bar": self.conditions_bar, "rpm": int(self.rpm) if self.rpm.is_integer() else self.rpm}


def outside_powers(machines=None) -> list[SummaryPower]:
    """Every ``max_power`` of other_measurements.csv (of ``machines``, or all) whose speed has no row in its
    series' torque table."""
    tabulated = {(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"], r["rpm"]) for r in data.load_torque()}
    series = {(r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"]) for r in data.load_operating_conditions()}
    out = []
    for r in data.load_other_measurements("max_power"):
        if machines is not None and r["machine"] not in machines:
            continue
        key = (r["machine"], r["inlet"], r["fluid"], r["p_supply_bar"])
        if r["rpm"] is None or (*key, r["rpm"]) in tabulated:
            continue
        same = sorted((s[3] for s in series if s[:3] == key[:3]), key=lambda p: abs(p - key[3]))
        if not same:
            continue
        out.append(SummaryPower(*key, float(r["rpm"]), float(r["value"]), r["source"], same[0]))
    return out


def summary_records(spec_for: Callable | None = None, executor=None, machines=None) -> list[dict]:
    """Each :func:`outside_powers` figure against the model's table torque at its speed: ``measured`` and
    ``sim`` [N m], ``error_sim`` (sim - measured) / |measured| and the model's power [W]."""
    figs = outside_powers(machines)
    tasks = [(f.row, None, None if f.conditions_bar == f.p_supply_bar else f.p_supply_bar) for f in figs]
    out = []
    for f, res in zip(figs, simulate_tasks(tasks, spec_for, executor, catch=True)):
        sim = res.get("torque_table_Nm")
        out.append({"machine": f.machine, "inlet": f.inlet, "fluid": f.fluid, "p_supply_bar": f.p_supply_bar,
                    "rpm": f.rpm, "power_measured_W": f.power_W, "measured": f.torque_Nm, "sim": sim,
                    "power_sim_W": None if sim is None else sim * 2.0 * math.pi * f.rpm / 60.0,
                    "mass_flow_sim_kg_s": res.get("mass_flow_kg_s"), "T_wall_K": res.get("T_wall_K"),
                    "error_sim": None if sim is None else data.relative_error(sim, f.torque_Nm),
                    "conditions_bar": f.conditions_bar, "source": f.source,
                    "error_message": res.get("error_message")})
    return out
