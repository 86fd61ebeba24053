"""``expsim validate`` and ``expsim calibrate``: the thesis comparison, printed, as JSON and as plots."""
from __future__ import annotations

import argparse
import json
import sys

from .errors import InputError, check_output_path
from .executor import add_executor_args
from .progress import add_quiet_arg


def _add_targets(p, what: str, default: str | None = "table") -> None:
    """``--targets`` of validate and calibrate (validation/calibrate.py TARGETS, fit_points); validate's
    default is None so that the flag given without --cross can be refused (it applies "table" there)."""
    p.add_argument("--targets", choices=["table", "measured", "combined"], default=default,
                   help=f"{what}: the table's torque (default), the p-V torque (indicated) and the transducer "
                        "reading (brake, where the motored friction is known), or both readings of the indicated "
                        "work weighted by their agreement (combined)")


def add_commands(sub) -> None:
    v = sub.add_parser("validate", help="every measured point of the thesis against expsim and GT-POWER")
    v.add_argument("--json", action="store_true", help="one JSON list, a record per torque point")
    v.add_argument("--plots", default=None, metavar="DIR", help="write PNG plots into DIR")
    v.add_argument("--machine", action="append", help="only these machines (uniflow, counterflow, wankel)")
    v.add_argument("--write-known-misses", action="store_true",
                   help="record today's misses in validation_data/known_misses.csv (keeps the causes written)")
    v.add_argument("--cross", action="store_true",
                   help="cross-validation: each 10 bar series predicted by a fit that left it out")
    v.add_argument("--max-evals", type=int, default=None,
                   help="objective evaluations of each --cross refit (default 20, a quick look; the joint refits "
                        "of validation_data/joint_fit.toml stop on their tolerance after about 140, ~3.5 min each "
                        "on 2 cores)")
    _add_targets(v, "torque targets of the --cross refits", default=None)
    v.add_argument("--in-sample", action="store_true",
                   help="with --cross: one refit per pair on all its series predicts them all (the reference)")
    v.add_argument("--fit-fluid", default=None, metavar="FLUID",
                   help="with --cross: one joint refit on this fluid's 10 bar series only predicts the other "
                        "fluid's (nitrogen: fit on nitrogen only, predict steam)")
    v.add_argument("--checkpoint", default=None, metavar="FILE",
                   help="with --cross: keep each finished refit in FILE; the same command run again takes the "
                        "refits of the same inputs from it and runs only the rest (a killed run loses none)")
    add_executor_args(v)
    add_quiet_arg(v)
    v.set_defaults(func=cmd_validate)
    c = sub.add_parser("calibrate", help="fit a machine-and-valve pair's parameters, write them to its file")
    c.add_argument("--geometry", default=None, help="uniflow, counterflow or wankel (required without --joint)")
    c.add_argument("--joint", action="store_true",
                   help="the joint fit of validation_data/joint_fit.toml: the shared solenoid valve and each "
                        "machine's own parameters on every member series at once (writes the valve and machine files)")
    c.add_argument("--inlet", default=None, help="the valve of the pair (default: the machine's first)")
    add_executor_args(c)
    add_quiet_arg(c)
    c.add_argument("--max-evals", type=int, default=None,
                   help="objective evaluations (default 60; with --joint 120)")
    c.add_argument("--dry-run", action="store_true", help="do not write the machine file")
    _add_targets(c, "torque targets", default=None)  # None: refused with --joint, "table" without
    c.set_defaults(func=cmd_calibrate)


TORQUE_JSON_KEYS = ["quantity", "machine", "inlet", "fluid", "p_supply_bar", "rpm", "torque_measured_Nm",
                    "torque_sim_Nm", "torque_sim_lo_Nm", "torque_sim_hi_Nm", "torque_sim_gauge_Nm", "torque_gt_Nm",
                    "error_sim", "error_gt", "torque_brake_sim_Nm", "mass_flow_sim_kg_s", "exhaust_quality_sim",
                    "T_wall_K", "converged", "status", "source", "error_message", "torque_pv_Nm", "error_pv",
                    "error_sim_vs_pv", "torque_indicated_sim_Nm"]
