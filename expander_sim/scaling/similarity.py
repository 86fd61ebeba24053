"""Similarity rules: a machine file's data scaled to another swept volume (pure functions on TOML data).

A machine of swept volume V0 (per chamber) is scaled to V by the linear factor lambda = (V / V0)^(1/3).
Every number of the file is classified by the law it follows (docs/SCALING.md gives each rule, its
physical argument and its source):

* geometric: lengths x lambda, areas x lambda^2, volumes x lambda^3 (bore, stroke, rod, eccentricity,
  rotor width, ports, clearance, a user machine's chamber volumes and path areas);
* absolute, not scaled: seal and seat gaps [m, um] (set by machining and thermal growth, not by size),
  solenoid response and stroke times [ms], angles [deg], discharge coefficients and other ratios,
  heat-model multipliers and the film condensation coefficient (heat transfer comes from the
  correlations evaluated at the new bore and speed, never from a size multiplier);
* sized to the machine: the valve orifice diameter x lambda, i.e. its area with the swept volume per unit
  time at equal mean piston speed (V n ~ lambda^3 / lambda = lambda^2), so that the filling factor is
  preserved; the response times stay absolute, which at the lower speed of a larger machine makes the
  delays smaller in crank degrees;
* friction (``friction=``, :data:`FRICTION_RULES`): the scaled file carries the Chen-Flynn constant
  ``A_Pa`` (losses/friction.py), which the friction model uses instead of ``T_ref_Nm``. ``pnh``
  (default for slider-crank machines): the base machine's fmep times the Patton-Nitschke-Heywood size
  ratio at equal mean piston speed (SAE 890836, as revised in SAE 2003-01-0725:
  :func:`~expander_sim.losses.friction.pnh_size_ratio`): its seal and ring-tension terms fall as
  lambda^-2 and its skirt term as lambda^-1, so the fmep of the 4.3 cc machine (4.4 bar, dominated by
  those terms at an 18 mm bore) falls to ~0.3 bar at 1 l. ``fmep``: the fmep kept at every size
  (the size-independence seen across production engines of 0.3-2 l per cylinder, Heywood 1988 ch. 13),
  the friction torque x lambda^3. The Wankel has no published size law of this kind: ``fmep`` for it;
* wall balance: outer area x lambda^2, outer diameter x lambda, conduction to the mount (k A / L) x lambda,
  emissivity absolute.

A number whose key has no law here is left unchanged and listed in :attr:`Scaled.unchanged`, so that a
user file with a new key is not silently mis-scaled without a trace.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..machine import RPM_RANGE, MachineSpec

# exponent of lambda by key; checked first (exact key names), then by unit suffix
_BY_KEY: dict[str, float] = {
    # seal and seat gaps: machining tolerances and thermal growth, absolute
    "ring_gap_m": 0.0, "apex_gap_m": 0.0, "side_gap_m": 0.0, "seat_gap_m": 0.0,
    # the closed-valve seat circumference goes with the orifice (sized to the machine)
    "seat_diameter_m": 1.0,
    # friction: written as the Chen-Flynn constant A_Pa by _friction_fmep (the size law applied there,
    # so the key itself is not scaled again); T_ref_Nm is then unused, and kept as the base machine's
    # number (its range in losses/friction.py is that of a 4-5 cc machine)
    "T_ref_Nm": 0.0, "A_Pa": 0.0,
    # its hydrodynamic share: a ratio; its reference speed at equal mean piston speed (the test's oil temperature
    # absolute)
    "viscous_fraction": 0.0, "rpm_visc_ref": -1.0, "T_oil_ref_K": 0.0,
    # wall balance
    "outer_area_m2": 2.0, "outer_diameter_m": 1.0, "UA_mount_W_K": 1.0, "emissivity": 0.0,
    # ratios and coefficients
    "heat_multiplier": 0.0, "h_cond": 0.0, "apex_closure_per_100K": 0.0, "side_closure_per_100K": 0.0,
    "k_close_delay": 0.0,
    "hot_close_per_100K": 0.0,
    "flow_ratio": 0.0, "exhaust_dp_fraction": 0.0, "k": 0.0, "Cd": 0.0, "port_feed_Cd": 0.0,
    "cycle_deg": 0.0, "tau_drain_deg": 0.0,
    # a user machine's path ends (chamber indices or reservoir names)
    "a": 0.0, "b": 0.0,
}
_BY_SUFFIX: tuple[tuple[str, float], ...] = (
    ("_mm2", 2.0), ("_m2", 2.0), ("_cc", 3.0), ("_m3", 3.0), ("_mm", 1.0),
    ("_um", 0.0), ("_ms", 0.0), ("_Pa", 0.0), ("_deg", 0.0), ("_after_tdc", 0.0), ("_K", 0.0), ("_C", 0.0),
)
# numbers the rules keep by design (ratios, coefficients): not listed as unknown
_RATIO_PREFIXES = ("Cd", "k_", "B", "C_", "D_")

# sections of a machine file whose numbers describe the machine (others: operation, tables, plans)
SCALED_SECTIONS = ("geometry", "calibration", "calibrated", "wall_balance", "chambers", "paths", "info")
MIN_SEAT_DIAMETER_M, MAX_SEAT_DIAMETER_M = 0.5e-3, 6e-3   # losses/leakage.py LEAKAGE_PARAMS range


def exponent(key: str) -> float | None:
    """Power of lambda that the number ``key`` scales with (0 = absolute), or None if no rule knows it."""
    base = key
    for v in ("solenoid_", "injector_"):     # valve parameters copied into a machine, e.g. solenoid_Cd
        if base.startswith(v):
            base = base[len(v):]
    if base in _BY_KEY:
        return _BY_KEY[base]
    for suf, e in _BY_SUFFIX:
        if base.endswith(suf):
            return e
    if base.startswith(_RATIO_PREFIXES):
        return 0.0
    return None


def scale_factor(V: float, V0: float) -> float:
    """lambda = (V / V0)^(1/3) for swept volumes V, V0 [m3] (per chamber)."""
    for f, v in (("size", V), ("V0", V0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f, v, "a swept volume > 0 m3")
    return (V / V0) ** (1.0 / 3.0)


def piston_speed_rpm(rpm0: float, lam: float) -> float:
    """Speed [rpm] of the machine scaled by ``lam`` at the mean piston (apex) speed of ``rpm0``: every
    length goes with lambda, so c_m ~ stroke x rpm is kept at rpm0 / lambda."""
    return rpm0 / lam


@dataclass
class Scaled:
    """A scaled machine file: its data, lambda, and the numbers the rules left unchanged (unknown keys)."""

    data: dict
    lam: float
    unchanged: list[str] = field(default_factory=list)


def _scale_number(v, f: float):
    if f == 1.0:   # absolute: the number as written (an int chamber index stays an int)
        return v
    return float(v) * f if isinstance(v, (int, float)) and not isinstance(v, bool) else v


def _scale_entry(key: str, v, lam: float, where: str, unchanged: list[str]):
    """One key's value (a number, or a table with value/min/max, or a nested table/list) scaled."""
    if isinstance(v, list):
        return [_scale_entry(key, x, lam, where, unchanged) if isinstance(x, dict) else x for x in v] \
            if any(isinstance(x, dict) for x in v) else v
    if isinstance(v, dict) and not ({"value", "min", "max"} & set(v)):
        return _scale_table(v, lam, f"{where}.{key}", unchanged)
    e = exponent(key)
    if e is None:
        if isinstance(v, (int, float, dict)) and not isinstance(v, bool):
            unchanged.append(f"{where}.{key}")
        return v
    f = lam ** e
    if isinstance(v, dict):
        out = dict(v)
        for k in ("value", "min", "max"):
            if k in out:
                out[k] = _scale_number(out[k], f)
        if e and "source" in out:
            out["source"] = f"{out['source']} [scaled x lambda^{e:g}, lambda = {lam:.4g}]"
        return out
    return _scale_number(v, f)


