"""Validation gates against the thesis's measured tables, with the calibrated machine files.

Tolerances (the issue's, not widened), one test per measured point:
- torque within +-5 % of the measurement, (sim - measured)/|measured|;
- steam mass flow within +-15 %;
- SQA exhaust dryness within +-0.02 (absolute, sim - measured; issue 10).
A point the calibrated model misses is listed in validation_data/known_misses.csv with its cause
(expander_sim/validation/known_misses.py reads it) and runs as a strict xfail: it must still miss its gate
(an ``OutsideGate``), and it turns the suite red the day it passes, until the list is updated
(``expsim validate --write-known-misses``). A known miss that fails any other way (no convergence, an
exception) is a plain failure. The blind 15 bar nitrogen points have no measurement: predicted, not tested.

The Wankel points are marked slow: they cost 0.15-0.7 s each (``--durations``), the piston machines'
0.02-0.06 s, so the uni-flow and counter-flow gates stay in the fast set.
"""
from __future__ import annotations

import pytest

from expander_sim.validation import data, sqa_line
from expander_sim.validation.compare import load_spec_cache, simulate, sqa_quality, table_torque
from expander_sim.validation.known_misses import ABSOLUTE, GATE, key, load_known_misses

SPECS = load_spec_cache()
KNOWN = load_known_misses()
TORQUE = [r for r in data.load_torque(status="measured") if r["fluid"] in ("steam", "nitrogen")]
MASS = data.load_mass_flow(flag="m")
DRY = data.load_dryness()


class OutsideGate(AssertionError):
    """A measured point outside its gate: the only failure a known miss's strict xfail accepts."""


def _id(r: dict) -> str:
    return f"{r['machine']}-{r['inlet']}-{r['fluid']}-{r['p_supply_bar']:g}bar-{r['rpm']}rpm"


def _params(quantity: str, rows: list[dict]) -> list:
    out = []
    for r in rows:
        marks = [pytest.mark.slow] if r["machine"] == "wankel" else []
        miss = KNOWN.get(key(quantity, r))
        if miss is not None:
            # an XPASS(strict) prints this reason: it says which list to update
            marks.append(pytest.mark.xfail(strict=True, raises=OutsideGate,
                                           reason=f"known miss (known_misses.csv): {miss['likely_cause']}"))
        out.append(pytest.param(r, marks=marks, id=_id(r)))
    return out


def _gate(quantity: str, sim: float, meas: float) -> None:
    if quantity in ABSOLUTE:
        if abs(sim - meas) > GATE[quantity]:
            raise OutsideGate(f"{quantity} {sim - meas:+.3f} outside +-{GATE[quantity]:g}")
        return
    err = data.relative_error(sim, meas)
    if abs(err) > GATE[quantity]:
        raise OutsideGate(f"{quantity} {100 * err:+.1f} % outside +-{100 * GATE[quantity]:g} %")


@pytest.mark.parametrize("row", _params("torque", TORQUE))
def test_torque_point(row):
    res = simulate(row, spec=SPECS(row["machine"]))
    assert res.converged
    _gate("torque", table_torque(res), row["torque_measured_Nm"])


@pytest.mark.parametrize("row", _params("mass_flow", MASS))
def test_steam_mass_flow(row):
    res = simulate(row, spec=SPECS(row["machine"]))
    assert res.converged
    _gate("mass_flow", res.mass_flow_kg_s, row["mass_flow_kg_s"])


@pytest.mark.parametrize("row", _params("exhaust_quality", DRY))
def test_exhaust_dryness(row):
    # the SQA's dryness, (h - h_f)/(h_g - h_f) at the exhaust pressure, against the model's (compare.sqa_quality),
    # the exhaust line carrying the flow the rig weighed during that SQA run
    res = simulate(row, spec=SPECS(row["machine"]))
    assert res.converged
    x = sqa_quality(res, line_flow=sqa_line.rig_flow(row))
    assert x is not None
    _gate("exhaust_quality", x, row["x_exhaust"])


def test_known_misses_are_real_points_with_causes():
    measured = ({key("torque", r) for r in TORQUE} | {key("mass_flow", r) for r in MASS}
                | {key("exhaust_quality", r) for r in DRY})
    for k, m in KNOWN.items():
        assert k in measured, f"known miss {k} is not a measured point"
        assert m["likely_cause"] and m["likely_cause"] != "to be analysed", f"{k} has no cause"
