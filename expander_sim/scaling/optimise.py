"""Valve command angles (the inlet's; on the counter-flow its exhaust valve's too) that maximise brake
power or brake isentropic efficiency at one point.

The optimiser is scipy's bounded Nelder-Mead (``scipy.optimize.minimize(method="Nelder-Mead")``, Gao &
Han 2012 adaptive parameters off): two (or four) variables, an objective that comes from a cyclic steady
state solved to a tolerance (slightly noisy, no useful gradient), ~20-40 evaluations (90-180 for four). It starts from the
thesis's own timing for the point (valves/timings/, what ``run_case`` uses without overrides), so the
result is never worse than that timing: the start is one of the evaluated points and the best evaluated
point is returned.

Limits (the valve's): opening from ``cycle/8`` after to ``cycle/4`` before TDC, closing from ``cycle/8``
before to ``cycle/2`` after TDC, and a commanded pulse (open + close) of at least the valve's opening
stroke time at the speed (``t_stroke_open_ms``; a shorter command never lifts the plunger fully) and at
most half a cycle. Response delays are the valve model's own (valves/timed.py): the commanded angles are
what is optimised, as the rig's operator set them (thesis 3.3.3, Table 3-2).

The search runs at the wall temperature the baseline solved (imposed), the optimum is re-run with the
machine's own wall model (see ``optimise_timing``). The search is sequential (each simplex step needs the
last one's values); the runs after it, the optimum's re-run and the ``flat_deg`` probes, are independent
cold starts and run together on ``jobs`` worker processes or a dask ``scheduler`` (api.sweep), the same
bit for bit whatever runs them.

On the counter-flow the exhaust solenoid is commanded too (thesis App. Table 18): its opening and closing
are optimised together with the inlet's (four variables, ``run_case``'s ``exhaust_open_deg`` /
``exhaust_close_deg``, read as the machine's exhaust table: after TDC for the shipped file). Its window:
opening from TDC to half a cycle after it, closing from cycle/8 after TDC to cycle/16 before the next TDC,
a pulse of at least the valve's opening stroke and at most 3/4 of a cycle (``exhaust_limits``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..errors import InputError, SolverError
from ..machine import MachineSpec, load_machine
from ..machine.sampled import inlet_timing

OBJECTIVES = ("power", "efficiency")
OPTIMISER = "scipy.optimize.minimize(method='Nelder-Mead', bounds)"
MIN_PULSE_FLOOR_DEG = 2.0


def isentropic_power(r) -> float:
    """Isentropic power of the mass admitted, m_in dh_s / t_cycle [W], of a Result (or its dict)."""
    from ..fluids import get_fluid
    from ..fluids.supply import isentropic_exhaust_enthalpy, supply_state

    d = r if isinstance(r, dict) else r.to_dict()
    fl = get_fluid(d["fluid"])
    sup = supply_state(fl, d["p_supply_Pa"], d["T_supply_K"], None)
    dh_s = sup.h - isentropic_exhaust_enthalpy(fl, sup, d["p_exhaust_Pa"])
    return d["mass_flow_kg_s"] * dh_s


def brake_efficiency(r) -> float | None:
    """Brake power over the isentropic power of the mass admitted [-] (None when nothing is admitted)."""
    d = r if isinstance(r, dict) else r.to_dict()
    ps = isentropic_power(d)
    return d["power_brake_W"] / ps if ps > 0 else None


def objective_value(r, objective: str) -> float:
    """The figure maximised: brake power [W] or brake isentropic efficiency [-] of a Result (or its dict).
    With nothing admitted (flow reversed) the efficiency has no value: the search ranks such a run at -1,
    below every run that has one (:func:`reported_value` is what the report shows)."""
    if objective == "power":
        return float(r["power_brake_W"] if isinstance(r, dict) else r.power_brake_W)
    eta = brake_efficiency(r)
    return -1.0 if eta is None else float(eta)


def reported_value(r, objective: str) -> float | None:
    """:func:`objective_value` as reported: None for an efficiency that has no value (nothing admitted)."""
    if objective != "power" and brake_efficiency(r) is None:
        return None
    return objective_value(r, objective)


def exhaust_timing(timing: dict | None) -> tuple[float | None, float | None, str | None]:
    """(open, close, reading) [deg] of a commanded exhaust valve as ``run_case``'s ``exhaust_open_deg`` /
    ``exhaust_close_deg`` read them (the machine's exhaust table reading: ``after_tdc``, both after TDC;
    ``about_exhaust_tdc``, open before / close after the exhaust TDC), or (None, None, None) when the
    exhaust is ports (every machine but the counter-flow)."""
    v = (timing or {}).get("exhaust")
    if not isinstance(v, dict) or "reading" not in v:
        return None, None, None
    o = float(v["open_before_tdc_deg"])
    return (-o if v["reading"] == "after_tdc" else o), float(v["close_after_tdc_deg"]), v["reading"]


@dataclass
class Window:
    """Bounds on one valve's two commanded angles [deg] and on its pulse ``sign * open + close`` [deg]
    (sign +1: open before / close after TDC; -1: both after TDC)."""

    open_lo: float
    open_hi: float
    close_lo: float
    close_hi: float
    pulse_min: float
    pulse_max: float
    sign: float = 1.0

    def pulse(self, o: float, c: float) -> float:
        return self.sign * o + c

    def feasible(self, o: float, c: float) -> bool:
        return (self.open_lo <= o <= self.open_hi and self.close_lo <= c <= self.close_hi
                and self.pulse_min <= self.pulse(o, c) <= self.pulse_max)

    def excess(self, o: float, c: float) -> float:
        """How far [deg] the pulse lies outside its window (0 inside)."""
        d = self.pulse(o, c)
        return max(self.pulse_min - d, d - self.pulse_max, 0.0)




def _min_pulse(spec: MachineSpec, valve: str, rpm: float) -> float:
    """The shortest command [crank deg] that lifts the plunger fully: the valve's opening stroke time."""
    key = f"{valve}_t_stroke_open_ms"
    t_ms = spec.calibration[key].value if key in spec.calibration else 0.0
    return max(MIN_PULSE_FLOOR_DEG, t_ms * 1e-3 * rpm * 6.0)