QUANTITY_JSON_KEYS = ["quantity", "machine", "inlet", "fluid", "p_supply_bar", "rpm", "measured", "sim", "sim_lo",
                      "sim_hi", "sim_gauge", "source"]
# an exhaust-quality record adds the SQA reading with the model's own flow through the exhaust line (a sensitivity;
# ``sim`` has the rig's weighed flow there, validation/sqa_line.py)
DRYNESS_JSON_KEYS = QUANTITY_JSON_KEYS + ["sim_model_flow"]


def check_machines(machines) -> None:
    """``--machine``: each one a machine the thesis's tables hold."""
    from .validation import data

    known = sorted({r["machine"] for r in data.load_torque()})
    for m in machines or ():
        if m not in known:
            raise InputError("machine", m, ", ".join(known))


def bound_fraction() -> float:
    """How near a bound (share of the range) a calibrated value is a model-form warning (uncertainty.toml)."""
    from .validation import uncertainty

    return uncertainty.load_settings()["parameters"]["bound_warning_fraction"]["value"]


def model_form_warnings(machines) -> list[str]:
    """:func:`~expander_sim.validation.calibrate.bound_warnings` of every machine-and-valve pair validated."""
    from .machine import load_machine
    from .validation import compare
    from .validation.calibrate import bound_warnings

    from .validation import joint

    frac = bound_fraction()
    plan = joint.load_plan()
    out = []
    if plan is not None:
        out.extend(joint.joint_bound_warnings(plan, joint.calibrated_values(plan), frac))
    for m, inlet in sorted({(r["machine"], r["inlet"]) for r in compare.torque_rows(machines)}):
        if plan is None or plan.member(m, inlet) is None:
            out.extend(bound_warnings(load_machine(m), inlet, fraction=frac))
    return out


def gate_counts() -> dict:
    """Points gated by tests/test_validation.py (measured torque, steam mass flow, exhaust dryness) and the
    known misses."""
    from .validation import compare
    from .validation.known_misses import load_known_misses

    known = load_known_misses()
    n_t = sum(r["status"] == "measured" for r in compare.torque_rows())
    return {"torque": n_t, "mass_flow": len(compare.mass_flow_rows()), "exhaust_quality": len(compare.dryness_rows()),
            "known_torque": sum(k[0] == "torque" for k in known),
            "known_mass_flow": sum(k[0] == "mass_flow" for k in known),
            "known_exhaust_quality": sum(k[0] == "exhaust_quality" for k in known)}


