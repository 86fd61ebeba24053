"""The API end to end: loss switches, stiff and explicit integrators agree, user machines from a file.

Tolerances: explicit (Dormand-Prince) and stiff (Kaps-Rentrop) answers within 0.1 % in cycle work and
mass flow; halving the stiff tolerance and step changes the Wankel's work by less than 0.1 %.
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from expander_sim.api import run_case
from expander_sim.errors import InputError
from expander_sim.paths import data_root
from expander_sim.solver.driver import SolverSettings

PDSIM = dict(geometry="pdsim_piston", fluid="nitrogen", p_supply=501325.0, T_supply=298.15,
             p_exhaust=50132.5, rpm=377 * 60 / (2 * math.pi), losses="none")


def test_losses_none_has_no_loss_terms():
    r = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="none")
    assert r.converged
    assert r.torque_friction_Nm == 0.0 and r.torque_brake_Nm == r.torque_indicated_Nm
    assert r.heat_to_wall_J == 0.0 and r.leakage_kg == 0.0 and r.condensate_kg == 0.0


def test_losses_all_on_steam_condense_leak_and_rub():
    # a wall at the exhaust's saturation temperature (1.2 bar: 378 K) condenses and exhausts wet, whatever
    # the calibrated valve (a solved wall runs hotter and exhausts dry: tests/test_wall_balance.py)
    r = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="all", T_wall=378.0)
    assert r.converged
    assert r.heat_to_wall_J > 0 and r.condensate_kg > 0 and r.leakage_kg > 0
    assert r.torque_friction_Nm > 0
    assert r.torque_brake_Nm == pytest.approx(r.torque_indicated_Nm - r.torque_friction_Nm)
    assert abs(r.conservation_mass_rel) < 1e-9 and abs(r.conservation_energy_rel) < 1e-9
    assert r.exhaust_phase == "wet" and 0.0 < r.exhaust_quality < 1.0


def test_each_loss_switch_alone():
    base = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="none")
    fr = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="friction")
    assert fr.torque_indicated_Nm == base.torque_indicated_Nm  # friction is post-processing only
    assert fr.torque_friction_Nm > 0
    lk = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="leakage")
    assert lk.leakage_kg > 0 and lk.heat_to_wall_J == 0.0
    cd = run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, losses="condensation")
    assert cd.condensate_kg > 0 and cd.leakage_kg == 0.0


def test_explicit_and_stiff_integrators_agree():
    ex = run_case(settings=SolverSettings(method="explicit"), **PDSIM)
    st = run_case(settings=SolverSettings(method="stiff"), **PDSIM)
    assert ex.solver_method == "explicit" and st.solver_method == "stiff"
    assert st.power_indicated_W == pytest.approx(ex.power_indicated_W, rel=1e-3)
    assert st.mass_flow_kg_s == pytest.approx(ex.mass_flow_kg_s, rel=1e-3)


@pytest.mark.slow  # two stiff-integrator Wankel runs, about a second
def test_stiff_tolerance_halving_on_the_wankel():
    kw = dict(geometry="wankel", inlet="port", fluid="nitrogen", rpm=300, losses="none")
    base = SolverSettings(method="stiff")
    a = run_case(settings=base, **kw)
    b = run_case(settings=SolverSettings(method="stiff", rtol_stiff=base.rtol_stiff / 2,
                                         max_step_deg=base.max_step_deg / 2), **kw)
    assert abs(b.torque_indicated_Nm / a.torque_indicated_Nm - 1) < 1e-3


def test_user_machine_from_a_toml_path(tmp_path: Path):
    src = data_root() / "geometries" / "pdsim_piston.toml"
    dst = tmp_path / "my_expander.toml"
    shutil.copy(src, dst)
    r = run_case(**{**PDSIM, "geometry": str(dst)})
    ref = run_case(**PDSIM)
    assert r.converged and r.power_indicated_W == pytest.approx(ref.power_indicated_W, rel=1e-12)


def test_bad_heat_model_is_an_input_error():
    with pytest.raises(InputError, match="heat-model"):
        run_case(geometry="uniflow", inlet="solenoid", fluid="steam", rpm=400, heat_model="magic")


def test_a_case_differing_only_in_friction_at_a_fixed_wall_takes_its_starts_cycles():
    # friction enters a fixed wall's cycles nowhere (it is the shaft's, computed after them): a step of it (an
    # interval's, a fit's column) is the start's cycles as they are, bit for bit, with its own brake torque;
    # on a solved wall its heat enters the balance, and the cycles are solved again
    from expander_sim.api import run_case_state

    kw = dict(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=400.0, inlet="solenoid", T_wall=303.0)
    base, start = run_case_state(**kw)
    ran = []
    res, _ = run_case_state(start=start, params={"T_ref_Nm": 0.4}, progress=lambda c, f: ran.append(c), **kw)
    assert ran == []
    assert res.torque_indicated_Nm == base.torque_indicated_Nm and res.mass_flow_kg_s == base.mass_flow_kg_s
    assert res.torque_brake_Nm < base.torque_brake_Nm - 0.05  # 0.1 N m more Chen-Flynn friction
    ran.clear()
    other, _ = run_case_state(start=start, params={"heat_multiplier": 1.1}, progress=lambda c, f: ran.append(c), **kw)
    assert ran and other.torque_indicated_Nm != base.torque_indicated_Nm
    steam = dict(kw, fluid="steam", T_wall=None)  # its wall solved
    _b, s0 = run_case_state(**steam)
    ran.clear()
    run_case_state(start=s0, params={"T_ref_Nm": 0.4}, progress=lambda c, f: ran.append(c), **steam)
    assert ran  # the wall balance sees the friction heat


def test_api_arguments_are_checked_in_one_line():
    """A second CLI/API probe (seventeenth session): these raised TypeError, ZeroDivisionError or ValueError
    deep inside, or were taken silently (calibrated="no" is truthy, "300" for a temperature)."""
    import numpy as np

    from expander_sim.errors import InputError
    from expander_sim.solver.driver import SolverSettings

    kw = dict(geometry="uniflow", inlet="solenoid", fluid="nitrogen", p_supply=10e5, rpm=400.0)
    for extra, field in ((dict(T_ambient=-5.0), "T_ambient"), (dict(T_ambient="abc"), "T_ambient"),
                         (dict(params=5), "params"), (dict(params={5: 1}), "params"),
                         (dict(calibrated="no"), "calibrated"), (dict(settings={}), "settings"),
                         (dict(T_supply="300"), "T"), (dict(superheat=True), "superheat")):
        with pytest.raises(InputError) as e:
            run_case(**{**kw, **extra})
        assert e.value.field == field and "\n" not in str(e.value)
    for bad, field in ((dict(rtol=0), "settings.rtol"), (dict(stall_cycles=0), "settings.stall_cycles"),
                       (dict(out_step_deg=0), "settings.out_step_deg"), (dict(method="bogus"), "settings.method"),
                       (dict(max_cycles=0), "settings.max_cycles"), (dict(tol_mass=1.0), "settings.tol_mass"),
                       # traces on a 1e-9 deg grid asked for 212 TiB (a MemoryError traceback)
                       (dict(out_step_deg=1e-9), "settings.out_step_deg")):
        with pytest.raises(InputError) as e:
            SolverSettings(**bad)
        assert e.value.field == field
    # numpy scalars are numbers, and run as the same float64 case (float32 arithmetic would shift the torque)
    ref = run_case(**kw).torque_indicated_Nm
    assert run_case(**{**kw, "rpm": np.float32(400.0)}).torque_indicated_Nm == ref
    assert run_case(**{**kw, "rpm": np.int64(400)}).torque_indicated_Nm == ref


def test_an_exhaust_enthalpy_below_the_liquid_line_is_no_state():
    """At a pressure ratio near one the net exhaust flow is small against the flows out and back, and its mean
    enthalpy can fall below the saturated liquid's: no dryness (it was reported as x = -0.11, 'wet')."""
    r = run_case(geometry="uniflow", fluid="steam", p_supply=1.3e5, rpm=200.0)
    assert r.exhaust_quality is None and r.exhaust_phase == "none" and r.T_exhaust_K is None
    assert r.h_exhaust_J_kg < 439e3  # the mean itself, kept: below h_l(1.2 bar) = 439 kJ/kg
    assert "below the saturated liquid" in r.exhaust_note