def valve_limits(spec: MachineSpec, inlet: str, rpm: float) -> Window:
    """The command window of the inlet valve at ``rpm`` (module docstring)."""
    cyc = spec.cycle_deg
    return Window(-cyc / 8, cyc / 4, -cyc / 8, cyc / 2, _min_pulse(spec, inlet, rpm), cyc / 2)


def exhaust_limits(spec: MachineSpec, valve: str, reading: str, rpm: float) -> Window:
    """The command window of a commanded exhaust valve at ``rpm``: opening from TDC to half a cycle after
    it, closing from cycle/8 to cycle/16 before the next TDC, a pulse of at least the valve's opening
    stroke and at most 3/4 of the cycle; expressed in the reading of the machine's exhaust table."""
    cyc = spec.cycle_deg
    o_lo, o_hi, c_lo, c_hi = 0.0, cyc / 2, cyc / 8, cyc * 15 / 16    # both after TDC
    pmin, pmax = _min_pulse(spec, valve, rpm), cyc * 3 / 4
    if reading == "after_tdc":
        return Window(o_lo, o_hi, c_lo, c_hi, pmin, pmax, sign=-1.0)
    # about the exhaust TDC at 360 deg (720-deg cycles): open before it, close after it
    return Window(360.0 - o_hi, 360.0 - o_lo, c_lo - 360.0, c_hi - 360.0, pmin, pmax, sign=1.0)


@dataclass
class Optimum:
    """What ``expsim optimise --json`` prints. ``exhaust_open_deg``/``exhaust_close_deg``: the commanded
    exhaust valve's optimum (counter-flow; in its table's reading ``exhaust_reading``), None elsewhere."""

    geometry: str
    fluid: str
    inlet: str
    p_supply_bar: float
    rpm: float
    objective: str
    objective_value: float | None  # None: an efficiency with nothing admitted (flow reversed)
    open_deg: float
    close_deg: float
    evaluations: int
    converged: bool
    optimiser: str
    torque_indicated_Nm: float
    torque_brake_Nm: float
    power_brake_W: float
    isentropic_efficiency_brake: float | None
    baseline: dict = field(default_factory=dict)
    flatness: list = field(default_factory=list)
    result: dict | None = None
    exhaust_open_deg: float | None = None
    exhaust_close_deg: float | None = None
    exhaust_reading: str | None = None
    variables: list = field(default_factory=list)
    note: str | None = None  # why ``converged`` is false though the search met its tolerances (flatness probes)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["value"] = self.objective_value
        d[self.objective] = self.objective_value
        return d