def cmd_validate(a: argparse.Namespace) -> int:
    from .executor import Executor
    from .progress import Progress
    from .validation import compare, intervals, summary

    if a.cross:
        return cmd_cross(a)
    for flag, value, what in (("fit-fluid", a.fit_fluid, "a fluid of a --cross run"),
                              ("checkpoint", a.checkpoint, "a file of a --cross run"),
                              ("in-sample", a.in_sample or None, "a --cross run"),
                              ("max-evals", a.max_evals, "a budget of a --cross run's refits"),
                              ("targets", a.targets, "the targets of a --cross run's refits")):
        if value is not None:  # a flag of the cross-validation alone
            raise InputError(flag, value, f"{what} (it has no meaning without --cross)")
    if a.plots is not None:
        check_output_path("plots", a.plots, directory=True)  # before the runs, not after them
    if not a.write_known_misses:  # a list naming a point no table measured: said before the runs (refreshing it
        from .validation.known_misses import load_known_misses  # with --write-known-misses rewrites it)

        load_known_misses()
    check_machines(a.machine)
    specs = compare.load_spec_cache()
    rows = compare.torque_rows(a.machine) + compare.mass_flow_rows(a.machine) + compare.dryness_rows(a.machine)
    compare.check_series(rows)
    rows = intervals.with_joint_rows(rows)  # a member's interval needs every joint fit point's sensitivities
    n_runs = len(intervals.plan_tasks(rows, specs)[0])
    with Executor(jobs=a.jobs, scheduler=a.scheduler, fluids=[r["fluid"] for r in rows]) as ex:
        with Progress(n_runs, "validate", quiet=a.quiet) as bar:
            pred = intervals.run_predictions(rows, specs, executor=ex, progress=lambda i, n, r: bar.update(
                f"{r['machine']} {r['inlet']} {r['fluid']} {r['rpm']} rpm"))
        # the maximum powers outside the torque tables: text report only (the JSON list is the tables')
        powers = [] if a.json else summary.summary_records(specs, ex, machines=a.machine)
    recs = compare.torque_records(machines=a.machine, pred=pred)
    mass = compare.mass_flow_records(pred=pred, machines=a.machine)
    dry = compare.dryness_records(pred=pred, machines=a.machine)
    if a.write_known_misses:
        from .validation.known_misses import write_known_misses
        n = write_known_misses(recs, mass, dry)
        sys.stderr.write(f"{n} known misses written\n")
    if a.plots:
        from .validation.plots import write_plots  # matplotlib only when asked for
        write_plots(recs, a.plots, spec_for=specs)
    warnings = model_form_warnings(a.machine)
    for w in warnings:
        sys.stderr.write(w + "\n")
    if a.json:
        print(json.dumps([{k: r[k] for k in TORQUE_JSON_KEYS} for r in recs]
                         + [{k: r[k] for k in QUANTITY_JSON_KEYS} for r in mass]
                         + [{k: r[k] for k in DRYNESS_JSON_KEYS} for r in dry]))
        return 0
    print_validation(recs, mass, dry, pred, warnings, powers)
    return 0


