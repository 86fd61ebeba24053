"""Honest convergence (issue 13, item 3): ``converged`` is true only when the reported cycle's mass and
energy residuals are within SolverSettings.tol_mass / tol_energy; otherwise ``converged`` is false with a
one-line ``convergence_reason``; ``expsim run`` then exits 0 with one warning line on stderr, and a sweep
row carries both columns.

The review's example (``--losses ",,"`` on the pdsim_piston with R134a at 675.7 K) is now refused twice
over: ``",,"`` is an empty list of losses (a typo, not a way to say "none", which is spelled ``none``), and
675.7 K is beyond R134a's property table. Both refusals are pinned; the nearby in-range operating point
is among the stiff/slow cases below, with and without the recorded (traces) cycle, the one whose
figures were reported as converged while only the cycle before it had been balanced.
"""
from __future__ import annotations

import csv
import io
import json
import math

import pytest

import expander_sim.api as api
from expander_sim.cli import SWEEP_COLUMNS, main
from expander_sim.solver.driver import SolverSettings, convergence_reason

TOL = SolverSettings()


def _figs(mass: float = 0.0, energy: float = 0.0, m_in: float = 1e-4) -> dict:
    return {"mass_balance_rel": mass, "energy_balance_rel": energy, "m_in_kg": m_in}


@pytest.mark.parametrize("figs,settled,words", [
    (_figs(mass=3.1e-4), True, "mass residual 0.00031 above 1e-05 after 7 cycles"),
    (_figs(energy=-7e-3), True, "energy residual 0.007 above 1e-05 after 7 cycles"),
    (_figs(energy=math.nan), True, "energy residual nan above"),
    (_figs(m_in=0.0), True, "no net mass flow"),
    (_figs(), False, "still changing"),
])
def test_reason_names_the_failed_test(figs, settled, words):
    reason = convergence_reason(figs, TOL, settled, 7)
    assert reason is not None and words in reason


def test_balanced_and_settled_is_converged():
    assert convergence_reason(_figs(mass=TOL.tol_mass, energy=-TOL.tol_energy), TOL, True, 7) is None
    # a reversed net flow (the machine pumping back into the supply) is judged on the same residuals
    assert convergence_reason(_figs(m_in=-2e-6, mass=1e-6), TOL, True, 7) is None


#: stiff or slow points (small chambers on wide ports, clearance gas, slow speeds, wall balance)
STIFF_SLOW = [
    dict(geometry="pdsim_piston", fluid="R134a", p_supply=20.9e5, rpm=170.7, T_supply=400.0, p_exhaust=5e5,
         T_wall=444.6, losses="none"),
    dict(geometry="pdsim_piston", fluid="R134a", p_supply=20.9e5, rpm=170.7, p_exhaust=5e5, T_wall=444.6,
         losses="heat"),
    dict(geometry="uniflow", fluid="air", p_supply=1.5e5, rpm=50.0, losses="all", T_wall=280.0),
    dict(geometry="uniflow", fluid="steam", p_supply=5e5, rpm=100.0, losses="none"),
    dict(geometry="uniflow", fluid="nitrogen", p_supply=1.5e5, rpm=50.0, losses="none"),
    dict(geometry="counterflow", fluid="steam", p_supply=3e5, rpm=50.0, losses="all"),
    dict(geometry="wankel", fluid="R245fa", p_supply=5e5, rpm=50.0, losses="heat,condensation"),
]


def _honest(r) -> None:
    assert r.converged == (r.convergence_reason is None), r.convergence_reason
    if r.converged:
        assert abs(r.mass_balance_rel) <= TOL.tol_mass and abs(r.energy_balance_rel) <= TOL.tol_energy
    else:
        assert isinstance(r.convergence_reason, str) and "\n" not in r.convergence_reason