VARIABLES = ("open_deg", "close_deg", "exhaust_open_deg", "exhaust_close_deg")   # run_case's keywords
# simulations at most, by number of angles: in 4 the counter-flow's searches met xatol after 91-178
DEFAULT_EVALUATIONS = {2: 60, 4: 200}
FLAT_MAX_DEG = 90.0  # the flatness probes: +-this at most around the optimum [crank deg]
# the simplex's tolerance on the objective (relative to the baseline's value), and so by how much a flatness probe must
# beat the optimum for the search to count as stopped short
_FATOL = 1e-3


def optimise_timing(geometry: str | MachineSpec, fluid: str, p_supply: float, rpm: float,
                    objective: str = "power", inlet: str | None = None, max_evaluations: int | None = None,
                    flat_deg: float = 0.0, start: tuple[float, float] | None = None,
                    exhaust: bool = True, exhaust_start: tuple[float | None, float | None] | None = None,
                    jobs: int | None = 1, scheduler: str | None = None, **case) -> Optimum:
    """Command angles maximising ``objective`` (power or efficiency) at one point (module docstring).

    The inlet's two angles, and on a machine with a commanded exhaust valve (the counter-flow) the
    exhaust's two as well unless ``exhaust`` is False, are optimised together.
    ``case``: further :func:`expander_sim.api.run_case` keywords (T_supply, p_exhaust, losses, ...).
    ``max_evaluations``: simulations at most (default :data:`DEFAULT_EVALUATIONS`: 60 for the inlet, 200
    with the exhaust; Nelder-Mead's simplex needs ~45 per variable to meet ``xatol`` in four).
    ``flat_deg`` > 0 adds the objective at +-flat_deg around the optimum in each angle (how flat it is).
    ``start``/``exhaust_start``: the first guess (default: the thesis timing of the point; a None edge
    of ``exhaust_start`` keeps the table's). ``jobs``/``scheduler``: where the runs after the search go
    (module docstring; default one process, here).
    """
    from ..api import run_case_near, run_case_state, sweep
    from ..executor import check_jobs, check_scheduler

    if objective not in OBJECTIVES:
        raise InputError("objective", objective, " or ".join(OBJECTIVES))
    if scheduler is not None and jobs == 1:
        jobs = None   # the default of one process says nothing on a cluster, whose workers are the jobs
    check_jobs(jobs)  # before the search, not after it
    if scheduler is not None:
        check_scheduler(scheduler)
    if not (isinstance(flat_deg, (int, float)) and math.isfinite(flat_deg) and 0.0 <= flat_deg <= FLAT_MAX_DEG):
        raise InputError("flatness", flat_deg, f"a probe step in [0, {FLAT_MAX_DEG:g}] crank deg (0: none)")
    spec = geometry if isinstance(geometry, MachineSpec) else load_machine(geometry)
    base, base_state = run_case_state(geometry=spec, fluid=fluid, p_supply=p_supply, rpm=rpm, inlet=inlet, **case)
    o0, c0 = inlet_timing(base.timing)
    if o0 is None:
        raise InputError("geometry", spec.name, "a machine whose inlet is a commanded valve (solenoid, "
                         f"injector); {spec.name}/{base.inlet} has fixed ports or area laws")
    windows = [valve_limits(spec, base.inlet, rpm)]
    x_base = [o0, c0]
    st = start or (None, None)
    x_start = [o0 if st[0] is None else float(st[0]), c0 if st[1] is None else float(st[1])]
    eo0, ec0, reading = exhaust_timing(base.timing)
    if exhaust and eo0 is not None:
        windows.append(exhaust_limits(spec, base.timing["exhaust"]["valve"], reading, rpm))
        x_base += [eo0, ec0]
        es = exhaust_start or (None, None)
        x_start += [eo0 if es[0] is None else float(es[0]), ec0 if es[1] is None else float(es[1])]
    elif exhaust_start is not None and any(v is not None for v in exhaust_start):
        flag = "exhaust-open" if exhaust_start[0] is not None else "exhaust-close"
        raise InputError(flag, next(v for v in exhaust_start if v is not None),
                         f"only on a machine with a commanded exhaust valve (counterflow); {spec.name} has ports")
    names = VARIABLES[:len(x_base)]
    n_var = len(names)
    if max_evaluations is None:
        max_evaluations = DEFAULT_EVALUATIONS[n_var]
    if not (isinstance(max_evaluations, int) and max_evaluations >= 3):
        raise InputError("max-evaluations", max_evaluations, "an integer >= 3")
    lo = np.array([b for w in windows for b in (w.open_lo, w.close_lo)])
    hi = np.array([b for w in windows for b in (w.open_hi, w.close_hi)])
    if start is not None or exhaust_start is not None:  # a given start inside the search's window, not clipped
        flags = ("open", "close", "exhaust-open", "exhaust-close")
        given = list(start or (None, None)) + list(exhaust_start or (None, None))
        for j, v in enumerate(given[:len(x_start)]):
            if v is not None and not lo[j] <= float(v) <= hi[j]:
                raise InputError(flags[j], v, f"a start in [{lo[j]:g}, {hi[j]:g}] crank deg (the search's window "
                                 f"for {spec.name} at {rpm:g} rpm)")

    def feasible(x) -> bool:
        return all(w.feasible(x[2 * i], x[2 * i + 1]) for i, w in enumerate(windows))

    # The search runs at the baseline's solved wall temperature (imposed: 5-7x faster than solving the
    # wall balance at every evaluation; the wall moves a few K with the timing); the optimum found is
    # then run again with the machine's own wall model and kept only if it beats the thesis timing there.
    search = dict(case)
    if base.wall_balance_solves is not None and case.get("T_wall") is None and case.get("wall") != "fixed":
        search["T_wall"] = base.T_wall_K
    cache: dict[tuple, tuple[float, object]] = {}
    # every run starts from a nearby converged one (the best evaluation's so far, the baseline's before it):
    # a timing a few degrees away settles in fewer cycles than from the cold start, to the same cyclic state
    # within the convergence tolerances; the search is serial, so its starts do not depend on what runs it
    near = {"state": base_state, "value": -math.inf}

    def run_at(x, kw: dict, start=None):
        return run_case_near(start, geometry=spec, fluid=fluid, p_supply=p_supply, rpm=rpm, inlet=base.inlet,
                             **dict(zip(names, (float(v) for v in x))), **kw)

    def evaluate(x) -> tuple[float, object]:
        key = tuple(round(float(v), 3) for v in x)
        if key not in cache:
            if not feasible(key):
                cache[key] = (-math.inf, None)
            else:
                try:
                    r, state = run_at(key, search, near["state"])
                    cache[key] = (objective_value(r, objective), r)
                    if cache[key][0] > near["value"]:
                        near.update(state=state, value=cache[key][0])
                except SolverError:
                    cache[key] = (-math.inf, None)
        return cache[key]

    k0 = tuple(round(float(v), 3) for v in x_base)
    v0 = evaluate(k0)[0]
    scale = max(abs(v0), 1e-3) if math.isfinite(v0) else 1.0

    def f(x: np.ndarray) -> float:
        v, _ = evaluate(x)
        if not math.isfinite(v):   # outside a pulse window: a penalty growing with the distance
            return 10.0 + sum(w.excess(x[2 * i], x[2 * i + 1]) for i, w in enumerate(windows))
        return -v / scale

    x0 = np.clip(np.array(x_start, dtype=float), lo, hi)
    step = 8.0
    simplex = [x0]
    for i, w in enumerate(windows):   # two vertices per valve: each edge moved, the pulse kept near
        for d in ((step, -w.sign * step / 2), (-w.sign * step / 2, step)):
            v = x0.copy()
            v[2 * i:2 * i + 2] += d
            simplex.append(v)
    simplex = np.clip(np.array(simplex), lo, hi)
    # the baseline and its evaluation are two runs of the budget; a start other than the baseline is one more (an
    # outside probe: --max-evaluations 4 with --open/--close ran 5)
    own_start = tuple(round(float(v), 3) for v in x0) != k0
    res = minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                   options={"initial_simplex": simplex, "xatol": 0.5, "fatol": _FATOL,
                            "maxfev": max(max_evaluations - 2 - own_start, 1)})
    best_key = max(cache, key=lambda k: cache[k][0])
    evaluations = sum(1 for v in cache.values() if v[1] is not None) + 1
    base_r = base.to_dict()
    base_v = objective_value(base_r, objective)
    geom = geometry if isinstance(geometry, str) else spec

    def cold_runs(xs: list) -> list[dict | None]:
        """Each angle set run from the cold start with the machine's own wall model (None: it failed)."""
        done = sweep([dict(zip(names, (float(v) for v in x))) for x in xs], jobs=jobs, scheduler=scheduler,
                     errors="yield", geometry=geom, fluid=fluid, p_supply=p_supply, rpm=rpm, inlet=base.inlet,
                     **case) if xs else []
        return [None if isinstance(r, SolverError) else r for r in done]

    best_r = base_r
    if best_key != k0:
        # the optimum run again from the cold start, with the machine's own wall model: the answer reported
        # is the one `expsim run` gives at these angles, bit for bit (the search's runs started nearby)
        r = cold_runs([best_key])[0]
        if r is None:   # the optimum does not solve from the cold start: the thesis timing stands
            best_key = k0
        else:
            best_r = r
            evaluations += 1
    best_v = objective_value(best_r, objective)
    if best_v < base_v:   # never worse than the thesis timing
        best_key, best_r, best_v = k0, base_r, base_v
    probes = [list(best_key) for _ in range(2 * n_var)] if flat_deg > 0 else []
    for j, x in enumerate(probes):
        x[j // 2] += (1.0, -1.0)[j % 2] * flat_deg
    ok = [x for x in probes if feasible(x)]
    got = dict(zip(map(tuple, ok), cold_runs(ok)))
    flat = [{**dict(zip(names, x)), "objective_value": None if got.get(tuple(x)) is None
             else reported_value(got[tuple(x)], objective)} for x in probes]
    # a probe that beats the optimum by more than the search's own tolerance (fatol, relative to the baseline's
    # value) means the simplex stopped short of an optimum (Nelder-Mead can stall on a ridge: McKinnon, SIAM J.
    # Optim. 9 (1998) 148): not converged, and the user is told where to start again
    tol = _FATOL * scale
    beaten = [(objective_value(got[tuple(x)], objective), x) for x in ok if got.get(tuple(x)) is not None]
    beaten = [(v, x) for v, x in beaten if v > best_v + tol]
    note = None
    if beaten:
        v, x = max(beaten, key=lambda b: b[0])
        flags = " ".join(f"--{k[:-4].replace('_', '-')} {x[j]:g}" for j, k in enumerate(names))
        note = (f"a flatness probe beats the optimum by {100.0 * (v - best_v) / max(abs(best_v), 1e-30):.3g} % "
                f"({objective} {v:.5g} against {best_v:.5g}): the search stopped short of an optimum; start it "
                f"again there ({flags})")
    best = dict(zip(names, best_key))
    # an exhaust timing held (not searched) is the case's: reported with the optimum, and named in the baseline's
    # source (an outside probe: null angles, and a baseline called the thesis timing that was not)
    held = {k: case.get(k) for k in ("exhaust_open_deg", "exhaust_close_deg") if k not in names and case.get(k) is not None}
    best.update(held)
    baseline = {**dict(zip(names, x_base)), **held, "objective_value": reported_value(base_r, objective),
                "torque_brake_Nm": base.torque_brake_Nm,
                "source": "thesis timing (valves/timings/)" + (", the exhaust held at " + ", ".join(
                    f"{k.removesuffix('_deg').replace('_', ' ')} {v:g} deg" for k, v in held.items()) if held else "")}
    return Optimum(
        geometry=spec.name, fluid=base.fluid, inlet=base.inlet, p_supply_bar=p_supply / 1e5, rpm=rpm,
        objective=objective, objective_value=reported_value(best_r, objective), open_deg=best["open_deg"],
        close_deg=best["close_deg"],
        evaluations=evaluations, converged=bool(res.success) and bool(best_r["converged"]) and note is None,
        optimiser=OPTIMISER, note=note,
        torque_indicated_Nm=best_r["torque_indicated_Nm"], torque_brake_Nm=best_r["torque_brake_Nm"],
        power_brake_W=best_r["power_brake_W"], isentropic_efficiency_brake=brake_efficiency(best_r),
        baseline=baseline, flatness=flat, result=best_r,
        exhaust_open_deg=best.get("exhaust_open_deg"), exhaust_close_deg=best.get("exhaust_close_deg"),
        exhaust_reading=reading if n_var > 2 else None, variables=list(names))