def test_numbers_a_float_cannot_hold_and_unknown_case_keys_are_one_input_error():
    from decimal import Decimal

    import pytest

    from expander_sim.api import run_case, sweep
    from expander_sim.errors import InputError

    base = dict(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0, losses="none")
    bad = (("rpm", 10**400, "rpm"), ("p_supply", Decimal("1e6"), "p"), ("T_wall", Decimal("400"), "T-wall"))
    for key, v, flag in bad:
        with pytest.raises(InputError) as e:
            run_case(**{**base, key: v})
        assert e.value.field == flag
    with pytest.raises(InputError, match="case key: 'foo'"):
        list(sweep([{"geometry": "uniflow", "foo": 1}], jobs=1))


def test_starts_callbacks_and_cases_of_the_wrong_kind_are_one_input_error():
    """A third API probe (twenty-first session): these raised ValueError (broadcast), AttributeError,
    TypeError or OverflowError deep inside, or a SolverError blaming the table for another fluid's start."""
    from expander_sim.api import run_case_near, run_case_state, sweep

    kw = dict(geometry="uniflow", inlet="solenoid", fluid="nitrogen", p_supply=10e5, rpm=300.0)
    _r, own = run_case_state(**kw)
    _r, wankel = run_case_state(geometry="wankel", fluid="nitrogen", p_supply=5e5, rpm=600.0, losses="none")
    _r, steam = run_case_state(**{**kw, "fluid": "steam"})
    for start in (wankel, steam):  # another machine's chambers, another fluid's energies
        with pytest.raises(InputError) as e:
            run_case(**kw, start=start)
        assert e.value.field == "start" and "uniflow on Nitrogen" in str(e.value)
        with pytest.raises(InputError):
            run_case_near(start, **kw)  # a caller's mistake, not a failed solve to retry cold
    with pytest.raises(InputError, match="RunState"):
        run_case(**kw, start="x")
    assert run_case(**{**kw, "rpm": 320.0}, start=own).converged  # a nearby case of the same machine and fluid
    for extra, field in ((dict(progress=5), "progress"), (dict(traces="no"), "traces")):
        with pytest.raises(InputError) as e:
            run_case(**kw, **extra)
        assert e.value.field == field
    with pytest.raises(InputError) as e:
        SolverSettings(max_rhs=10**30)
    assert e.value.field == "settings.max_rhs"
    common = {k: v for k, v in kw.items() if k != "rpm"}
    for cases, field in (({"rpm": 300.0}, "cases"), (5, "cases"), ("rpm", "cases"), ([None], "cases[0]"),
                         ([{"progress": print}], "cases[0]: progress")):
        with pytest.raises(InputError) as e:
            list(sweep(cases, jobs=1, **common))
        assert e.value.field == field
    with pytest.raises(InputError) as e:
        list(sweep([{"rpm": 300.0}], jobs=1, progress=3, **common))
    assert e.value.field == "progress"


