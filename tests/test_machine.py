"""Machines load, sample on the contract grid, and bad input gives one-line InputErrors."""
import math

import numpy as np
import pytest

from expander_sim.errors import InputError
from expander_sim.machine import OperatingPoint, load_machine

MACHINES = ["uniflow", "counterflow", "wankel", "pdsim_piston"]


def op(**kw):
    d = dict(rpm=400.0, p_supply=10e5, p_exhaust=1.2e5, inlet=None, fluid_name="Water")
    d.update(kw)
    return OperatingPoint(**d)


@pytest.mark.parametrize("name", MACHINES)
def test_machines_load_and_sample(name):
    spec = load_machine(name)
    for inlet in spec.inlets:
        sm = spec.sample(op(inlet=inlet))
        n = sm.theta.size
        assert n == round(math.degrees(sm.cycle_rad) / 0.25)
        assert sm.V.shape == sm.dV.shape == sm.A_wall.shape == (sm.n_ch, n)
        assert np.all(sm.V > 0) and np.all(sm.A_wall > 0)
        h = sm.cycle_rad / n
        fd = (np.roll(sm.V, -1, axis=1) - np.roll(sm.V, 1, axis=1)) / (2 * h)   # periodic central difference
        assert np.max(np.abs(fd - sm.dV)) < 1e-4 * np.max(np.abs(sm.dV))
        for p in sm.paths:
            assert p.CA.shape == (n,) and np.all(np.isfinite(p.CA)) and p.CA.min() >= 0
            assert p.a in ("supply", "exhaust") or 0 <= p.a < sm.n_ch
            assert p.b in ("supply", "exhaust") or 0 <= p.b < sm.n_ch
        assert sm.displacement_m3 > 0 and sm.inlet == inlet
        assert spec.tested_rpm(inlet)


def test_displacements_and_info():
    d = {n: load_machine(n).sample(op()).displacement_m3 for n in MACHINES}
    assert d["uniflow"] == pytest.approx(4.3e-6, rel=0.01)
    assert d["counterflow"] == pytest.approx(4.89e-6, rel=0.01)
    assert d["wankel"] == pytest.approx(4.97e-6, rel=1e-9)
    assert d["pdsim_piston"] == pytest.approx(20e-6)
    sm = load_machine("wankel").sample(op())
    V = sm.V
    assert np.allclose(V.max(axis=1) - V.min(axis=1), 4.97e-6, rtol=1e-5)
    for k in ("eccentricity_m", "generating_radius_m", "rotor_width_m", "side_seal_length_m"):
        assert getattr(sm.info, k) > 0
    su = load_machine("uniflow").sample(op(rpm=600))
    assert su.info.mean_speed_m_s(600) == pytest.approx(2 * 16.9e-3 * 600 / 60)
    assert su.info.piston_ring_circumference_m == pytest.approx(math.pi * 18e-3)


def test_uniflow_top_of_compression_about_7_bar():
    sm = load_machine("uniflow").sample(op())
    V = sm.V[0]
    ex = [p for p in sm.paths if p.name == "exhaust"][0].CA
    i_close = np.flatnonzero(ex > 0)[-1] + 1      # exhaust ports covered again
    p_tdc = 1.013e5 * (V[i_close] / V.min()) ** 1.4
    assert 6e5 < p_tdc < 8.5e5