@pytest.mark.parametrize("traces", [False, True])
@pytest.mark.parametrize("kw", STIFF_SLOW, ids=[f"{k['geometry']}-{k['fluid']}-{k['losses']}" for k in STIFF_SLOW])
def test_converged_only_when_the_reported_cycle_is_balanced(kw, traces):
    _honest(api.run_case(traces=traces, **kw))


def test_cut_short_is_not_converged():
    r = api.run_case(geometry="pdsim_piston", fluid="R134a", p_supply=20.9e5, rpm=170.7, T_supply=400.0,
                     p_exhaust=5e5, losses="none", settings=SolverSettings(max_cycles=3))
    assert not r.converged and r.cycles == 3
    assert r.convergence_reason.endswith("after 3 cycles"), r.convergence_reason
    assert json.loads(json.dumps(r.to_dict()))["convergence_reason"] == r.convergence_reason


@pytest.fixture
def three_cycles(monkeypatch):
    """Every run stops after three cycles: the run path of a case that does not converge."""
    monkeypatch.setattr(api, "SolverSettings", lambda: SolverSettings(max_cycles=3))


CASE = ["--geometry", "uniflow", "--fluid", "steam", "--p", "5bar", "--rpm", "100", "--losses", "none"]


def test_run_not_converged_warns_and_exits_0(three_cycles, capsys):
    rc = main(["run", *CASE, "--json"])
    cap = capsys.readouterr()
    r = json.loads(cap.out)
    assert rc == 0 and r["converged"] is False and r["convergence_reason"]
    lines = cap.err.strip().splitlines()
    assert lines == [f"expsim: warning: not converged: {r['convergence_reason']}"]


def test_run_converged_is_silent(capsys):
    rc = main(["run", *CASE, "--json"])
    cap = capsys.readouterr()
    assert rc == 0 and json.loads(cap.out)["converged"] is True and cap.err == ""


def test_sweep_row_says_not_converged(three_cycles, capsys):
    assert "converged" in SWEEP_COLUMNS and "convergence_reason" in SWEEP_COLUMNS
    rc = main(["sweep", *CASE[:-4], "--rpm", "100,200", "--losses", "none", "--jobs", "1"])
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert rc == 0 and len(rows) == 2
    assert all(r["converged"] == "False" and r["convergence_reason"].endswith("after 3 cycles") for r in rows)


@pytest.mark.parametrize("losses,T,field", [(",,", "675.7K", "losses"), ("none", "675.7K", "T")])
def test_review_example_is_refused_in_user_terms(losses, T, field, capsys):
    rc = main(["run", "--geometry", "pdsim_piston", "--fluid", "R134a", "--p", "20.9bar", "--rpm", "170.7",
               "--T", T, "--p-exhaust", "5bar", "--T-wall", "444.6K", "--losses", losses, "--json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith(f"expsim: error: {field}: "), err


def test_a_failed_sweep_point_says_so_on_stderr_and_its_row_names_it_as_a_result_row_does(tmp_path, capsys):
    # 10000 rpm: the uni-flow's friction heat puts its wall above the wall model's range (a SolverError of the
    # point, not of the sweep); the other point runs, the exit is 3, and stderr says which point failed and why
    out = tmp_path / "t.csv"
    rc = main(["sweep", "--geometry", "uniflow", "--p", "10bar", "--rpm", "300,10000", "--jobs", "1",
               "--out", str(out), "--quiet"])
    from fuzz_cases import _answer_lines

    err = _answer_lines(capsys.readouterr().err)  # past the first-run notices of a cold cache
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert rc == 3 and len(rows) == 2
    good, bad = rows
    assert good["error"] == "" and bad["error"].startswith("wall balance: no root") and "--T-wall" in bad["error"]
    assert (bad["inlet"], bad["fluid"]) == (good["inlet"], good["fluid"]) == ("solenoid", "Water")
    assert err[0].startswith("expsim: warning: point steam 10 bar 10000 rpm failed") and bad["error"] in err[0]
    assert err[-1] == "expsim: warning: 1 of 2 points failed"


def test_a_slowly_settling_traced_cycle_is_settled_again_rather_than_reported_unbalanced():
    # loss-free (no damping): the recorded cycles at the tighter steps drifted for 5 tries, 1.3e-5 mass residual,
    # and the run said not converged where the untraced run converged; settled once more, they balance
    r = api.run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0, losses="none", traces=True)
    _honest(r)
    assert r.converged and r.traces is not None
    plain = api.run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0, losses="none")
    assert r.torque_indicated_Nm == pytest.approx(plain.torque_indicated_Nm, rel=1e-3)