def cmd_cross(a: argparse.Namespace) -> int:
    """``expsim validate --cross [--json]``."""
    from .executor import Executor
    from .progress import Progress
    from .validation import compare
    from .validation.cross import cross_records, cross_summary

    from .validation import joint
    from .validation.cross import per_pair_refits

    for flag, value in (("write-known-misses", a.write_known_misses or None), ("plots", a.plots)):
        if value is not None:  # the in-sample run's outputs: a cross-validation would silently not write them
            raise InputError(flag, value, "an output of `expsim validate` without --cross")
    a.max_evals = 20 if a.max_evals is None else a.max_evals
    if a.max_evals < 1:
        raise InputError("max-evals", a.max_evals, "an integer >= 1")
    check_machines(a.machine)
    plan = joint.load_plan()
    own = per_pair_refits(a.machine, plan)
    if a.targets is not None and plan is not None and not own:
        raise InputError("targets", a.targets, f"the targets of per-pair refits; these series are refit jointly, on "
                         f"the joint plan's own ({plan.targets}, validation_data/joint_fit.toml)")
    a.targets = a.targets or "table"
    if plan is None:
        sys.stderr.write("validate --cross: no validation_data/joint_fit.toml: each pair is refit on its own "
                         "calibration plan\n")
    targets_used = "; ".join(([f"{plan.targets} (the joint plan's)"] if plan is not None else [])
                             + ([f"{a.targets} (per-pair refits)"] if own else []))
    if a.fit_fluid is not None:
        from .validation.cross import check_fit_fluid

        if a.in_sample:
            raise InputError("fit-fluid", a.fit_fluid, "a fit on one fluid alone, so not with --in-sample")
        check_fit_fluid(plan, a.fit_fluid, a.machine)  # before any process starts
    checkpoint = None
    if a.checkpoint is not None:
        from .validation.checkpoint import RefitCheckpoint

        check_output_path("checkpoint", a.checkpoint)
        checkpoint = RefitCheckpoint(a.checkpoint, {"max_evals": a.max_evals, "targets": a.targets,
                                                    "in_sample": a.in_sample, "fit_fluid": a.fit_fluid})
    try:
        with Progress(None, "validate --cross", quiet=a.quiet) as bar, \
                Executor(jobs=a.jobs, scheduler=a.scheduler, fluids=compare.VALIDATED_FLUIDS) as ex:
            recs = cross_records(a.machine, max_evals=a.max_evals, jobs=a.jobs, scheduler=a.scheduler, executor=ex,
                                 targets=a.targets, in_sample=a.in_sample, fit_fluid=a.fit_fluid,
                                 checkpoint=checkpoint,
                                 progress=lambda n, cost, params: bar.update(f"refit evaluation {n}: cost {cost:.4f}"))
    finally:
        if checkpoint is not None:
            checkpoint.close()
            print(f"validate --cross: {checkpoint.reused} refit(s) taken from {a.checkpoint}, {checkpoint.run} run and "
                  "kept there", file=sys.stderr)
    if a.json:
        keys = {"torque": TORQUE_JSON_KEYS, "mass_flow": QUANTITY_JSON_KEYS, "exhaust_quality": DRYNESS_JSON_KEYS}
        print(json.dumps([{**{k: r[k] for k in keys[r["quantity"]]}, "excluded_series": r["excluded_series"],
                           "series": r["series"], "cross_fit": r["cross_fit"]} for r in recs]))
        return 0
    f = compare.fmt_pct
    what = ("a refit on all its pair's series (in sample)" if a.in_sample else
            f"one joint fit on the {a.fit_fluid} series only" if a.fit_fluid else "a fit that left it out")
    print(f"cross-validation: each 10 bar series predicted by {what} (refits: at most {a.max_evals} evaluations "
          f"each, from the machine files' starting values; torque targets: {targets_used})")
    fits = {}
    for r in recs:
        fits.setdefault(r["series"], r["cross_fit"])
        if r["quantity"] == "torque":
            meas = f"{r['torque_measured_Nm']:8.4f}"
            sim = "failed" if r["torque_sim_Nm"] is None else f"{r['torque_sim_Nm']:8.4f}"
            print(f"  {r['series']:<32} {r['rpm']:5d} rpm: measured {meas}, expsim {sim} ({f(r['error_sim'])})"
                  + ("" if r["torque_pv_Nm"] is None else f", p-V {r['torque_pv_Nm']:.4f} ({f(r['error_sim_vs_pv'])})"))
    s = cross_summary(recs)
    print("\nper series (torque, " + ("in sample" if a.in_sample else "out of sample: left out of the fit") + "):")
    for k, v in s["series"].items():
        fit = fits[k]
        print(f"  {k:<32} {v['within']}/{v['n']} within 5 %, median |error| {100 * v['median_abs']:.1f} %;  "
              f"{fit['how']} ({fit['evaluations']} evaluations{', budget spent' if fit.get('stopped') == 'budget' else ''}): "
              + " ".join(f"{n}={x:.4g}" for n, x in fit["parameters"].items()))
    spent = sum(f.get("stopped") == "budget" for f in fits.values())
    if spent:
        print(f"  {spent} of {len(fits)} refits stopped on their budget of {a.max_evals} evaluations, not on their "
              "tolerance: their values, and these errors, depend on the path each fit took (raise --max-evals)")
    if s["n"]:
        print(f"\n{'in-sample (same budget)' if a.in_sample else 'cross-validated'} median |error|: {100 * s['median_abs']:.1f} % over {s['n']} measured 10 bar torques "
              f"({s['within']} within 5 %); {100 * s['median_abs_gt_points']:.1f} % over the {s['n_gt']} with a "
              "GT-POWER value (issue 10 target: <= 10 %)")
    for r in recs:
        if r["quantity"] != "torque":
            sim = "failed" if r["sim"] is None else f"{r['sim']:.4g}"
            print(f"  {r['quantity']:<15} {r['series']:<32} {r['rpm']:5d} rpm: measured {r['measured']:.4g}, "
                  f"expsim {sim}")
    return 0