def test_exhaust_temperature_of_a_gas_without_a_dome_at_the_exhaust():
    """Air (no dome tabulated) and helium (its dome below 0.7 bar) exhaust at 1 atm as single-phase gases: the
    mixed-cup temperature is the table's state with the mean enthalpy (it was None: the root bracket started
    below the table's single-phase range; an outside probe)."""
    from expander_sim.fluids import get_fluid

    for fluid in ("air", "helium"):
        r = run_case(geometry="uniflow", inlet="solenoid", fluid=fluid, p_supply=10e5, rpm=600.0)
        assert r.exhaust_phase == "single-phase" and r.exhaust_note is None
        fl = get_fluid(fluid)
        assert 200.0 < r.T_exhaust_K < 320.0
        assert fl.h_pT(r.p_exhaust_Pa, r.T_exhaust_K) == pytest.approx(r.h_exhaust_J_kg, rel=1e-9)


def test_exhaust_beyond_the_table_says_why_it_has_no_temperature():
    """A net flow tiny against the flows out and back (1.05 bar into 1 atm) has a mean enthalpy far beyond the
    table (~5000 K): no exhaust temperature, and a note that says so (it was None with no note)."""
    r = run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=1.05e5, rpm=600.0)
    assert r.converged and r.T_exhaust_K is None and r.h_exhaust_J_kg > 3e6
    assert "lies above the fluid table's top" in r.exhaust_note and "\n" not in r.exhaust_note