def test_a_wall_change_while_recording_after_a_settling_again_never_loosens_the_steps(monkeypatch):
    # found by an outside review: after the run settled again (at the recording's tighter steps), a machine change
    # during the recording undid a tightening it had not made, so each change loosened the steps (to 3.7 x rtol)
    import contextlib

    from expander_sim.assemble import assemble
    from expander_sim.solver import driver

    seen = []
    real = driver.integrate_cycle

    def spy(tab, m, t0, y, rtol, *rest):
        seen.append((rtol, bool(rest[4])))  # the step tolerance, and whether the cycle is recorded
        return real(tab, m, t0, y, rtol, *rest)

    monkeypatch.setattr(driver, "integrate_cycle", spy)
    monkeypatch.setattr(driver, "compile_notice", lambda *a, **k: contextlib.nullcontext())
    case = assemble(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0, losses="none")
    st = SolverSettings(method="explicit", symmetric=False)
    state = {"recorded": 0, "changes": 0}

    def on_cycle(c):
        if not seen[-1][1]:
            return None, True
        state["recorded"] += 1
        if state["recorded"] <= st.recorded_tries:  # the first recordings refused: the run settles again
            return None, False
        if state["changes"] < 3:  # then the wall moves while it records, three times
            state["changes"] += 1
            return case.mach, False
        return None, True

    res = driver.solve_cycles(case.fluid.table, case.mach, case.y0, case.supply_paths, case.exhaust_paths,
                              case.dh_s, rho_ref=case.supply.rho, e_ref=max(abs(case.supply.h), case.dh_s),
                              settings=st, traces=True, on_cycle=on_cycle)
    assert state["changes"] == 3 and res.converged
    assert max(r for r, _ in seen) <= st.rtol  # never looser than the settings' own tolerance
    assert max(r for r, final in seen if final) <= st.rtol / 10 * (1 + 1e-12)  # recorded cycles: always tightened


def test_a_cycle_too_stiff_for_explicit_steps_goes_on_linearly_implicit_from_where_they_stopped(monkeypatch):
    """A loss-free uni-flow on nitrogen at 600 rpm overruns the explicit budget part-way through its first cycle
    (its cylinder on the wide-open exhaust ports): the Rosenbrock steps take over at the angle the explicit steps
    reached, not at the cycle start again, and the cycle still balances to round-off and gives the answer of a
    run that is linearly implicit throughout (within the solver's tolerances)."""
    from expander_sim.solver import driver

    real = driver.integrate_cycle_stiff
    starts = []

    class Spy:  # a dispatcher stand-in (compile_notice asks for its overloads)
        overloads = real.overloads

        def __call__(self, *args):
            starts.append(args[15])  # theta_from
            return real(*args)

    kw = dict(geometry="uniflow", inlet="solenoid", fluid="nitrogen", p_supply=10e5, rpm=600.0, losses="none")
    monkeypatch.setattr(driver, "integrate_cycle_stiff", Spy())
    auto = api.run_case(**kw)
    assert auto.solver_method == "stiff"
    assert 0.0 < starts[0] < 2 * math.pi, "the first linearly implicit steps start part-way through the cycle"
    assert all(t == 0.0 for t in starts[1:])
    assert abs(auto.conservation_mass_rel) < 1e-9 and abs(auto.conservation_energy_rel) < 1e-9
    implicit = api.run_case(**kw, settings=SolverSettings(method="stiff"))
    assert auto.torque_indicated_Nm == pytest.approx(implicit.torque_indicated_Nm, rel=1e-4)
    assert auto.mass_flow_kg_s == pytest.approx(implicit.mass_flow_kg_s, rel=1e-4)