def _scale_table(d: dict, lam: float, where: str, unchanged: list[str]) -> dict:
    return {k: _scale_entry(k, v, lam, where, unchanged) for k, v in d.items()}


def _valve_copies(spec: MachineSpec) -> dict:
    """Calibration entries of the machine's valve files that scale (orifice diameters) and that the
    machine file does not already copy: they are copied in so the scaled file carries the scaled size."""
    out = {}
    cal = spec.data.get("calibration") or {}
    for vname, vd in spec.valves.items():
        for pname, d in (vd.get("calibration") or {}).items():
            key = f"{vname}_{pname}"
            if key not in cal and exponent(pname):
                out[key] = {**d, "source": f"copy of valves/{vname}.toml calibration.{pname}"}
    return out


def _seat_diameter(lam: float) -> dict:
    """The cold seat-leak diameter of losses/leakage.py (2 mm default) x lambda, held in its range."""
    from ..losses.leakage import LEAKAGE_PARAMS

    d0 = LEAKAGE_PARAMS["seat_diameter_m"].value
    v = min(max(d0 * lam, MIN_SEAT_DIAMETER_M), MAX_SEAT_DIAMETER_M)
    return {"value": v, "min": MIN_SEAT_DIAMETER_M, "max": MAX_SEAT_DIAMETER_M,
            "source": f"losses/leakage.py default {d0 * 1e3:g} mm x lambda = {lam:.4g}, held in its "
                      f"{MIN_SEAT_DIAMETER_M * 1e3:g}-{MAX_SEAT_DIAMETER_M * 1e3:g} mm range"}