def test_a_supply_at_the_tables_top_says_what_to_change():
    """--T 500C on steam (the table's top, accepted) left the table at the cycle's start with no hint (an outside
    probe): the message now names the table's top and the flags that move the start inside it."""
    from expander_sim.errors import SolverError

    with pytest.raises(SolverError) as ei:
        run_case(geometry="uniflow", fluid="steam", p_supply=10e5, T_supply=773.15, rpm=600.0)
    msg = str(ei.value)
    assert "at the start of the cycle" in msg and "table's top (773.1 K)" in msg and "--T" in msg


def test_a_wall_neither_solved_nor_imposed_says_so():
    """A machine file without [wall_balance] ran its wall at the default temperature with nothing said, and a
    torque that moved (an outside probe): the result carries a wall_note; wall="balance" on it is refused."""
    from expander_sim.errors import InputError

    r = run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=600.0)
    assert r.wall_note is not None and "no [wall_balance]" in r.wall_note and f"{r.T_wall_K:.2f} K" in r.wall_note
    assert run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=600.0, T_wall=310.0).wall_note is None
    assert run_case(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=300.0).wall_note is None  # solved
    with pytest.raises(InputError, match="wall: 'balance'.*\\[wall_balance\\] section"):
        run_case(geometry="pdsim_piston", fluid="nitrogen", wall="balance")


def test_api_names_a_keyword_typo_and_a_machine_without_parameters():
    """A second outside probe: run_case_state(rmp=...) was a TypeError naming assemble(); a params override on a
    machine with no [calibration] listed nothing."""
    from expander_sim.api import run_case_near, run_case_state

    for call in (lambda: run_case_state(rmp=700.0), lambda: run_case_near(None, rmp=700.0)):
        with pytest.raises(InputError) as e:
            call()
        assert e.value.field == "keyword" and e.value.value == "rmp" and "rpm" in str(e.value)
    with pytest.raises(InputError) as e:
        run_case(geometry="pdsim_piston", fluid="nitrogen", params={"heat_multiplier": 1.0})
    assert "has no [calibration] entries" in str(e.value)


def test_an_input_that_changes_nothing_is_warned_of():
    """The API said nothing where the command line warns (an outside probe): a room temperature with the wall
    imposed, a heat model or a wall temperature with the losses that would read them off. The figures are those
    of the case without the input."""
    from expander_sim.errors import UnusedInputWarning

    kw = dict(geometry="uniflow", fluid="nitrogen", rpm=400.0, p_supply=10e5)
    for extra, said in ((dict(T_wall=320.0, T_ambient=250.0), "T_ambient 250.0 has no effect"),
                        (dict(losses="leakage", heat_model="adair"), "heat_model adair has no effect"),
                        (dict(losses="none", T_wall=400.0), "T_wall 400.0 has no effect")):
        with pytest.warns(UnusedInputWarning, match=said):
            r = run_case(**kw, **extra)
        base = {k: v for k, v in extra.items() if k == "losses" or (k == "T_wall" and "T_ambient" in extra)}
        assert r.torque_brake_Nm == run_case(**kw, **base).torque_brake_Nm



def test_a_friction_only_run_says_its_oil_is_at_the_default_wall_temperature():
    """An outside probe: --losses friction ran the oil at the default wall temperature, nothing said, at half the
    brake torque of the same run with the wall solved. The note says it; a wall imposed needs none."""
    kw = dict(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=400.0, losses="friction")
    r = run_case(**kw)
    assert "default wall temperature" in r.wall_note and f"{r.T_wall_K:.2f} K" in r.wall_note
    assert run_case(**kw, T_wall=320.0).wall_note is None
    assert run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0,
                    losses="friction").wall_note is None  # a user machine: no friction modelled
