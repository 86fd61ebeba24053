"""The validation's step and pressure-end runs warm-started from their point's base state (intervals.py)
against the same runs cold-started: the sensitivities, hence the 95 % intervals, agree within the
finite-difference noise.

Tolerance: every interval bound within TOL_HALF_WIDTH = 2 % of the interval's half-width of the
cold-started one. Why 2 %: each run converges to its cyclic steady state only within the solver's
cycle-to-cycle tolerance (tol_cycle 1e-4 of work and mass flow), from whichever side it starts, so a step
response y(x + h) - y(x) of a few per cent of y carries ~1 % noise either way; 2 % of the half-width is
that noise, not a model change. The base runs are the same cold-started runs either way: equal bit for bit.

The intervals here need a few points only, not the 54 joint fit points behind the real joint covariance:
each pair's covariance is the shape of its prior (a uniform distribution over each fitted parameter's
calibration range) scaled so that the parameters' half-width of the cold-started runs is PARAM_HALF_WIDTH
= 5 % of the prediction, the size `expsim validate` reports (a wider interval would hide larger
differences); the parameters' and the supply pressure's parts are checked each on its own. `expsim validate
--json` on the whole set agreed with the cold-started main within 0.7 % of the half-width (benches/
bench_validate.py measures it).
"""
from __future__ import annotations

import numpy as np
import pytest

from expander_sim.executor import Executor
from expander_sim.validation import compare, intervals, uncertainty

TOL_HALF_WIDTH = 0.02
PARAM_HALF_WIDTH = 0.05

# one point per machine-and-inlet pair (both fluids, explicit and stiff cases, and the uni-flow's injector, fitted on
# nothing of its own: its steps are its machine's joint parameters, friction among them, which a fixed-wall run's
# cycles do not see: exactly no change in its indicated torque and flow, warm or cold)
POINTS = [("uniflow", "solenoid", "steam", 200), ("uniflow", "injector", "nitrogen", 700),
          ("wankel", "port", "steam", 500), ("wankel", "solenoid", "nitrogen", 400),
          ("counterflow", "solenoid", "steam", 200)]


def _rows() -> list[dict]:
    rows = []
    for m, inlet, fluid, rpm in POINTS:
        every = compare.torque_rows([m]) + compare.mass_flow_rows([m]) + compare.dryness_rows([m])
        rows.append(next(r for r in every if (r["inlet"], r["fluid"], r["rpm"]) == (inlet, fluid, rpm)))
    return rows


def _interval(pr: intervals.PointRuns, quantity: str, z: float, c_scale: float, part: str) -> tuple[float, float]:
    """The interval from the supply pressure's range alone (``part`` "pressure") or the parameters' alone."""
    if part == "pressure":
        var = uncertainty.input_variance(pr.value(quantity, pr.p_lo), pr.value(quantity, pr.p_hi), pr.p_distribution)
    else:
        var = c_scale * uncertainty.linear_variance(pr.gradient(quantity), _prior(pr))
    return uncertainty.interval(pr.value(quantity), [var], z)


def _prior(pr: intervals.PointRuns) -> np.ndarray:
    return np.diag([(q["hi"] - q["lo"]) ** 2 / 12.0 for q in pr.params])


def _c_scale(pr: intervals.PointRuns, quantity: str, z: float) -> float:
    """The factor on the prior that makes the parameters' half-width PARAM_HALF_WIDTH of |y|."""
    if not pr.params:
        return 0.0
    var = uncertainty.linear_variance(pr.gradient(quantity), _prior(pr))
    return (PARAM_HALF_WIDTH * abs(pr.value(quantity)) / z) ** 2 / var


@pytest.mark.slow  # ~60 runs cold and warm (~20 s on 2 cores)
def test_warm_started_steps_give_the_cold_started_intervals():
    rows = _rows()
    specs = compare.load_spec_cache()
    settings = uncertainty.load_settings()
    z = settings["confidence"]["z"]
    with Executor() as ex:
        warm = intervals.run_predictions(rows, specs, executor=ex, settings=settings, warm=True)
        cold = intervals.run_predictions(rows, specs, executor=ex, settings=settings, warm=False)
    checked = 0
    for k, pw in warm.points.items():
        pc = cold.points[k]
        assert pw.base == pc.base  # the same cold-started run
        assert pw.base["error_message"] is None
        for quantity in ("torque", "mass_flow"):
            if pc.params:  # a step the case does not use: exactly no change, warm or cold (api.case_digest)
                gw, gc = pw.gradient(quantity), pc.gradient(quantity)
                assert [g == 0.0 for g in gw] == [g == 0.0 for g in gc], (k, quantity, gw, gc)
            assert None not in (pw.value(quantity), pw.value(quantity, pw.p_lo), pw.value(quantity, pw.p_hi))
            c_scale = _c_scale(pc, quantity, z)
            for part in ("pressure", "parameters") if pc.params else ("pressure",):
                iw, ic = _interval(pw, quantity, z, c_scale, part), _interval(pc, quantity, z, c_scale, part)
                hw = (ic[1] - ic[0]) / 2
                assert hw > 0
                for bw, bc in zip(iw, ic):
                    assert abs(bw - bc) <= TOL_HALF_WIDTH * hw, (k, quantity, part, iw, ic)
                checked += 1
    assert checked == 2 * 2 * len(POINTS)


def test_a_step_the_case_does_not_use_is_the_base_run():
    """A nitrogen run has no condensation: a step of the condensation coefficient leaves every input of the
    solve as it was (api.case_digest), so the run is the base run itself (its sensitivity exactly 0, as a
    cold-started run gives it); a step of a parameter it uses is solved."""
    from expander_sim.api import run_case, run_case_state

    kw = dict(geometry="wankel", inlet="port", fluid="nitrogen", p_supply=10e5, rpm=500.0, T_wall=300.0)
    base, state = run_case_state(**kw)
    same = run_case(params={"h_cond": 1.2 * base_value("wankel", "port", "h_cond")}, start=state, **kw)
    assert same.to_dict() == base.to_dict()
    other = run_case(params={"apex_gap_m": 1.2 * base_value("wankel", "port", "apex_gap_m")}, start=state, **kw)
    assert other.torque_indicated_Nm != base.torque_indicated_Nm
    assert other.cycles < base.cycles + 2  # warm-started, not the cold solve again


def base_value(machine: str, inlet: str, name: str) -> float:
    spec = compare.load_spec_cache()(machine)
    return spec.calibrated_values(inlet).get(name, spec.calibration_parameters()[name].value)
