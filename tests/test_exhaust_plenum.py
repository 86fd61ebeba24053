"""The exhaust plenum (expander_sim/exhaust_plenum.py): the state a machine draws back from its exhaust is the mean
of what it let out, against CoolProp, and a machine drawing back (next to) nothing keeps the start state. Tolerances:
the property tables' 1e-4 on entropy; the cycles' balance tolerances."""
from __future__ import annotations

import math
from types import SimpleNamespace

import CoolProp.CoolProp as CP
import numpy as np
import pytest

from expander_sim.api import run_case
from expander_sim.assemble import assemble
from expander_sim.exhaust_plenum import BACKFLOW_MIN, EXHAUST, ExhaustPlenum


def _cycle(case, m_out: float, H_out: float, back: float) -> SimpleNamespace:
    return SimpleNamespace(m_out_kg=m_out, H_out_J=H_out, m_back_kg=back)


@pytest.mark.parametrize("fluid, h_mean", [("nitrogen", 2.2e5), ("steam", 2.60e6), ("steam", 2.72e6)])
def test_the_plenum_holds_the_mean_of_the_gross_outflow(fluid, h_mean):
    """Net 1 g out with 0.5 g drawn back at the start state h0: the gross 1.5 g out carried 1 g x h_net + 0.5 g x h0,
    and the plenum takes their mean, its entropy CoolProp's at the exhaust pressure (wet or superheated)."""
    case = assemble(geometry="uniflow", fluid=fluid, p_supply=10e5, rpm=300.0)
    pl = ExhaustPlenum(case)
    h0 = float(case.mach.res_h[EXHAUST])
    h_net = (1.5 * h_mean - 0.5 * h0) / 1.0  # so that the gross mean is h_mean
    new = pl.update(_cycle(case, 1e-3, 1e-3 * h_net, 0.5e-3), case.mach)
    assert new.res_h[EXHAUST] == pytest.approx(h_mean, rel=1e-12)
    p = case.op.p_exhaust
    s_ref = CP.PropsSI("S", "P", p, "H", h_mean, case.fluid.name)
    assert new.res_s[EXHAUST] == pytest.approx(s_ref, rel=1e-4)
    assert new.res_h[0] == case.mach.res_h[0] and new.res_s[0] == case.mach.res_s[0]  # the supply is kept


def test_next_to_nothing_drawn_back_or_a_settled_plenum_keeps_the_arrays():
    case = assemble(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=300.0)
    pl = ExhaustPlenum(case)
    h0 = float(case.mach.res_h[EXHAUST])
    little = 0.5 * BACKFLOW_MIN * 1e-3
    assert pl.update(_cycle(case, 1e-3, 1e-3 * 2.0e5, little), case.mach) is None
    assert pl.update(_cycle(case, 1e-3, 1e-3 * h0, 0.5e-3), case.mach) is None  # its mean is its state: settled
    assert pl.update(_cycle(case, 1e-3, 1e-3 * 2.0e5, 0.0), case.mach) is None


def test_an_over_expanded_machine_settles_balanced_on_its_own_exhaust():
    """PDSim's piston from 5 bar to 1 atm at 3600 rpm over-expands and draws back ~0.3 of what it lets out: with
    the plenum its cycles still settle balanced, and its exhaust lies between the isentropic exhaust temperature
    and the supply's (adiabatic, no losses)."""
    r = run_case(geometry="pdsim_piston", fluid="nitrogen", p_supply=5e5, rpm=3600.0, losses="none")
    assert r.converged and abs(r.mass_balance_rel) <= 1e-5 and abs(r.energy_balance_rel) <= 1e-5
    T_s = CP.PropsSI("T", "P", r.p_exhaust_Pa, "S", CP.PropsSI("S", "P", 5e5, "T", r.T_supply_K, "Nitrogen"),
                     "Nitrogen")
    assert T_s < r.T_exhaust_K < r.T_supply_K and math.isfinite(r.T_exhaust_K)
