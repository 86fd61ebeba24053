"""Supply states (fluids/supply.py) against CoolProp directly, and their refusals in user terms."""
from __future__ import annotations

import math

import pytest

CP = pytest.importorskip("CoolProp.CoolProp")

from expander_sim.cli import main  # noqa: E402
from expander_sim.errors import InputError  # noqa: E402
from expander_sim.fluids import get_fluid  # noqa: E402
from expander_sim.fluids.supply import (P_EXHAUST_GAS_PA, P_EXHAUST_STEAM_PA, T_GAS_DEFAULT_K,  # noqa: E402
                                        default_exhaust_pressure, parse_temperature_difference, supply_state)

REL = 1e-6  # the table's saturation/state_pT rule (TOL_SAT of test_fluids_accuracy)


def _close(st, AS):
    assert st.rho == pytest.approx(AS.rhomass(), rel=REL)
    assert st.h == pytest.approx(AS.hmass(), rel=REL, abs=REL * 1e5)
    assert st.s == pytest.approx(AS.smass(), rel=REL, abs=REL * 1e3)
    assert st.u == pytest.approx(AS.umass(), rel=REL, abs=REL * 1e5)


@pytest.mark.parametrize("name,p", [("R245fa", 16.5e5), ("R134a", 10e5), ("ethanol", 10e5), ("steam", 10e5),
                                    ("R1233zd(E)", 5e5), ("toluene", 3e5), ("CO2", 20e5)])
def test_condensable_default_is_saturated_vapour(name, p):
    st = supply_state(name, p)
    AS = CP.AbstractState("HEOS", get_fluid(name).name)
    AS.update(CP.PQ_INPUTS, p, 1.0)
    assert st.phase == "saturated vapour" and st.p == p
    assert st.T == pytest.approx(AS.T(), rel=REL)
    _close(st, AS)


@pytest.mark.parametrize("name,p,dT", [("R134a", 10e5, 10.0), ("R245fa", 5e5, 25.0), ("steam", 4e5, 50.0)])
def test_superheat_above_saturation(name, p, dT):
    st = supply_state(name, p, superheat=dT)
    AS = CP.AbstractState("HEOS", get_fluid(name).name)
    AS.update(CP.PQ_INPUTS, p, 1.0)
    T = AS.T() + dT
    AS.update(CP.PT_INPUTS, p, T)
    assert st.T == pytest.approx(T, rel=REL) and st.phase.startswith("superheated")
    _close(st, AS)


@pytest.mark.parametrize("name,p,phase", [("nitrogen", 5e5, "gas"), ("air", 20e5, "gas"),
                                          ("nitrogen", 38e5, "supercritical")])
def test_gases_default_to_303_K(name, p, phase):
    st = supply_state(name, p)
    AS = CP.AbstractState("HEOS", get_fluid(name).name)
    AS.update(CP.PT_INPUTS, p, T_GAS_DEFAULT_K)
    assert st.T == T_GAS_DEFAULT_K and st.phase == phase
    _close(st, AS)


def test_given_T_is_used():
    st = supply_state("R245fa", 10e5, T=400.0)
    AS = CP.AbstractState("HEOS", "R245fa")
    AS.update(CP.PT_INPUTS, 10e5, 400.0)
    _close(st, AS)


@pytest.mark.parametrize("kw,field,words", [
    (dict(fluid="R245fa", p=10e5, T=300.0), "T", ["saturated R245fa at 10 bar", "C", "omit --T"]),
    (dict(fluid="R245fa", p=10e5, T=500.0), "T", ["440 K"]),
    (dict(fluid="R245fa", p=10e5, T=math.nan), "T", ["finite"]),
    (dict(fluid="R134a", p=10e5, T=320.0, superheat=5.0), "superheat", ["not both"]),
    (dict(fluid="R134a", p=10e5, superheat=-3.0), "superheat", ["above the saturation"]),
    (dict(fluid="R134a", p=10e5, superheat=1e4), "superheat", ["455 K"]),
    (dict(fluid="nitrogen", p=10e5, superheat=5.0), "superheat", ["gas", "--T"]),
    (dict(fluid="nitrogen", p=10e5, T=80.0), "T", ["K", "bar"]),
    # above nitrogen's tabulated dome (gas mode): the floor is the isentrope through its top (fuzz find)
    (dict(fluid="nitrogen", p=23.36e5, T=100.0), "T", ["133.74 K", "23.36 bar"]),
    (dict(fluid="R245fa", p=25e5), "p", ["23.2 bar", "critical point is 36.51 bar"]),
    # water's table is built to 40 bar, far below its critical point: the message says which limits it (probe find)
    (dict(fluid="steam", p=1000e5), "p", ["up to 40 bar", "critical point is 220.6 bar"]),
    (dict(fluid="CO2", p=3e5), "p", ["triple point 5.18 bar"]),
    (dict(fluid="steam", p=-1.0), "p", ["bar"]),
    (dict(fluid="steam", p=math.inf), "p", ["bar"]),
])
def test_refusals_name_the_flag(kw, field, words):
    with pytest.raises(InputError) as ei:
        supply_state(**kw)
    msg = str(ei.value)
    assert ei.value.field == field and "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_default_exhaust_pressures():
    assert default_exhaust_pressure("steam") == P_EXHAUST_STEAM_PA
    assert default_exhaust_pressure("air") == P_EXHAUST_GAS_PA
    assert default_exhaust_pressure("R245fa") == P_EXHAUST_GAS_PA
    co2 = get_fluid("CO2")
    AS = CP.AbstractState("HEOS", "CarbonDioxide")
    p_tr = AS.trivial_keyed_output(CP.iP_triple)
    assert p_tr < default_exhaust_pressure("CO2") == co2.ranges["p_min"] < 1.5 * p_tr