def print_validation(recs: list[dict], mass: list[dict], dry: list[dict], pred, warnings: list[str],
                     powers: list[dict] = ()) -> None:
    """The text report of ``expsim validate``; ``powers``: validation/summary.py's records."""
    from .validation import compare, intervals

    f = compare.fmt_pct
    print(f"{'machine':<11} {'inlet':<8} {'fluid':<8} {'bar':>4} {'rpm':>5}  {'measured':>8} {'expsim':>8} "
          f"{'95 % interval':>17} {'GT-POWER':>8}  {'err expsim':>10} {'err GT':>8}   {'p-V':>6} {'err p-V':>8} "
          f"{'expsim/p-V':>10} {'gauge':>7}")
    for r in recs:
        meas = "withheld" if r["torque_measured_Nm"] is None else f"{r['torque_measured_Nm']:8.4f}"
        sim = "failed" if r["torque_sim_Nm"] is None else f"{r['torque_sim_Nm']:8.4f}"
        gt = "" if r["torque_gt_Nm"] is None else f"{r['torque_gt_Nm']:8.4f}"
        pv = "" if r["torque_pv_Nm"] is None else f"{r['torque_pv_Nm']:6.3f}"
        lo, hi = r["torque_sim_lo_Nm"], r["torque_sim_hi_Nm"]
        ci = "n/a" if lo is None else f"{lo:7.4f}-{hi:7.4f}"
        gauge = "" if r["torque_sim_gauge_Nm"] is None else f"{r['torque_sim_gauge_Nm']:7.4f}"
        print(f"{r['machine']:<11} {r['inlet']:<8} {r['fluid']:<8} {r['p_supply_bar']:4.0f} {r['rpm']:5d}  "
              f"{meas:>8} {sim:>8} {ci:>17} {gt:>8}  {f(r['error_sim']):>10} {f(r['error_gt']):>8}   {pv:>6} "
              f"{f(r['error_pv']):>8} {f(r['error_sim_vs_pv']):>10} {gauge:>7}"
              + ("  (blind prediction)" if r["status"] == "withheld" else ""))
    print("\np-V: the thesis's indicated torque from its own in-cylinder pressure (Eq. 3.1 or 3.2; table in torque.csv source);"
          "\n  err p-V = (p-V - measured)/|measured|: where it is large the two measurements of the same work disagree;"
          "\n  expsim/p-V = (expsim - p-V)/|p-V|;"
          "\n  95 % interval: fitted-parameter covariance and supply-pressure range propagated (validation_data/uncertainty.toml);"
          "\n  gauge: expsim with the supply pressure read as gauge (p + 1.013 bar abs), a sensitivity, not in the interval.")
    cov = intervals.coverage(recs)
    if cov["n"]:
        print(f"\n95 % intervals: {cov['n_inside']}/{cov['n']} measured torques inside "
              f"({100 * cov['share_inside']:.0f} %), median half-width {100 * cov['median_half_width']:.1f} % "
              "of |measured| (issue 10 targets: >= 90 %, <= 10 %)")
    for (m, inlet), info in sorted(pred.cov_info.items()):
        print(f"  {m}/{inlet} parameter sd (from {info['m']} fit points): " + ", ".join(
            f"{n} {v:.4g} +- {sd:.2g}" for n, v, sd in zip(info["names"], info["values"], info["sd"])))
    print("\nper series (errors (model - measured)/|measured|; GT-POWER only where it has a value):")
    tot = {"n": 0, "sim": 0, "gt_n": 0, "gt": 0, "sim_on_gt": 0}
    for s in compare.series_summary(recs):
        print(f"  {s['machine']:<11} {s['inlet']:<8} {s['fluid']:<8} {s['p_supply_bar']:4.0f} bar: "
              f"expsim {s['sim_within']}/{s['n']} within 5 %, MAE {f(s['sim_mae'], False)};  "
              f"GT-POWER {s['gt_within']}/{s['n_gt']}, MAE {f(s['gt_mae'], False)};  "
              f"expsim on GT's points {s['sim_within_on_gt_points']}/{s['n_gt']}, MAE {f(s['sim_mae_on_gt_points'], False)}")
        if s["p_supply_bar"] == 10:
            tot["n"] += s["n"]
            tot["sim"] += s["sim_within"]
            tot["gt_n"] += s["n_gt"]
            tot["gt"] += s["gt_within"]
            tot["sim_on_gt"] += s["sim_within_on_gt_points"]
    print(f"  10 bar points with a GT-POWER value: expsim {tot['sim_on_gt']}/{tot['gt_n']} within 5 %, "
          f"GT-POWER {tot['gt']}/{tot['gt_n']}; all measured 10 bar points: expsim {tot['sim']}/{tot['n']}")
    print("\nsteam mass flow (measured by condenser weighing):")
    for m in mass:
        sim = "failed" if m["sim"] is None else f"{1e3 * m['sim']:.3f} g/s"
        ci = "" if m["sim_lo"] is None else f" [{1e3 * m['sim_lo']:.3f}-{1e3 * m['sim_hi']:.3f}]"
        print(f"  {m['machine']:<11} {m['inlet']:<8} {m['rpm']:5d} rpm: measured {1e3 * m['measured']:.3f}"
              f" g/s, expsim {sim}{ci} ({f(m['error_sim'])})")
    print("\nexhaust dryness fraction (SQA; the exhaust line carrying the rig's weighed flow; 'model flow': the "
          "reading with the model's own flow through it):")
    for d in dry:
        xs = "n/a" if d["x_sim"] is None else f"{d['x_sim']:.4f}"
        ci = "" if d["sim_lo"] is None else f" [{d['sim_lo']:.4f}-{d['sim_hi']:.4f}]"
        es = "" if d["error_abs"] is None else f" ({d['error_abs']:+.4f})"
        mf = "" if d["sim_model_flow"] is None else f"; model flow {d['sim_model_flow']:.4f}"
        print(f"  {d['machine']:<11} {d['inlet']:<8} {d['rpm']:5d} rpm: measured {d['x_measured']:.4f}, "
              f"expsim {xs}{ci}{es}{mf}")
    for what, quantity, recs_q in (("steam mass flows", "mass_flow", mass), ("exhaust dryness", "exhaust_quality", dry)):
        c = intervals.coverage(recs_q, quantity)
        if c["n"]:
            print(f"95 % intervals: {c['n_inside']}/{c['n']} measured {what} inside, median half-width "
                  f"{100 * c['median_half_width']:.1f} % of the measured"
                  + (" (log-normal)" if quantity in intervals.LOG_QUANTITIES else ""))
    if powers:
        print("\nmaximum powers at speeds the torque tables do not cover (Table 3-10, App. Table 16; torque = P/omega; "
              "not fitted, not gated; validation/summary.py):")
    for s in powers:
        sim = "failed" if s["sim"] is None else f"{s['sim']:.4f} N m ({s['power_sim_W']:.1f} W)"
        print(f"  {s['machine']:<11} {s['inlet']:<8} {s['fluid']:<8} {s['p_supply_bar']:4.0f} bar {s['rpm']:5.0f} rpm: "
              f"measured {s['measured']:.4f} N m ({s['power_measured_W']:.2f} W), expsim {sim} ({f(s['error_sim'])})")
    g = gate_counts()
    print(f"\ngated (tests/test_validation.py): {g['torque']} torque points (+-5 %), {g['mass_flow']} steam mass "
          f"flows (+-15 %), {g['exhaust_quality']} exhaust dryness (+-0.02); known misses (strict xfail, "
          f"validation_data/known_misses.csv): {g['known_torque']} torque, {g['known_mass_flow']} mass flow, "
          f"{g['known_exhaust_quality']} dryness")
    for w in warnings:
        print(w)


