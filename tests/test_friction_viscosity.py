"""The running friction's hydrodynamic share (losses/friction.py, "Running friction"): the Walther viscosity
law through its two anchor points, Petroff's linear dependence on viscosity and speed, and the limits that
make the default (viscous_fraction 0) the Chen-Flynn torque alone.

Tolerances: the Walther law to 1e-9 at its anchors (a closed form); torques to 1e-12 N m (the same
arithmetic) or 1 % (the hot limit, where the viscosity ratio is about 0.01)."""
from __future__ import annotations

import pytest

from expander_sim.geometry.info import MachineInfo, MachineKind
from expander_sim.losses import friction as F

INFO = MachineInfo(kind=MachineKind.UNIFLOW, n_chambers=1, cycle_rad=6.283185307179586, displacement_m3=4.3e-6)


def test_walther_law_through_its_anchors_and_falling():
    assert F.walther_viscosity(313.15) == pytest.approx(F.LUBRICANT_NU_40C_MM2_S, rel=1e-9)
    assert F.walther_viscosity(373.15) == pytest.approx(F.LUBRICANT_NU_100C_MM2_S, rel=1e-9)
    Ts = [290.0, 303.15, 350.0, 400.0, 450.0]
    nus = [F.walther_viscosity(T) for T in Ts]
    assert all(a > b for a, b in zip(nus, nus[1:]))


@pytest.mark.parametrize("nu40, nu100", [(100.0, 11.0), (460.0, 30.0), (1000.0, 50.0)])
def test_hot_oil_ratio_hardly_depends_on_the_grade(nu40, nu100):
    # the claim in friction.py: at the steam runs' walls the ratio to the cold test is a few per cent at most
    for T in (405.0, 435.0):
        r = F.walther_viscosity(T, nu40, nu100) / F.walther_viscosity(303.15, nu40, nu100)
        assert 0.0 < r < 0.035


def test_default_is_chen_flynn_and_the_reference_point_is_unchanged():
    cf = F.friction_torque(INFO, None, 9e5, 300.0)
    assert F.friction_torque(INFO, None, 9e5, 300.0, T_oil=420.0) == cf  # viscous_fraction 0: no oil law
    p = {"viscous_fraction": 0.6}
    # at the motored test's oil temperature and speed the split changes nothing
    assert F.friction_torque(INFO, p, 9e5, 400.0, T_oil=303.15) == pytest.approx(
        F.friction_torque(INFO, None, 9e5, 400.0), abs=1e-12)


def test_petroff_share_is_linear_in_speed_and_viscosity():
    p = {"viscous_fraction": 0.5}
    base = F.friction_torque(INFO, None, 9e5, 400.0)          # Chen-Flynn (no speed terms by default)
    visc = 0.5 * 0.3                                          # the hydrodynamic share at the reference
    assert F.friction_torque(INFO, p, 9e5, 800.0, T_oil=303.15) - base == pytest.approx(visc, abs=1e-12)
    assert F.friction_torque(INFO, p, 9e5, 200.0, T_oil=303.15) - base == pytest.approx(-0.5 * visc, abs=1e-12)
    T = 330.0
    r = F.viscosity_ratio(T, 303.15)
    assert F.friction_torque(INFO, p, 9e5, 400.0, T_oil=T) - (base - visc) == pytest.approx(visc * r, abs=1e-12)
    # a hot wall: the hydrodynamic share all but gone, the boundary share left
    hot = F.friction_torque(INFO, p, 9e5, 400.0, T_oil=420.0)
    assert hot == pytest.approx(base - visc, rel=1e-2)


def test_motored_torque_is_the_test_the_parameters_describe():
    assert F.motored_torque(INFO, None) == pytest.approx(0.3, abs=1e-12)
    assert F.motored_torque(INFO, {"viscous_fraction": 0.7}) == pytest.approx(0.3, abs=1e-12)


def test_table_torque_adds_the_motored_friction_back():
    # the thesis's table torque is the transducer's plus the motored friction: the model's figure of it is
    # brake + motored; with no hydrodynamic share it is the indicated torque less only the rings' gas-load
    # term B (p_max - p_ref), a few mN m
    from expander_sim.validation import compare, data

    row = next(r for r in data.load_torque() if (r["machine"], r["fluid"], r["rpm"], r["p_supply_bar"])
               == ("uniflow", "nitrogen", 300, 10))
    for phi in (0.0, 0.5):
        res = compare.simulate(row, params={"viscous_fraction": phi})
        t = compare.table_torque(res)
        assert t == res.torque_brake_Nm + res.torque_motored_Nm
        b_term = res.torque_friction_Nm - res.torque_motored_Nm
        if phi == 0.0:
            assert 0.0 < b_term < 0.01 and t == pytest.approx(res.torque_indicated_Nm - b_term, abs=1e-12)
        else:  # 300 rpm, cold oil: below the reference speed, less friction than the motored mean
            assert t > res.torque_indicated_Nm
