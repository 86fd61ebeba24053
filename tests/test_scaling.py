"""Scaling studies (expander_sim/scaling, docs/SCALING.md): similarity rules, scaled machine files,
``expsim scale`` and ``expsim optimise`` contracts, the loss breakdown closure."""
from __future__ import annotations

import json
import math
import tomllib

import pytest

from expander_sim.api import run_case
from expander_sim.cli import main
from expander_sim.errors import InputError
from expander_sim.machine import load_machine
from expander_sim.machine.sampled import OperatingPoint
from expander_sim.scaling.breakdown import LOSS_KEYS, loss_breakdown
from expander_sim.scaling.optimise import brake_efficiency, isentropic_power, optimise_timing
from expander_sim.scaling.similarity import displacement_of, exponent, scale_data, scale_factor, scaled_spec
from expander_sim.scaling.study import plan, run_point
from expander_sim.scaling.toml_out import dumps, write_machine

MACHINES = ["uniflow", "counterflow", "wankel", "pdsim_piston"]
RECORD_KEYS = ["size_m3", "scale_factor", "rpm", "p_supply_bar", "fluid", "torque_indicated_Nm",
               "torque_brake_Nm", "power_brake_W", "mass_flow_kg_s", "isentropic_efficiency", "open_deg",
               "close_deg", "converged", "loss_fractions"]
POINT = {"uniflow": ("nitrogen", 10e5, 400.0), "counterflow": ("nitrogen", 10e5, 400.0),
         "wankel": ("nitrogen", 10e5, 500.0), "pdsim_piston": ("Nitrogen", 5.01325e5, 3600.0)}


def _nominal(spec):
    op = OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet=spec.default_inlet(), fluid_name="Nitrogen")
    return spec.sample(op, n_grid=int(round(spec.cycle_deg / 2.0)))


# ------------------------------------------------------------------------------------ similarity rules
def test_exponents_of_the_rules():
    assert exponent("bore_mm") == 1 and exponent("exhaust_port_area_mm2") == 2 and exponent("clearance_cc") == 3
    assert exponent("ring_gap_m") == 0 and exponent("solenoid_hot_seat_gap_um") == 0
    assert exponent("solenoid_tau_coil_ms") == 0 and exponent("solenoid_Cd") == 0
    assert exponent("solenoid_d_orifice_mm") == 1          # the valve is sized to the machine
    assert exponent("outer_area_m2") == 2 and exponent("outer_diameter_m") == 1
    assert exponent("no_such_key") is None


@pytest.mark.parametrize("name", MACHINES)
def test_scaled_machine_geometry(name, tmp_path):
    spec = load_machine(name)
    lam = 2.5
    sc = scale_data(spec, lam)
    assert sc.unchanged == []                  # every number of the shipped files has a rule
    path = write_machine(sc.data, tmp_path / "m.toml")
    s2 = load_machine(str(path))               # an ordinary machine file
    assert displacement_of(s2) == pytest.approx(displacement_of(spec) * lam ** 3, rel=1e-12)
    a, b = _nominal(spec), _nominal(s2)
    # clearance (a volume) and wall areas go with lambda^3, lambda^2
    assert b.V.min() == pytest.approx(a.V.min() * lam ** 3, rel=1e-9)
    # (the Wankel's flank areas are integrated numerically on the housing profile: 1e-5)
    assert b.A_wall.max() == pytest.approx(a.A_wall.max() * lam ** 2, rel=1e-5)
    # seal gaps stay absolute; the valve orifice x lambda
    for k, p in spec.calibration.items():
        if k.endswith(("_gap_m", "_gap_um", "_ms")):
            assert s2.calibration[k].value == p.value, k
        if k.endswith("d_orifice_mm"):
            assert s2.calibration[k].value == pytest.approx(p.value * lam)
    if "wall_balance" in spec.data:
        wb0, wb = spec.data["wall_balance"], s2.data["wall_balance"]
        assert wb["outer_area_m2"]["value"] == pytest.approx(wb0["outer_area_m2"]["value"] * lam ** 2)
        assert wb["outer_diameter_m"]["value"] == pytest.approx(wb0["outer_diameter_m"]["value"] * lam)