def cmd_calibrate(a: argparse.Namespace) -> int:
    from .machine import load_machine
    from .progress import Progress
    from .validation.calibrate import bound_warnings, calibrate

    if a.max_evals is not None and a.max_evals < 1:
        raise InputError("max-evals", a.max_evals, "an integer >= 1")
    if a.joint:
        for flag, v in (("geometry", a.geometry), ("inlet", a.inlet)):
            if v is not None:  # the joint plan says which pairs it fits: a pair named here would be ignored
                raise InputError(flag, v, "no machine or inlet with --joint (validation_data/joint_fit.toml names "
                                 "its pairs)")
        if a.targets is not None:  # the plan's own targets are the ones it fits on
            raise InputError("targets", a.targets, "no --targets with --joint (validation_data/joint_fit.toml "
                             "`targets` says what the joint fit compares)")
        return cmd_calibrate_joint(a)
    a.targets = a.targets or "table"
    if a.geometry is None:
        raise InputError("geometry", "missing", "uniflow, counterflow or wankel (or --joint)")
    a.max_evals = a.max_evals or 60
    frac = bound_fraction()  # read before the fit, not after it wrote the machine file
    with Progress(a.max_evals, "calibrate", quiet=a.quiet) as bar:  # one step per objective evaluation
        rep = calibrate(a.geometry, a.inlet, jobs=a.jobs, scheduler=a.scheduler, max_evals=a.max_evals,
                        progress=lambda n, cost, params: bar.update(
                            f"cost {cost:.4f} " + " ".join(f"{k}={v:.4g}" for k, v in params.items())),
                        write=not a.dry_run, targets=a.targets)
    print(f"{rep['machine']} / {rep['inlet']}: fitted on {', '.join(rep['series'])}; cost {rep['cost']:.4g} "
          f"after {rep['evaluations']} evaluations" + (" (budget spent: not converged)" if rep["stopped"] == "budget" else ""))
    for k, v in rep["parameters"].items():
        print(f"  {k} = {v:.6g}")
    for w in bound_warnings(load_machine(rep["machine"]), rep["inlet"], rep["parameters"], frac):
        print(w)
    for p in rep["points"]:
        e = "failed" if p["error"] is None else f"{100 * p['error']:+.1f} %"
        print(f"  {p['kind']:<9} {p['fluid']:<8} {p['p_supply_bar']:g} bar {p['rpm']:>5} rpm: {e}")
    if not a.dry_run:
        print("written to the machine file as [calibrated." + rep["inlet"] + "]")
    return 0