def test_temperature_difference_units():
    assert parse_temperature_difference("10K", "superheat") == 10.0
    assert parse_temperature_difference("10C", "superheat") == 10.0
    assert parse_temperature_difference("18F", "superheat") == pytest.approx(10.0)
    for bad in ("10", "ten", "10bar", ""):
        with pytest.raises(InputError):
            parse_temperature_difference(bad, "superheat")


def test_cli_co2_at_one_atmosphere(capsys):
    """Issue 13's example: the flag and value the user typed, the triple point in bar."""
    rc = main(["run", "--fluid", "CO2", "--p", "10bar", "--p-exhaust", "1atm", "--losses", "none"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err
    assert err.startswith("expsim: error: p-exhaust: '1.01325bar'") and "triple point 5.18 bar" in err
    assert "p_min" not in err


def test_cli_superheat_flag(capsys):
    rc = main(["run", "--fluid", "nitrogen", "--superheat", "10K", "--losses", "none"])
    err = capsys.readouterr().err
    assert rc == 2 and "superheat" in err
    rc = main(["run", "--fluid", "R134a", "--superheat", "ten", "--losses", "none"])
    assert rc == 2 and "superheat: 'ten'" in capsys.readouterr().err


def test_isentropic_end_outside_a_vapour_only_blend_names_p_exhaust():
    # the hostile fuzz's case: R404A (a blend, tabulated as vapour only) nearly saturated at 12.29 bar
    # expands isentropically into the two-phase region at 1 atm (CoolProp: quality 0.97 there); refused
    # naming p-exhaust with the lowest exhaust pressure whose isentropic end stays dry, the dew point of
    # the supply entropy, which a run just above then accepts
    from expander_sim.fluids.supply import isentropic_exhaust_enthalpy

    fl = get_fluid("R404A")
    sup = supply_state(fl, 12.29e5)
    with pytest.raises(InputError) as e:
        isentropic_exhaust_enthalpy(fl, sup, 101325.0)
    assert e.value.field == "p-exhaust"
    from scipy.optimize import brentq

    # the pressure whose saturated vapour has the supply's entropy
    p_dew = brentq(lambda p: CP.PropsSI("S", "P", p, "Q", 1.0, fl.name) - sup.s, 101325.0, sup.p)
    bound = float(e.value.allowed.split()[1])
    assert bound == pytest.approx(p_dew, rel=5e-3)
    h = isentropic_exhaust_enthalpy(fl, sup, 1.01 * bound)
    assert h == pytest.approx(CP.PropsSI("H", "P", 1.01 * bound, "S", sup.s, fl.name), rel=1e-5)


@pytest.mark.parametrize("name,p", [("steam", 101325.0), ("R134a", 3e5), ("R404A", 101325.0)])
def test_s_range_starts_at_the_liquid_or_dew_line(name, p):
    fl = get_fluid(name)
    s_lo, s_hi = fl.s_range(p)
    q = 0.0 if fl.table.has_dome else 1.0  # the blend's table starts at its dew line
    assert s_lo == pytest.approx(CP.PropsSI("S", "P", p, "Q", q, fl.name), rel=1e-6)
    assert s_hi == pytest.approx(CP.PropsSI("S", "P", p, "T", fl.limits["T_max"], fl.name), rel=1e-6)
