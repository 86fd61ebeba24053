"""Chen-Flynn friction: hand values, per-cycle bookkeeping of the three machines, thesis default.

Tolerances: 1e-12 relative (pure arithmetic).
"""
from __future__ import annotations

import math

import pytest

from expander_sim.heat.friction import (FRICTION_PARAMS, chen_flynn_fmep, fmep_coefficients, fmep_from_torque,
                                        friction_torque, mean_speed)

UNI = {"displacement_m3": 4.3e-6, "stroke_m": 0.0152}
CF = {"displacement_m3": 4.89e-6, "stroke_m": 0.0160}
WK = {"displacement_m3": 4.97e-6, "e_m": 0.0029, "R_m": 0.030}


def test_chen_flynn_hand_value():
    # 2e5 + 0.005 * 10e5 + 1000 * 2 + 500 * 4 = 2e5 + 5000 + 2000 + 2000 = 209000 Pa
    assert chen_flynn_fmep(10e5, 2.0, 2e5, 0.005, 1000.0, 500.0) == pytest.approx(209000.0, rel=1e-12)


def test_bookkeeping_per_machine_cycle():
    # same FMEP, T_f = FMEP V_d n_ch / cycle_rad: 2-stroke 1/(2 pi), 4-stroke 1/(4 pi), Wankel 3/(6 pi);
    # the counter-flow's default is its every-revolution cycle, a 720 deg file passes cycle_rad
    p = {"A_Pa": 4e5, "B": 0.0}
    assert friction_torque("uniflow", p, 10e5, 600, UNI) == pytest.approx(4e5 * 4.3e-6 / (2 * math.pi), rel=1e-12)
    assert friction_torque("counterflow", p, 10e5, 600, CF) == pytest.approx(4e5 * 4.89e-6 / (2 * math.pi),
                                                                            rel=1e-12)
    cf4 = {**CF, "cycle_rad": 4 * math.pi}
    assert friction_torque("counterflow", p, 10e5, 600, cf4) == pytest.approx(4e5 * 4.89e-6 / (4 * math.pi),
                                                                             rel=1e-12)
    assert friction_torque("wankel", p, 10e5, 600, WK) == pytest.approx(4e5 * 4.97e-6 * 3 / (6 * math.pi),
                                                                       rel=1e-12)
    for kind, info in (("uniflow", UNI), ("counterflow", CF), ("wankel", WK)):
        T = friction_torque(kind, p, 10e5, 600, info)
        assert fmep_from_torque(kind, T, info) == pytest.approx(4e5, rel=1e-12)


def test_thesis_default_uniflow_0p3_Nm():
    # thesis 3.5.1: uni-flow friction torque on average 0.3 N m (at the friction test's peak pressure)
    p_ref = FRICTION_PARAMS["p_ref_Pa"]["default"]
    for kind, info in (("uniflow", UNI), ("counterflow", CF), ("wankel", WK)):
        assert friction_torque(kind, None, p_ref, 600, info) == pytest.approx(0.3, rel=1e-12)
    # the 2-stroke FMEP of 0.3 N m and 4.3 cc is 4.38 bar (the thesis prints 7.2 bar: recorded inconsistency)
    assert fmep_from_torque("uniflow", 0.3, UNI) == pytest.approx(0.3 * 2 * math.pi / 4.3e-6, rel=1e-12)
    # a higher peak pressure adds B * dp
    dT = friction_torque("uniflow", None, 10e5, 600, UNI) - 0.3
    assert dT == pytest.approx(0.005 * (10e5 - p_ref) * 4.3e-6 / (2 * math.pi), rel=1e-9)


def test_speed_terms_and_mean_speeds():
    assert mean_speed("uniflow", 600, UNI) == pytest.approx(2 * 0.0152 * 10, rel=1e-12)
    # Wankel apex: (omega / 3) mean sqrt(9 e^2 + R^2 + 6 e R cos 2b), between (R - 3e) and (R + 3e)
    om = 600 * 2 * math.pi / 60
    v = mean_speed("wankel", 600, WK)
    assert om * (0.030 - 3 * 0.0029) / 3 < v < om * (0.030 + 3 * 0.0029) / 3
    co = fmep_coefficients("uniflow", {"C_Pa_s_m": 1e4, "D_Pa_s2_m2": 2e4}, UNI)
    c = mean_speed("uniflow", 900, UNI)
    T = friction_torque("uniflow", {"C_Pa_s_m": 1e4, "D_Pa_s2_m2": 2e4}, 5e5, 900, UNI)
    fm = co["A_Pa"] + 0.005 * 5e5 + 1e4 * c + 2e4 * c * c
    assert T == pytest.approx(fm * 4.3e-6 / (2 * math.pi), rel=1e-12)


def test_out_of_range_refused():
    with pytest.raises(ValueError):
        friction_torque("uniflow", {"B": 0.5}, 10e5, 600, UNI)
    with pytest.raises(ValueError):
        friction_torque("uniflow", {"nonsense": 1.0}, 10e5, 600, UNI)