FRICTION_RULES = ("pnh", "fmep")
#: None: pnh where it applies (a slider-crank machine with a bore and a stroke), fmep otherwise (friction_rule_for)
DEFAULT_FRICTION_RULE = None

PNH_REF_RPM = 400.0   # reference speed of the size ratio when the file lists no tested speeds


def friction_rule_for(spec: MachineSpec, rule: str | None, info=None) -> str:
    """The friction rule a scaling of ``spec`` runs: ``rule``, or with None the default for the machine; ``pnh``
    where its terms do not apply is refused (an outside probe: on the Wankel it ran fmep, and the file said pnh).
    ``info``: the machine's MachineInfo, if already sampled."""
    info = _nominal_sample(spec).info if info is None else info
    pnh_ok = info.bore_m is not None and info.stroke_m is not None
    if rule is None:
        return "pnh" if pnh_ok else "fmep"
    if rule not in FRICTION_RULES:
        raise InputError("friction-rule", rule, " or ".join(FRICTION_RULES))
    if rule == "pnh" and not pnh_ok:
        raise InputError("friction-rule", rule, f"fmep for {spec.name} ({spec.type}): the Patton-Nitschke-Heywood "
                         "terms need a bore and a stroke (slider-crank machines)")
    return rule


def _reference_rpm(spec: MachineSpec) -> float:
    """The base machine's middle tested speed (``[tested_rpm]`` of its default inlet) [rpm]: the speed
    at which the size ratio of the friction is taken (each size at its equal-mean-piston-speed rpm)."""
    speeds = (spec.data.get("tested_rpm") or {}).get(spec.default_inlet())
    if not speeds:
        return PNH_REF_RPM
    s = sorted(float(x) for x in speeds)
    return s[len(s) // 2]


def _friction_fmep(spec: MachineSpec, lam: float = 1.0, rule: str | None = DEFAULT_FRICTION_RULE) -> dict | None:
    """The Chen-Flynn constant A [Pa] of the machine scaled by ``lam``, as a calibration entry: the base
    machine's A (its own ``A_Pa``, or fmep from its ``T_ref_Nm`` less the peak-pressure term at the
    friction test's pressure) kept (``fmep``) or times the Patton-Nitschke-Heywood size ratio (``pnh``,
    slider-crank machines; the Wankel falls back to ``fmep``). None for machines without a friction
    model (user machines)."""
    from ..losses.friction import FRICTION_PARAMS, KINDS, fmep_coefficients, pnh_size_ratio

    info = _nominal_sample(spec).info
    rule = friction_rule_for(spec, rule, info)
    if info.kind not in KINDS:
        return None
    params = {k: p.value for k, p in spec.calibration.items() if k in FRICTION_PARAMS}
    A0 = fmep_coefficients(info, params)["A_Pa"]
    base = f"fmep constant of the base machine {spec.name} ({A0 / 1e5:.4g} bar"
    base += ", its A_Pa)" if "A_Pa" in spec.calibration else ", from its T_ref_Nm)"
    if rule == "pnh" and info.bore_m is not None and info.stroke_m is not None:
        n_ref = _reference_rpm(spec)
        ratio = pnh_size_ratio(info.bore_m, info.stroke_m, n_ref, lam)
        source = (f"{base} x {ratio:.4g}, the Patton-Nitschke-Heywood size ratio (SAE 890836; SAE 2003-01-0725) "
                  f"at equal mean piston speed, lambda = {lam:.4g}, base speed {n_ref:g} rpm (docs/SCALING.md)")
    else:
        ratio = 1.0
        why = "" if rule == "fmep" else " (no size law for this machine kind: fmep kept)"
        source = f"{base}: fmep at equal mean piston speed kept at every size{why} (docs/SCALING.md)"
    lo, hi = FRICTION_PARAMS["A_Pa"].min, FRICTION_PARAMS["A_Pa"].max
    return {"value": min(max(A0 * ratio, lo), hi), "min": lo, "max": hi, "source": source}


def scale_data(spec: MachineSpec, lam: float, name: str | None = None,
               friction: str | None = DEFAULT_FRICTION_RULE) -> Scaled:
    """The machine file data of ``spec`` scaled by the linear factor ``lam`` (module docstring), its
    friction by the rule ``friction`` (``pnh`` or ``fmep``, :data:`FRICTION_RULES`).
    The result loads as an ordinary machine (:func:`write_machine`, :func:`scaled_spec`)."""
    if not (isinstance(lam, (int, float)) and math.isfinite(lam) and lam > 0):
        raise InputError("scale factor", lam, "a number > 0")
    data = copy.deepcopy(spec.data)
    cal = data.setdefault("calibration", {})
    for k, v in _valve_copies(spec).items():
        cal[k] = v
    # the valves' jointly fitted values (valves/<valve>.toml [calibrated]) apply to every machine carrying the
    # valve unscaled: copied into each inlet's block (which overrides them) so the scaled file carries them scaled
    vc = spec.valve_calibrated_values()
    if vc:
        blocks = data.setdefault("calibrated", {})
        for inlet in spec.inlets:
            blocks[inlet] = {**vc, **(blocks.get(inlet) or {})}
    if spec.type in ("uniflow", "counterflow") and "seat_diameter_m" not in cal:
        cal["seat_diameter_m"] = _seat_diameter(1.0)
    friction = friction_rule_for(spec, friction)  # what the file records is what it ran
    fmep = _friction_fmep(spec, lam, friction)
    if fmep is not None:
        cal["A_Pa"] = fmep
    unchanged: list[str] = []
    for sec in SCALED_SECTIONS:
        if sec in data:
            data[sec] = _scale_entry(sec, data[sec], lam, "", unchanged) if isinstance(data[sec], list) \
                else _scale_table(data[sec], lam, sec, unchanged)
    cal = data["calibration"]
    if "seat_diameter_m" in cal:   # clamp after scaling: the leakage model's range is fixed
        c = cal["seat_diameter_m"]
        c["value"] = min(max(c["value"], MIN_SEAT_DIAMETER_M), MAX_SEAT_DIAMETER_M)
        c["min"], c["max"] = MIN_SEAT_DIAMETER_M, MAX_SEAT_DIAMETER_M
    if "viscous_fraction" in cal and "rpm_visc_ref" not in cal:
        # the hydrodynamic share's reference speed at equal mean piston speed (its range the model's own)
        from ..losses.friction import FRICTION_PARAMS

        P = FRICTION_PARAMS["rpm_visc_ref"]
        cal["rpm_visc_ref"] = {"value": piston_speed_rpm(P.value, lam), "min": P.min, "max": P.max,
                               "source": f"base machine {spec.name}'s {P.value:g} rpm ({P.source}) at equal mean "
                                         f"piston speed, lambda = {lam:.4g}"}
    _widen_ranges(data)
    data["name"] = name or f"{spec.name}_x{lam:.4g}"
    data["description"] = f"{spec.data.get('description', spec.name)}; scaled by lambda = {lam:.6g} " \
                          f"(expander_sim/scaling/similarity.py, docs/SCALING.md)"
    data["scaling"] = {"base_machine": str(spec.path), "lambda": lam, "friction_rule": friction,
                       "rules": "docs/SCALING.md", "unchanged_unknown_keys": unchanged}
    if isinstance(data.get("tested_rpm"), dict):   # equal mean piston speed as the nominal speeds
        # those beyond the machines' speed range dropped (a 0.001 cc uni-flow's injector speeds reach 37000 rpm),
        # and an inlet left with none loses its list: they are nominal speeds, not the run's, and a size was
        # refused over an inlet it does not run
        scaled = {k: [piston_speed_rpm(float(x), lam) for x in v] for k, v in data["tested_rpm"].items()}
        kept = {k: [x for x in v if RPM_RANGE[0] <= x <= RPM_RANGE[1]] for k, v in scaled.items()}
        data["tested_rpm"] = {k: v for k, v in kept.items() if v}
        dropped = {k: [x for x in scaled[k] if x not in kept[k]] for k in scaled if len(kept[k]) < len(scaled[k])}
        if dropped:
            data["scaling"]["tested_rpm_outside_range"] = dropped
    return Scaled(data, lam, unchanged)


def _widen_ranges(data: dict) -> None:
    """Calibrated values (``[calibrated.<inlet>]``) scaled with their calibration entry must stay inside
    its scaled [min, max]; float rounding at the bounds is absorbed here (relative 1e-12)."""
    cal = data.get("calibration") or {}
    for block in (data.get("calibrated") or {}).values():
        for k, v in block.items():
            c = cal.get(k)
            if isinstance(c, dict) and isinstance(v, (int, float)):
                block[k] = min(max(float(v), c["min"]), c["max"])


def scaled_spec(spec: MachineSpec, lam: float, name: str | None = None,
                friction: str | None = DEFAULT_FRICTION_RULE) -> MachineSpec:
    """The scaled machine as a loaded MachineSpec (valves and tables resolved from the base file's folder)."""
    sc = scale_data(spec, lam, name, friction)
    return MachineSpec(sc.data, spec.path.with_name(f"{sc.data['name']}.toml"))


def _nominal_sample(spec: MachineSpec):
    from ..machine import OperatingPoint

    op = OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet=spec.default_inlet(), fluid_name="Nitrogen")
    return spec.sample(op, n_grid=int(round(spec.cycle_deg / 2.0)))


def displacement_of(spec: MachineSpec) -> float:
    """Swept volume per chamber [m3] of a machine (its sampled MachineInfo at a nominal point)."""
    return float(_nominal_sample(spec).displacement_m3)