@pytest.mark.parametrize("name", MACHINES)
@pytest.mark.parametrize("litres", [1.0, 3.0])
def test_every_machine_scales_to_a_litre_and_beyond(name, litres, tmp_path):
    # the scaling studies' range reaches 1 l per chamber: the scaled file, its calibration ranges scaled with
    # it, is an ordinary machine file there (the Wankel's V_extra_cc range reached 120 cc at 1 l against a
    # schema bound of 100 cc, and `expsim scale --geometry wankel --sizes 1l` stopped on it)
    spec = load_machine(name)
    lam = (litres * 1e-3 / displacement_of(spec)) ** (1.0 / 3.0)
    s2 = load_machine(str(write_machine(scale_data(spec, lam).data, tmp_path / "m.toml")))
    assert displacement_of(s2) == pytest.approx(litres * 1e-3, rel=1e-9)


def test_toml_round_trip_of_every_machine():
    for name in MACHINES:
        d = load_machine(name).data
        assert tomllib.loads(dumps(d)) == d


def test_friction_fmep_is_kept_by_the_fmep_rule():
    from expander_sim.losses.friction import friction_torque

    spec = load_machine("uniflow")
    s2 = scaled_spec(spec, 3.0, friction="fmep")
    info0, info2 = _nominal(spec).info, _nominal(s2).info
    p0 = {k: p.value for k, p in spec.calibration.items() if k in ("T_ref_Nm", "B")}
    p2 = {k: p.value for k, p in s2.calibration.items() if k in ("T_ref_Nm", "B", "A_Pa")}
    T0 = friction_torque(info0, p0, 5e5, 300.0)
    T2 = friction_torque(info2, p2, 5e5, 100.0)
    assert T2 == pytest.approx(T0 * 27.0, rel=1e-9)


def test_bad_sizes_are_input_errors():
    with pytest.raises(InputError):
        scale_factor(-1.0, 4.3e-6)
    with pytest.raises(InputError):
        scale_data(load_machine("uniflow"), 0.0)


# --------------------------------------------------------------------------------- the scale command
def test_scale_factor_one_reproduces_run():
    """At lambda = 1 (exact size of the machine) the study point is `expsim run`'s result to 0.1 %."""
    spec = load_machine("uniflow")
    V0 = displacement_of(spec)
    for fluid, rpm in (("nitrogen", 300.0), ("steam", 500.0)):
        task = plan(spec, [V0], [fluid], [10e5], [rpm], rule="piston-speed")[0]
        assert task["lam"] == 1.0
        rec = run_point(task)
        ref = run_case(geometry="uniflow", fluid=fluid, p_supply=10e5, rpm=rpm)
        assert rec["torque_indicated_Nm"] == pytest.approx(ref.torque_indicated_Nm, rel=1e-3)
        assert rec["torque_brake_Nm"] == pytest.approx(ref.torque_brake_Nm, rel=1e-3, abs=1e-6)