@pytest.mark.slow
def test_a_case_held_up_by_step_noise_is_tightened_before_it_settles_on_a_wrong_point():
    """A PDSim piston on air at 1 rpm: with the tolerances cut only after 25 unsettled cycles the cycles settled
    first on a point whose mass flow was 22.5 % low, reported converged (twenty-fourth session); cut after 10
    (SolverSettings.stall_cycles) the answer is that of a run 10 times tighter on the stiff steps, which itself is
    within 0.4 % of one at rtol 1e-7 and 1 deg steps."""
    kw = dict(geometry="pdsim_piston", fluid="air", p_supply=10e5, rpm=1.0)
    r = api.run_case(**kw)
    ref = api.run_case(**kw, settings=SolverSettings(rtol_stiff=3e-6))
    assert r.converged and ref.converged
    assert r.mass_flow_kg_s == pytest.approx(ref.mass_flow_kg_s, rel=0.01)
    assert r.torque_indicated_Nm == pytest.approx(ref.torque_indicated_Nm, rel=0.005)


def test_a_state_driven_out_of_the_table_by_the_step_errors_is_integrated_again_more_tightly():
    """A Wankel on steam at 30 rpm, no losses: under the stiff steps at the default rtol_stiff the step errors, each
    within the tolerance, added up over ~2e4 steps of the first window and heated a chamber pushing out on its
    exhaust port (1.2 bar) from 494 to 773 K, out of the table, a solver error (twenty-fifth session). The cycles
    are now run again from the start 10 times tighter (driver.MAX_TABLE_RETRIES) and settle on the answer of a
    run at rtol_stiff 3e-7 (itself within 0.002 % of one at explicit rtol 1e-7 and 1 deg steps)."""
    kw = dict(geometry="wankel", inlet="solenoid", fluid="steam", p_supply=10e5, rpm=30.0, losses="none")
    r = api.run_case(**kw)
    ref = api.run_case(**kw, settings=SolverSettings(method="stiff", rtol_stiff=3e-7))
    assert r.converged and ref.converged
    assert r.torque_indicated_Nm == pytest.approx(ref.torque_indicated_Nm, rel=1e-3)
    assert r.mass_flow_kg_s == pytest.approx(ref.mass_flow_kg_s, rel=1e-3)


def test_a_state_that_leaves_the_table_at_every_tolerance_is_still_reported(monkeypatch):
    """The retries are bounded: an integration that leaves the table every time ends in the solver error after
    MAX_TABLE_RETRIES more tries, each 10 times tighter."""
    import expander_sim.solver.driver as driver
    from expander_sim.errors import SolverError

    seen = []
    real = driver.integrate_cycle

    def always_out(*args):
        seen.append(args[4])  # rtol
        out = list(real(*args))
        out[5] = 1  # status: a state left the table
        return tuple(out)

    always_out.overloads = real.overloads
    monkeypatch.setattr(driver, "integrate_cycle", always_out)
    monkeypatch.setattr(driver, "_left_table", lambda *a: "left the table (test)")
    with pytest.raises(SolverError, match=r"left the table \(test\); the same with the cycles run again from their start "
                                          r"state at 10 and 100 times tighter step tolerances$"):
        api.run_case(geometry="uniflow", fluid="nitrogen", p_supply=5e5, rpm=300.0, losses="none",
                     settings=SolverSettings(method="explicit"))
    rt = SolverSettings().rtol
    assert seen == pytest.approx([rt * 10.0 ** -i for i in range(driver.MAX_TABLE_RETRIES + 1)])