def cmd_calibrate_joint(a: argparse.Namespace) -> int:
    """``expsim calibrate --joint``: validation/joint.py."""
    from .progress import Progress
    from .validation.joint import calibrate_joint, joint_bound_warnings, load_plan

    plan = load_plan()
    frac = bound_fraction()  # its settings file read before the fit's minutes, not after its files were written
    n = a.max_evals or 120
    with Progress(n, "calibrate --joint", quiet=a.quiet) as bar:
        rep = calibrate_joint(plan, jobs=a.jobs, scheduler=a.scheduler, max_evals=n, write=not a.dry_run,
                              progress=lambda i, cost, params: bar.update(f"cost {cost:.4f}"))
    print(f"joint fit of {', '.join(rep['members'])}: cost {rep['cost']:.4g} after {rep['evaluations']} evaluations "
          f"(targets {rep['targets']})" + (", budget spent: not converged" if rep["stopped"] == "budget" else ""))
    for k, v in rep["parameters"].items():
        print(f"  {k} = {v:.6g}")
    for w in joint_bound_warnings(plan, rep["parameters"], frac):
        print(w)
    for p in rep["points"]:
        e = "failed" if p["error"] is None else f"{100 * p['error']:+.1f} %"
        print(f"  {p['kind']:<15} {p['machine']:<11} {p['inlet']:<8} {p['fluid']:<8} {p['p_supply_bar']:g} bar "
              f"{p['rpm']:>5} rpm: {e}")
    if not a.dry_run:
        print("written: [calibrated] of the valve files and [calibrated.<inlet>] of the member machines")
    return 0