def test_scale_cli_at_the_typed_size_reproduces_run(capsys):
    assert main(["scale", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--sizes", "4.3cc",
                 "--rpm", "400", "--rule", "rpm", "--json", "--jobs", "1", "--quiet"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert isinstance(recs, list) and len(recs) == 1
    assert main(["run", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--rpm", "400",
                 "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert recs[0]["rpm"] == 400.0
    assert recs[0]["torque_indicated_Nm"] == pytest.approx(ref["torque_indicated_Nm"], rel=1e-3)


@pytest.mark.parametrize("name", MACHINES)
def test_scale_json_contract_and_closure(name, capsys):
    fluid, p, rpm = POINT[name]
    argv = ["scale", "--geometry", name, "--fluid", fluid, "--p", f"{p / 1e5}bar", "--sizes", "0.1l",
            "--rpm", f"{rpm:g}", "--rule", "piston-speed", "--json", "--jobs", "1", "--quiet"]
    assert main(argv) == 0
    recs = json.loads(capsys.readouterr().out)
    assert len(recs) == 1
    r = recs[0]
    for k in RECORD_KEYS:
        assert k in r, k
    assert set(r["loss_fractions"]) == {"throttling", "incomplete_expansion", "recompression", "heat",
                                        "leakage", "friction"}
    assert r["size_m3"] == pytest.approx(1e-4, rel=1e-9)
    lam = r["scale_factor"]
    assert r["rpm"] == pytest.approx(rpm / lam)          # equal mean piston speed
    ps = r["power_indicated_W"] / r["isentropic_efficiency"]   # m_in dh_s / t_cycle
    # the fractions plus the brake power close the isentropic power of the mass admitted
    total = r["power_brake_W"] + sum(r["loss_fractions"].values()) * ps
    assert total == pytest.approx(ps, rel=5e-3)


def test_rule_rpm_runs_the_listed_speeds(capsys):
    assert main(["scale", "--geometry", "counterflow", "--fluid", "nitrogen", "--p", "10bar", "--sizes",
                 "10cc,20cc", "--rpm", "300", "--rule", "rpm", "--json", "--jobs", "1", "--quiet"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [r["rpm"] for r in recs] == [300.0, 300.0]
    assert recs[1]["scale_factor"] == pytest.approx(2 ** (1 / 3) * recs[0]["scale_factor"])


def test_write_machine(tmp_path):
    out = tmp_path / "big.toml"
    assert main(["scale", "--geometry", "pdsim_piston", "--sizes", "0.5l", "--write-machine", str(out),
                 "--write-only"]) == 0
    spec = load_machine(str(out))
    assert displacement_of(spec) == pytest.approx(5e-4, rel=1e-9)


def test_scale_bad_sizes_exit_2(capsys):
    assert main(["scale", "--geometry", "uniflow", "--sizes", "big"]) == 2
    assert "sizes" in capsys.readouterr().err


# --------------------------------------------------------------------------------- breakdown
def test_breakdown_friction_term_is_the_friction_torque():
    spec = load_machine("uniflow")
    kw = {"geometry": spec, "fluid": "steam", "p_supply": 10e5, "rpm": 300.0}
    r0 = run_case(**kw).to_dict()
    b = loss_breakdown(kw, r0)
    ps = isentropic_power(r0)
    assert b["loss_fractions"]["friction"] == pytest.approx(r0["torque_friction_Nm"] * r0["rpm"] * math.pi / 30 / ps)
    assert b["eta_brake"] == pytest.approx(brake_efficiency(r0))
    assert abs(b["closure"] - 1.0) < 5e-3
    assert set(b["loss_fractions"]) == set(LOSS_KEYS)


# --------------------------------------------------------------------------------- optimise
def test_optimise_json_contract_and_not_worse_than_thesis(capsys):
    assert main(["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--rpm", "400",
                 "--json", "--max-evaluations", "20"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("open_deg", "close_deg", "objective", "value", "evaluations", "converged", "optimiser"):
        assert k in d, k
    assert d["objective"] == "power" and "Nelder-Mead" in d["optimiser"]
    assert d["value"] >= d["baseline"]["objective_value"]
    assert 1 < d["evaluations"] <= 20
    # the optimum is a real run at those angles
    r = run_case(geometry="uniflow", fluid="nitrogen", p_supply=10e5, rpm=400.0, open_deg=d["open_deg"],
                 close_deg=d["close_deg"])
    assert r.power_brake_W == pytest.approx(d["value"], rel=1e-9)


def test_optimise_not_converged_where_a_flatness_probe_beats_the_optimum(capsys):
    """Nelder-Mead met its tolerances on the counter-flow's four angles, yet a probe 5 deg away beat its optimum by
    0.27 % (an outside probe): converged is then false, and the note names the better angles to start from."""
    assert main(["optimise", "--geometry", "counterflow", "--fluid", "steam", "--p", "10bar", "--rpm", "300",
                 "--objective", "efficiency", "--flatness", "5", "--json", "--jobs", "1"]) == 0
    d = json.loads(capsys.readouterr().out)
    best = max(d["flatness"], key=lambda f: f["objective_value"] or -1.0)
    assert best["objective_value"] > d["value"] * (1 + 1e-3)  # the case: a probe beats the optimum
    assert d["converged"] is False
    assert "beats the optimum" in d["note"] and f"--exhaust-open {best['exhaust_open_deg']:g}" in d["note"]
    # and where none does (a search that met its tolerances within its budget), converged and no note
    assert main(["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--rpm", "400",
                 "--json", "--max-evaluations", "150", "--flatness", "3"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert all(f["objective_value"] is None or f["objective_value"] <= d["value"] * (1 + 1e-3) for f in d["flatness"])
    assert d["note"] is None and d["converged"] is True


def test_optimise_is_the_same_on_any_number_of_jobs(capsys):
    # the search is sequential; the runs after it (the optimum's cold re-run, the flatness probes) go to the
    # executor, and give the same answer bit for bit on one process or two
    out = []
    for jobs in ("1", "2"):
        assert main(["optimise", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--rpm", "400",
                     "--json", "--max-evaluations", "12", "--flatness", "3", "--jobs", jobs]) == 0
        out.append(capsys.readouterr().out)
    assert out[0] == out[1]
    d = json.loads(out[0])
    assert len(d["flatness"]) == 4 and all(f["objective_value"] is not None for f in d["flatness"])
    assert d["flatness"][0]["open_deg"] == pytest.approx(d["open_deg"] + 3.0)


def test_optimise_refuses_a_machine_without_a_commanded_inlet():
    with pytest.raises(InputError):
        optimise_timing("pdsim_piston", "Nitrogen", 5e5, 3600.0)
    with pytest.raises(InputError):
        optimise_timing("uniflow", "nitrogen", 10e5, 400.0, objective="torque")


def test_study_point_with_optimisation_is_not_worse():
    spec = load_machine("uniflow")
    t_plain, t_opt = (plan(spec, [1e-4], ["nitrogen"], [10e5], [400.0], optimise=o, max_evaluations=8)[0]
                      for o in (False, True))
    r0, r1 = run_point(t_plain), run_point(t_opt)
    assert r1["power_brake_W"] >= r0["power_brake_W"]
    assert 1 < r1["evaluations"] <= 9 and "Nelder-Mead" in r1["timing"]
    assert r1["rpm"] == pytest.approx(r0["rpm"]) and r1["open_deg"] is not None


@pytest.mark.slow  # an end-to-end run (real processes or a full study)
def test_scale_plots_and_csv(tmp_path, capsys):
    out, plots = tmp_path / "s.csv", tmp_path / "plots"
    assert main(["scale", "--geometry", "uniflow", "--fluid", "nitrogen", "--p", "10bar", "--p", "8bar",
                 "--sizes", "4.3cc,50cc", "--rpm", "300,500", "--out", str(out), "--plots", str(plots),
                 "--jobs", "1", "--quiet"]) == 0
    import csv

    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 2 * 2 * 2 and "loss_friction" in rows[0]
    names = sorted(p.name for p in plots.glob("*.png"))
    assert "efficiency_vs_size.png" in names and "power_vs_size.png" in names
    assert sum(n.startswith("map_") for n in names) == 2 and sum(n.startswith("losses_") for n in names) == 2


def test_pv_areas_and_blow_through_on_a_synthetic_trace():
    from expander_sim.scaling.breakdown import blow_through_fraction, pv_areas

    # 4 cells of 90 deg: filling in cells 0-1 (the exhaust also open in cell 1), compression in cell 3
    r = {"theta_deg": [0.0, 90.0, 180.0, 270.0], "cycle_deg": 360.0, "p_supply_Pa": 10e5, "p_exhaust_Pa": 1e5,
         "chambers": [{"p_Pa": [8e5, 6e5, 2e5, 3e5], "dV_m3_rad": [1e-6, 1e-6, -1e-6, -1e-6]}],
         "paths": [{"mdot_kg_s": [1.0, 1.0, 0.0, 0.0]}, {"mdot_kg_s": [0.0, 1.0, 1.0, 0.0]}]}
    thr, rec = pv_areas(r, [(0, 0)])
    d = math.pi / 2
    assert thr == pytest.approx((2e5 + 4e5) * 1e-6 * d)
    assert rec == pytest.approx((1e5 + 2e5) * 1e-6 * d)
    assert blow_through_fraction(r, [(0, 0)], [(1, 0)]) == pytest.approx(0.5)


def test_a_study_record_says_why_it_is_not_converged(monkeypatch, capsys):
    # a record not converged (here: its loss breakdown's runs cut short) carries the reason, and the command says so
    from expander_sim.scaling import study

    real = study.loss_breakdown

    def short(kw, r0):
        b = real(kw, r0)
        return {**b, "converged_breakdown": False, "breakdown_reason": "loss breakdown, leak-free run: test"}

    monkeypatch.setattr(study, "loss_breakdown", short)
    rec = study.run_point(study.plan(load_machine("pdsim_piston"), [20e-6], ["nitrogen"], [5e5], [3600.0])[0])
    assert rec["converged"] is False and rec["convergence_reason"] == "loss breakdown, leak-free run: test"
    assert "convergence_reason" in study.CSV_COLUMNS
    from fuzz_cases import _answer_lines

    rc = main(["scale", "--geometry", "pdsim_piston", "--fluid", "nitrogen", "--p", "5bar", "--rpm", "3600",
               "--sizes", "20cc", "--jobs", "1", "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0 and json.loads(cap.out)[0]["convergence_reason"] == "loss breakdown, leak-free run: test"
    assert _answer_lines(cap.err) == ["expsim: warning: 20 cc Nitrogen 3600 rpm: not converged: "
                                      "loss breakdown, leak-free run: test"]


def test_scale_replaces_only_files_it_wrote(tmp_path, capsys):
    """An outside CLI probe (twenty-first session): `scale --out` and `--write-machine` wrote over any file (a
    machine file became a CSV table) and a named pipe held the command; `sweep --out` already refused both."""
    import os
    import shutil

    from expander_sim.paths import data_root

    other = tmp_path / "other.csv"
    other.write_text("a,b,c\n")
    keep = tmp_path / "keep.toml"
    shutil.copy(data_root() / "geometries" / "uniflow.toml", keep)
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    base = ["scale", "--geometry", "uniflow", "--sizes", "10cc", "--quiet"]
    for extra, flag in ((["--rpm", "300", "--out", str(other)], "out"), (["--rpm", "300", "--out", str(fifo)], "out"),
                        (["--write-machine", str(keep), "--write-only"], "write-machine")):
        assert main(base + extra) == 2
        assert capsys.readouterr().err.startswith(f"expsim: error: {flag}:")
    assert other.read_text() == "a,b,c\n" and keep.read_text() == (data_root() / "geometries" / "uniflow.toml").read_text()
    new, table = tmp_path / "new.toml", tmp_path / "t.csv"
    for _ in range(2):  # its own outputs, written again by the same command
        assert main(base + ["--write-machine", str(new), "--write-only"]) == 0
        assert main(base + ["--rpm", "300", "--out", str(table)]) == 0
    capsys.readouterr()
    assert load_machine(str(new)).name and table.read_text().startswith("geometry,inlet,fluid")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.toml", "new.toml", "other.csv", "pipe.csv", "t.csv"]


def test_a_size_the_machine_cannot_scale_to_and_a_size_given_twice_are_named_by_sizes(capsys):
    """An outside CLI probe (twenty-first session): 1000 l blamed a key of the scaled file the user never saw, and
    4.3cc,4.3cc wrote the same rows twice."""
    for sizes, words in (("1000l", "a size whose scaled uniflow is a valid machine"), ("4.3cc,4.3cc", "once")):
        assert main(["scale", "--geometry", "uniflow", "--sizes", sizes, "--rpm", "300", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("expsim: error: sizes:") and words in err and err.count("\n") == 1


def test_an_efficiency_with_nothing_admitted_is_reported_as_none_not_minus_one():
    """An outside probe (twenty-first session): at a pressure ratio of about one the flow runs backwards and the
    report showed the search's internal rank of such a run, an efficiency of -1, as a value."""
    opt = optimise_timing("uniflow", "steam", 1.21e5, 600.0, inlet="injector", objective="efficiency",
                          max_evaluations=4).to_dict()
    assert opt["isentropic_efficiency_brake"] is None
    assert opt["objective_value"] is None and opt["value"] is None and opt["baseline"]["objective_value"] is None
    assert all(f["objective_value"] is None for f in opt["flatness"])


def test_a_case_key_run_case_does_not_take_is_named_by_the_plan():
    from expander_sim.scaling.study import plan

    with pytest.raises(InputError) as e:  # it was a TypeError from every point's run
        plan(load_machine("uniflow"), [1e-5], ["nitrogen"], [10e5], [300.0], case={"bogus": 1})
    assert e.value.field == "case key"


def test_a_tiny_size_keeps_only_nominal_speeds_in_range_and_a_failed_point_names_its_size(monkeypatch):
    """A 0.001 cc uni-flow was refused because its injector's nominal speeds, scaled to equal piston speed, pass
    30000 rpm, though the run was at 600 rpm on the solenoid; and a failed point's record had no size and no
    inlet (an outside probe)."""
    from expander_sim import api
    from expander_sim.errors import SolverError
    from expander_sim.machine import RPM_RANGE

    spec = load_machine("uniflow")
    tasks = plan(spec, [1e-9], ["steam"], [10e5], [600.0])
    data = tasks[0]["data"]
    assert all(RPM_RANGE[0] <= x <= RPM_RANGE[1] for v in data["tested_rpm"].values() for x in v)
    assert max(data["scaling"]["tested_rpm_outside_range"]["injector"]) > RPM_RANGE[1]

    def fail(**kw):
        raise SolverError("no cyclic state")

    monkeypatch.setattr(api, "run_case", fail)
    rec = run_point(tasks[0])
    assert rec["error"] == "no cyclic state" and rec["size_m3"] == pytest.approx(1e-9) and rec["inlet"] == "solenoid"