def test_wankel_chambers_and_inlet_exposure():
    sm = load_machine("wankel").sample(op(inlet="port"))
    th = sm.theta
    n = th.size
    for k in range(3):
        # chamber k+1 = chamber k shifted by 360 shaft deg
        np.testing.assert_allclose(np.roll(sm.V[0], n // 3 * k), sm.V[k], rtol=1e-9)
    # the geometric port uncovering (the inlet path also holds the supply fitting in series)
    from expander_sim.geometry import wankel as wk
    from expander_sim.machine.builders import wankel_geometry
    g = wankel_geometry(load_machine("wankel"))
    A = sum(wk.peripheral_port_area(th, 0, g["e"], g["R"], psi, g["port_len"], g["port_w"])
            for psi in (g["psi_in"], g["psi_in"] + math.pi))
    exposed = (A >= 0.5 * A.max()).mean() * 360      # rotor deg per rotor turn
    assert exposed == pytest.approx(240, abs=0.5)     # 2 ports x 120 rotor deg (3.2.1)
    ex = sm.paths[3].CA
    assert (ex >= 0.5 * ex.max()).mean() * 360 == pytest.approx(120, abs=0.5)   # 2 x 60 rotor deg


def test_wankel_solenoid_in_series_and_dt_shaft():
    sp = load_machine("wankel")
    s_port = sp.sample(op(inlet="port"))
    s_sol = sp.sample(op(inlet="solenoid"))
    assert np.all(s_sol.paths[0].CA <= s_port.paths[0].CA + 1e-15)
    t = s_sol.timing["solenoid_1"]
    # Table 4-14's dt = 80 read as shaft degrees (valves/timings/wankel_solenoid.csv gives the reasons)
    assert t["open_before_tdc_deg"] + t["close_after_tdc_deg"] == pytest.approx(80)
    assert t["dt_rotor_deg"] == pytest.approx(80 / 3)


def test_wankel_solenoid_start_moves_the_whole_pulse():
    sp = load_machine("wankel")
    moved = sp.with_params(solenoid_start_before_tdc_deg=30.0)
    t = moved.sample(op(inlet="solenoid")).timing["solenoid_1"]
    assert (t["open_before_tdc_deg"], t["close_after_tdc_deg"]) == (30.0, 50.0)   # the pulse keeps its 80 deg
    assert "solenoid_start_before_tdc_deg" in t["source"]
    # the same chamber areas as the same timing typed as an override
    by_hand = sp.sample(op(inlet="solenoid", open_deg=30.0, close_deg=50.0))
    assert np.array_equal(moved.sample(op(inlet="solenoid")).paths[0].CA, by_hand.paths[0].CA)
    # a typed timing is the user's: the calibrated start does not move it
    t = moved.sample(op(inlet="solenoid", open_deg=5.0, close_deg=50.0)).timing["solenoid_1"]
    assert (t["open_before_tdc_deg"], t["close_after_tdc_deg"]) == (5.0, 50.0)
    with pytest.raises(InputError, match="solenoid_start_before_tdc_deg"):
        sp.with_params(solenoid_start_before_tdc_deg=300.0).sample(op(inlet="solenoid"))


def test_wankel_solenoid_feed_is_its_own_bore():
    sp = load_machine("wankel")
    a = sp.with_params(solenoid_feed_d_mm=1.0, port_feed_d_mm=2.0)
    b = sp.with_params(solenoid_feed_d_mm=3.0, port_feed_d_mm=2.0)
    assert a.sample(op(inlet="solenoid")).timing["port_feed"]["d_m"] == pytest.approx(1.0e-3)
    assert b.sample(op(inlet="solenoid")).timing["port_feed"]["d_m"] == pytest.approx(3.0e-3)
    # the port configuration keeps its own line: the solenoid's bore does not move it
    assert np.array_equal(a.sample(op(inlet="port")).paths[0].CA, b.sample(op(inlet="port")).paths[0].CA)
    # a wider line in series lets more through: never less area anywhere
    assert np.all(b.sample(op(inlet="solenoid")).paths[0].CA >= a.sample(op(inlet="solenoid")).paths[0].CA)
    with pytest.raises(InputError, match="solenoid_feed_d_mm"):
        sp.with_params(solenoid_feed_d_mm=0.1).sample(op(inlet="solenoid"))


def test_injector_half_the_solenoid_area():
    sp = load_machine("uniflow")
    a = sp.sample(op(inlet="solenoid", fluid_name="Nitrogen")).paths[0].CA.max()
    b = sp.sample(op(inlet="injector", fluid_name="Nitrogen")).paths[0].CA.max()
    assert b == pytest.approx(0.5 * a)


def test_timing_from_table_and_override():
    sp = load_machine("uniflow")
    t = sp.sample(op(rpm=300)).timing["inlet"]
    assert (t["open_before_tdc_deg"], t["close_after_tdc_deg"]) == (9, 36)
    t = sp.sample(op(rpm=300, open_deg=5.0, close_deg=50.0)).timing["inlet"]
    assert (t["open_before_tdc_deg"], t["close_after_tdc_deg"]) == (5.0, 50.0)
    assert "override" in t["source"]
    # at higher speed the same commanded delay costs more crank degrees
    t2 = sp.sample(op(rpm=600, open_deg=5.0, close_deg=50.0)).timing["inlet"]
    assert t2["opening_start_deg_after_tdc"] - (-5.0) == pytest.approx(2 * (t["opening_start_deg_after_tdc"] + 5.0))


def test_with_params_and_calibration_table():
    sp = load_machine("uniflow")
    cal = sp.calibration_parameters()
    for k in ("clearance_cc", "Cd_exhaust_port", "solenoid_Cd", "solenoid_d_orifice_mm", "solenoid_t_stroke_open_ms"):
        assert cal[k].min <= cal[k].value <= cal[k].max
    sp2 = sp.with_params(clearance_cc=1.5)
    assert sp2.sample(op()).V.min() == pytest.approx(1.5e-6)
    assert sp.sample(op()).V.min() == pytest.approx(1.0e-6)
    with pytest.raises(InputError):
        sp.with_params(clearance_cc=5.0)


def one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 300
    return msg


def test_bad_inputs_are_one_line_input_errors(tmp_path):
    with pytest.raises(InputError) as e:
        load_machine("nonesuch")
    assert "geometry" in one_line(e)
    sp = load_machine("wankel")
    with pytest.raises(InputError) as e:
        sp.sample(op(inlet="injector"))
    assert "inlet" in one_line(e) and "port" in one_line(e)
    with pytest.raises(InputError) as e:
        sp.sample(op(rpm=-100))
    assert one_line(e).startswith("rpm")
    with pytest.raises(InputError) as e:
        load_machine("uniflow").sample(op(open_deg=200.0, close_deg=200.0))
    assert one_line(e).startswith("close: 200.0 is not allowed")  # the flag the user typed
    assert "here 200 + 200 = 400" in one_line(e)
    with pytest.raises(InputError) as e:
        load_machine("uniflow").sample(op(open_deg=400.0))
    assert one_line(e).startswith("open: 400.0 is not allowed; expected [-360, 360] crank deg")
    with pytest.raises(InputError) as e:
        load_machine("uniflow").sample(op(open_deg=10.0, close_deg=-20.0))
    assert one_line(e).startswith("close: -20.0 is not allowed") and "here 10 + -20 = -10" in one_line(e)
    with pytest.raises(InputError):
        sp.sample(op(), n_grid=3)
    # missing field
    src = (load_machine("uniflow").path).read_text()
    bad = tmp_path / "nobore.toml"
    bad.write_text("\n".join(l for l in src.splitlines() if not l.startswith("bore_mm")))
    with pytest.raises(InputError) as e:
        load_machine(str(bad))
    assert "bore_mm" in one_line(e) and "missing" in one_line(e)
    # calibration value outside its range
    bad2 = tmp_path / "badcal.toml"
    bad2.write_text(src.replace("value = 1.0\nmin = 0.3", "value = 3.0\nmin = 0.3"))
    with pytest.raises(InputError) as e:
        load_machine(str(bad2))
    assert "clearance_cc" in one_line(e) and "[0.3, 2]" in one_line(e)
    # not TOML
    bad3 = tmp_path / "junk.toml"
    bad3.write_text("name = [unclosed\n")
    with pytest.raises(InputError) as e:
        load_machine(str(bad3))
    one_line(e)
    # geometry out of its physical range
    bad4 = tmp_path / "rod.toml"
    bad4.write_text(src.replace("rod_mm = { value = 32.0", "rod_mm = { value = 5.0"))
    with pytest.raises(InputError) as e:
        load_machine(str(bad4))
    assert "rod_mm" in one_line(e)


def test_user_machine_from_own_toml(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("""
name = "mine"
type = "user"
cycle_deg = 360
inlets = ["port"]
[tested_rpm]
port = [1000]
[[chambers]]
[chambers.volume]
type = "table"
theta_deg = [0, 60, 120, 180, 240, 300]
V_cc = [2.0, 5.0, 11.0, 14.0, 11.0, 5.0]
[chambers.wall]
type = "constant"
area_mm2 = 2000
[[paths]]
name = "in"
a = "supply"
b = 0
Cd = 0.8
[paths.area]
type = "trapezoid"
open_deg = 350
close_deg = 60
ramp_deg = 10
A_max_mm2 = 10
[[paths]]
name = "out"
a = 0
b = "exhaust"
[paths.area]
type = "table"
theta_deg = [0, 150, 180, 300, 330]
A_mm2 = [0, 0, 20, 20, 0]
""")
    sp = load_machine(str(f))
    sm = sp.sample(op(rpm=1000), n_grid=720)
    assert sm.V[0, 0] == pytest.approx(2e-6)
    assert sm.paths[0].CA.max() == pytest.approx(0.8 * 10e-6)
    assert sm.paths[1].CA.max() == pytest.approx(20e-6)
    h = sm.cycle_rad / 720
    fd = (np.roll(sm.V[0], -1) - np.roll(sm.V[0], 1)) / (2 * h)
    assert np.max(np.abs(fd - sm.dV[0])) < 1e-3 * np.abs(sm.dV).max()
    f.write_text(f.read_text().replace('b = "exhaust"', 'b = "nowhere"'))
    with pytest.raises(InputError) as e:
        load_machine(str(f))
    assert "paths[1].b" in one_line(e)


def _cf_variant(tmp_path, **operation):
    """The counter-flow file with its [operation] replaced (written next to a copy of the file)."""
    import re
    src = load_machine("counterflow").path.read_text()
    block = "[operation]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in operation.items())
    text = re.sub(r"\[operation\]\n(?:#.*\n|\w+ = .*\n)*", block, src)
    p = tmp_path / "cf.toml"
    p.write_text(text)
    return load_machine(str(p))


def test_counterflow_fires_every_revolution_exhaust_after_admission():
    spec = load_machine("counterflow")
    assert spec.cycle_deg == 360.0
    for fluid, rpm in (("Water", 200.0), ("Nitrogen", 500.0)):
        sm = spec.sample(op(rpm=rpm, fluid_name=fluid, inlet="solenoid"))
        t_in, t_ex = sm.timing["inlet"], sm.timing["exhaust"]
        # App. Table 18 read as angles after TDC: the exhaust command follows the inlet's closing command
        assert -t_ex["open_before_tdc_deg"] > t_in["close_after_tdc_deg"]
        ex = [p for p in sm.paths if p.name == "exhaust"][0].CA
        deg = np.degrees(sm.theta)
        first_open = deg[np.flatnonzero(ex > 0)[0]]
        assert first_open > -t_ex["open_before_tdc_deg"]     # it opens after its command (response delay)


def test_counterflow_720_reading_still_available(tmp_path):
    spec = _cf_variant(tmp_path, cycle_deg=720, exhaust_timing="about_exhaust_tdc")
    assert spec.cycle_deg == 720.0
    sm = spec.sample(op(rpm=300.0, inlet="solenoid"))
    assert sm.timing["exhaust"]["tdc_deg"] == 360.0
    with pytest.raises(InputError, match="cycle_deg"):
        _cf_variant(tmp_path, cycle_deg=540)
    with pytest.raises(InputError, match="exhaust_timing"):
        _cf_variant(tmp_path, cycle_deg=360, exhaust_timing="about_exhaust_tdc")


def test_speeds_below_one_rpm_are_refused_before_the_valve_dynamics():
    """Found by the API fuzz: 1e-308 rpm overflowed the valves' time-based dynamics (a ValueError)."""
    with pytest.raises(InputError) as e:
        load_machine("counterflow").sample(op(rpm=1e-308))
    assert one_line(e).startswith("rpm: 1e-308 is not allowed; expected [1, 30000] rpm")
