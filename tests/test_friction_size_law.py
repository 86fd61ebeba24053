"""The friction size law of the scaling studies: the Patton-Nitschke-Heywood rubbing-friction terms
(SAE 890836 as revised in SAE 2003-01-0725, eqs. 7.b/8.b; losses/friction.py) against the published
formula evaluated by hand, their exponents under geometric similarity at equal mean piston speed, and the
scaled machine files' Chen-Flynn constant."""
from __future__ import annotations

import pytest

from expander_sim.errors import InputError
from expander_sim.losses.friction import PNH_PROPORTIONS, fmep_coefficients, pnh_fmep_terms, pnh_size_ratio
from expander_sim.machine import load_machine
from expander_sim.scaling.similarity import _nominal_sample, scale_data, scaled_spec


def test_terms_against_the_published_formula():
    # B = S = 100 mm, N = 1000 rpm, 5 mains of 50 x 20 mm, big ends 50 x 20 mm, 4 cylinders; by hand:
    # seals 1.22e5 * 50 / (1e4 * 100 * 4) = 1.525 kPa; mains 3.03e-4 * 1000 * 50^3 * 20 * 5 / 4e6 = 0.946875;
    # turbulent 1.35e-10 * 50^2 * 1000^2 * 5 / 4 = 0.421875; skirt 294 * (2 * 0.1 * 1000 / 60) / 100 = 9.8;
    # rings 4.06e4 * (1 + 500 / 1000) / 100^2 = 6.09; big ends 3.03e-4 * 1000 * 50^3 * 20 * 4 / 4e6 = 0.7575
    t = pnh_fmep_terms(100.0, 100.0, 1000.0, 50.0, 20.0, 5, 50.0, 20.0, n_cyl=4)
    expect = {"crank_seals": 1525.0, "main_bearings": 946.875, "main_turbulent": 421.875,
              "piston_skirt": 9800.0, "ring_tension": 6090.0, "rod_bearings": 757.5}
    assert set(t) == set(expect)
    for k, v in expect.items():
        assert t[k] == pytest.approx(v, rel=1e-12), k


def test_size_ratio_follows_the_terms_exponents():
    """Every length x lam, speed / lam: seals and rings ~ lam^-2 (rings with their 1 + 500/N factor),
    skirt ~ lam^-1, the bearing terms size-free."""
    B, S, N, lam = 18.0, 16.9, 400.0, 4.0
    p = PNH_PROPORTIONS
    t = pnh_fmep_terms(B, S, N, p["main_d"] * B, p["main_l"] * B, p["n_main"], p["rod_d"] * B, p["rod_l"] * B)
    scaled = (t["crank_seals"] / lam ** 2 + t["main_bearings"] + t["main_turbulent"] + t["piston_skirt"] / lam
              + t["ring_tension"] / lam ** 2 * (1 + 500 * lam / N) / (1 + 500 / N) + t["rod_bearings"])
    assert pnh_size_ratio(B * 1e-3, S * 1e-3, N, lam) == pytest.approx(scaled / sum(t.values()), rel=1e-12)
    assert pnh_size_ratio(B * 1e-3, S * 1e-3, N, 1.0) == pytest.approx(1.0, rel=1e-15)
    # falls monotonically with size
    r = [pnh_size_ratio(B * 1e-3, S * 1e-3, N, x) for x in (1.0, 2.0, 4.0, 8.0)]
    assert all(a > b for a, b in zip(r, r[1:]))


def _A(spec):
    info = _nominal_sample(spec).info
    params = {k: p.value for k, p in spec.calibration.items() if k in ("T_ref_Nm", "A_Pa", "B")}
    return fmep_coefficients(info, params)["A_Pa"], info


@pytest.mark.parametrize("name", ["uniflow", "counterflow"])
def test_scaled_files_carry_the_base_fmep_times_the_ratio(name):
    spec = load_machine(name)
    A0, info = _A(spec)
    speeds = sorted(spec.data["tested_rpm"][spec.default_inlet()])
    n_ref = speeds[len(speeds) // 2]                     # the middle tested speed
    for lam in (1.0, 2.5, 6.0):
        sc = scale_data(spec, lam)
        A = sc.data["calibration"]["A_Pa"]["value"]
        assert A == pytest.approx(A0 * pnh_size_ratio(info.bore_m, info.stroke_m, n_ref, lam), rel=1e-12)
        assert "Patton-Nitschke-Heywood" in sc.data["calibration"]["A_Pa"]["source"]
        assert sc.data["scaling"]["friction_rule"] == "pnh"
        assert scale_data(spec, lam, friction="fmep").data["calibration"]["A_Pa"]["value"] == pytest.approx(A0)
    # rescaling a scaled file composes, 2 x 3 = 6: its A_Pa is the base, its tested speeds / 2 the reference
    a6 = scale_data(spec, 6.0).data["calibration"]["A_Pa"]["value"]
    a23 = scale_data(scaled_spec(spec, 2.0), 3.0).data["calibration"]["A_Pa"]["value"]
    assert a23 == pytest.approx(a6, rel=1e-9)


def test_wankel_keeps_its_fmep_and_bad_rules_are_refused():
    spec = load_machine("wankel")
    A0, _ = _A(spec)
    sc = scale_data(spec, 3.0)
    assert sc.data["calibration"]["A_Pa"]["value"] == pytest.approx(A0)
    assert "kept at every size" in sc.data["calibration"]["A_Pa"]["source"]
    assert sc.data["scaling"]["friction_rule"] == "fmep"  # what it ran, not "pnh" (an outside probe)
    with pytest.raises(InputError, match="friction-rule: 'pnh' is not allowed; expected fmep for wankel"):
        scale_data(spec, 3.0, friction="pnh")  # no bore and stroke for the PNH terms
    with pytest.raises(InputError):
        scale_data(load_machine("uniflow"), 2.0, friction="constant")
