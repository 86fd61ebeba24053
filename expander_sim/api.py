"""Python API: one operating point (:func:`run_case`) and grids of them (:func:`sweep`). SI units throughout.

Layers below: :mod:`expander_sim.assemble` builds the case, :mod:`expander_sim.solver` finds its cyclic
steady state, :mod:`expander_sim.losses.friction` the friction torque, :mod:`expander_sim.result` the record.
"""
from __future__ import annotations

import hashlib
import inspect
import os
import time
import warnings
from collections.abc import Iterable as _AnyIterable, Mapping
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Iterator

import numpy as np

from .assemble import LOSS_NAMES, Case, assemble, has_friction, parse_losses, unused_inputs, with_wall
from .errors import InputError, SolverError, UnusedInputWarning
from .exhaust_plenum import ExhaustPlenum
from .fluids.transport import latent_heat
from .losses.friction import friction_torque, motored_torque
from .losses.wall_balance import T_AMBIENT_RANGE_K, balance_wall
from .machine import MachineSpec, load_machine
from .parameter import check_range, is_number
from .result import Result, make_result
from .solver.driver import CycleResult, SolverSettings, WarmStart, solve_cycles
from .solver.first_run import start_background_compile

__all__ = ["LOSS_NAMES", "Result", "RunState", "case_digest", "parse_losses", "run_case", "run_case_near",
           "run_case_state", "sweep"]


def run_case(geometry: str = "wankel", fluid: str = "steam", p_supply: float = 10e5, rpm: float = 600.0,
             inlet: str | None = None, T_supply: float | None = None, p_exhaust: float | None = None,
             open_deg: float | None = None, close_deg: float | None = None, losses: str = "all",
             T_wall: float | None = None, heat_model: str | None = None, params: dict | None = None,
             calibrated: bool = True, traces: bool = False, settings: SolverSettings | None = None,
             progress: Callable | None = None, superheat: float | None = None, wall: str | None = None,
             T_ambient: float | None = None, exhaust_open_deg: float | None = None,
             exhaust_close_deg: float | None = None, start: RunState | None = None) -> Result:
    """Simulate one operating point to cyclic steady state and return its :class:`Result`.

    ``geometry`` is a built-in machine name, a TOML path or a loaded MachineSpec; ``p_supply``/``p_exhaust``
    [Pa]; ``T_supply`` [K] (default: saturated vapour, or 303.15 K for gases; ``superheat`` [K] above
    saturation instead); ``rpm`` [1/min]; ``open_deg``/``close_deg`` override the thesis's valve timing
    [crank deg before / after TDC]; ``losses`` ``all``, ``none`` or a list of heat, condensation, leakage,
    friction; ``T_wall`` [K] imposes the wall temperature; without it the wall temperature is solved from
    the machine's wall heat balance with the room at ``T_ambient`` [K] (:mod:`~expander_sim.losses.wall_balance`;
    ``wall="fixed"`` imposes :func:`~expander_sim.losses.wall_params.default_wall_temperature` instead,
    ``wall="balance"`` solves it starting from ``T_wall``; a machine file without ``[wall_balance]`` gets the
    default wall temperature); ``heat_model`` (woschni, annand, adair, wankel; default per machine); ``params`` overrides of the
    machine's calibration parameters (each checked against its physical range). The machine's calibrated
    values for the inlet (``[calibrated.<inlet>]`` of its file) apply unless overridden or ``calibrated``
    is False. ``exhaust_open_deg``/``exhaust_close_deg`` override the commanded exhaust valve's timing
    of a machine that has one (the counter-flow), read as its exhaust table is (``operation.exhaust_timing``:
    the shipped counter-flow's are both angles after TDC, App. Table 18); on any other machine they are an
    InputError.

    ``start`` (:class:`RunState`, from :func:`run_case_state` of a nearby case): the cycles start from its
    converged chamber states (and a wall heat balance from its wall temperature) instead of the cold start;
    the same cyclic steady state within the convergence tolerances, in fewer cycles.
    """
    kw = dict(locals())
    return _run(want_state=False, **kw)[0]


@dataclass(frozen=True)
class RunState:
    """A converged run as the start of nearby cases (:func:`run_case_state`): its end state (``warm``), the
    :func:`case_digest` of its case and its :class:`Result`; its :func:`cycle_digest` and those cycles
    (``solve_digest``, ``cycle``: a case that differs only in what is computed after the cycles, the friction
    at a fixed wall, takes them as they are)."""

    warm: WarmStart
    digest: str
    result: Result
    solve_digest: str = ""
    cycle: CycleResult | None = None


def cycle_digest(case: Case, options: tuple = ()) -> str:
    """A digest of everything ``case``'s cycles depend on: the kernel arrays, the starting state, the scalars
    of the report, and the run's ``options`` (traces, solver settings, room temperature); the friction
    parameters only where the wall is solved (their heat enters its balance; at a fixed wall friction is
    computed after the cycles)."""
    h = hashlib.sha256()
    for a in (*case.mach, case.y0):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    sm = case.sm
    scalars = (case.spec.name, case.fluid.name, case.op, case.supply, case.h_s_out, case.dh_s,
               case.supply_paths, case.exhaust_paths, case.labels, sorted(case.enabled), case.leak_names,
               case.T_wall, case.heat_model, sorted(case.friction_params.items()) if case.wall_solved else None,
               case.wall_solved, sm.info, sm.timing, sm.inlet, sm.displacement_m3, sm.n_ch, options)
    if case.wall_solved:  # the wall rows are packed again at each wall temperature tried
        scalars += (sorted(case.heat_values.items()), case.spec.data.get("wall_balance"))
    h.update(repr(scalars).encode())
    return h.hexdigest()


def case_digest(case: Case, options: tuple = (), cycles: str | None = None) -> str:
    """A digest of everything ``case``'s solve and its :class:`Result` depend on: its :func:`cycle_digest`
    (``cycles``, if already computed) and the friction parameters. The run is deterministic, so two cases with
    the same digest give the same Result bit for bit (a finite-difference step of a parameter the case does
    not use: the condensation coefficient of a nitrogen run)."""
    cycles = cycle_digest(case, options) if cycles is None else cycles
    return hashlib.sha256(f"{cycles}{sorted(case.friction_params.items())!r}".encode()).hexdigest()


def run_case_state(start: RunState | None = None, traces: bool = False, settings: SolverSettings | None = None,
                   progress: Callable | None = None, T_ambient: float | None = None,
                   **case_kw) -> tuple[Result, RunState]:
    """:func:`run_case` (same keywords) and its :class:`RunState`, to start nearby cases from. A case the
    same as ``start``'s (:func:`case_digest`) is that run: its Result, not solved again."""
    unknown = sorted(set(case_kw) - _CASE_KEYS)
    if unknown:  # a typo named as the keyword it is, not as an internal function's TypeError
        raise InputError("keyword", unknown[0], "a run_case keyword: " + ", ".join(sorted(_CASE_KEYS)))
    return _run(start, traces, settings, progress, T_ambient, True, **case_kw)


def _run(start: RunState | None, traces: bool, settings: SolverSettings | None, progress: Callable | None,
         T_ambient: float | None, want_state: bool, **case_kw) -> tuple[Result, RunState | None]:
    """:func:`run_case_state`; without ``want_state`` (:func:`run_case`, which drops the state) its digests,
    a hash of the kernel arrays (0.1-0.6 ms a case), are only computed to compare with a ``start``'s."""
    t0 = time.perf_counter()
    if settings is not None and not isinstance(settings, SolverSettings):
        raise InputError("settings", type(settings).__name__, "a SolverSettings")
    if T_ambient is not None:  # the room the wall balance loses heat to
        T_ambient = check_range("T_ambient", T_ambient, T_AMBIENT_RANGE_K[0], T_AMBIENT_RANGE_K[1], unit="K")
    params = case_kw.get("params")
    if params is not None and not (isinstance(params, dict) and all(isinstance(k, str) for k in params)):
        raise InputError("params", params, "a dict of calibration parameter names to values")
    if not isinstance(case_kw.get("calibrated", True), bool):
        raise InputError("calibrated", case_kw["calibrated"], "True or False")
    if not isinstance(traces, (bool, np.bool_)):  # "no" is truthy: a silent guess
        raise InputError("traces", traces, "True or False")
    traces = bool(traces)
    if progress is not None and not callable(progress):
        raise InputError("progress", progress, "a function progress(cycle, figures), or None")
    if start is not None and not isinstance(start, RunState):
        raise InputError("start", type(start).__name__, "a RunState, from run_case_state of a nearby case")
    for k, flag in _NUMBERS.items():  # a numpy scalar as a float: float32 arithmetic would reach the arrays
        v = case_kw.get(k)
        if isinstance(v, (str, bool)):  # "300" or True taken for a number would be a silent guess
            raise InputError(flag, v, "a number in SI units (Pa, K, rpm, deg; the command line takes 10bar, 180C)")
        if is_number(v):
            case_kw[k] = float(v)
        elif v is not None and not isinstance(v, np.ndarray):  # a Decimal or an int beyond a float's range
            raise InputError(flag, v, "a finite number in SI units (Pa, K, rpm, deg)")
    start_background_compile()  # a first run after install: the cycle kernels compile meanwhile
    case = assemble(**case_kw)
    for line in unused_inputs(case.enabled, case_kw.get("heat_model"), case_kw.get("T_wall"), T_ambient,
                              case.wall_solved):
        warnings.warn(line, UnusedInputWarning, stacklevel=3)
    options = (traces, settings or SolverSettings(), T_ambient)
    solve_digest = digest = ""
    if want_state or start is not None:
        solve_digest = cycle_digest(case, options)
        digest = case_digest(case, options, solve_digest)
    if start is not None and digest == start.digest:
        return start.result, start
    sup, n = case.supply, case.sm.n_ch
    if start is not None and ((start.result.geometry, start.result.fluid) != (case.spec.name, case.fluid.name)
                              or start.warm.chambers.shape != case.y0.shape):
        # its chamber states mean nothing here (another machine's chambers, another fluid's energies)
        raise InputError("start", f"a run of {start.result.geometry} on {start.result.fluid}",
                         f"a run of this case's machine and fluid ({case.spec.name} on {case.fluid.name})")

    plenum = ExhaustPlenum(case)

    def solve_at(T_w: float | None, warm: CycleResult | None = None,
                 wall_step: Callable | None = None) -> CycleResult:
        """Cyclic steady state at wall temperature T_w [K], started from ``warm``'s end state (or ``start``);
        with ``wall_step`` (losses.wall_balance.CycleWallBalance) the wall temperature it gives after a cycle
        applies from the next cycle on."""
        mach = case.mach if T_w == case.T_wall else with_wall(case, T_w)
        now = [mach]  # the arrays the cycles run on: a new wall keeps the plenum's state, and the other way round

        def on_cycle(cycle) -> tuple:
            closed, new = True, None
            if wall_step is not None:
                T_next, closed = wall_step(cycle)
                if T_next is not None:
                    new = with_wall(case, T_next)._replace(res_h=now[0].res_h, res_s=now[0].res_s)
            moved = plenum.update(cycle, new if new is not None else now[0])
            new = moved if moved is not None else new
            if new is not None:
                now[0] = new
            return new, closed
        if warm is not None and warm.y_end is not None:
            y0, method = warm.y_end[:3 * n], warm.method
        elif start is not None:  # no end state of this case yet: the nearby case's
            y0, method = start.warm.chambers, start.warm.method
        else:
            y0, method = case.y0, None
        st = settings or SolverSettings()
        if method == "stiff" and st.method == "auto":
            # the same cycle at a nearby wall temperature: it needed the stiff method, so start with it
            # instead of spending the explicit budget again (about 30 % of a uni-flow wall-balance run)
            st = replace(st, method="stiff")
        return solve_cycles(case.fluid.table, mach, y0, case.supply_paths, case.exhaust_paths, case.dh_s,
                            rho_ref=sup.rho, e_ref=max(abs(sup.h), case.dh_s), settings=st, traces=traces,
                            progress=progress, on_cycle=on_cycle)

    def friction_of(res: CycleResult, T_w: float | None) -> float:
        if not has_friction(case):
            return 0.0
        return friction_torque(case.sm.info, case.friction_params, res.p_peak_Pa, case.op.rpm, T_w)

    balance: dict = {}
    T_w = case.T_wall
    if case.wall_solved:
        slope = None
        if start is not None and start.warm.T_wall is not None:
            T_w, slope = start.warm.T_wall, start.warm.wall_slope
        T_w, res, torque_f, balance = balance_wall(solve_at, friction_of, case.spec.data, case.mach.omega, T_w,
                                                   sup.T, T_ambient, latent_heat(case.fluid, T_w), slope)
    else:
        same = start is not None and start.cycle is not None and start.solve_digest == solve_digest
        res = start.cycle if same else solve_at(T_w)  # same cycles: only the friction differs
        torque_f = friction_of(res, T_w)
    motored = motored_torque(case.sm.info, case.friction_params) if has_friction(case) else 0.0
    result = make_result(case, res, torque_f, time.perf_counter() - t0, traces, T_w, balance, motored)
    if not want_state:
        return result, None
    return result, RunState(WarmStart.of(res, T_w if case.wall_solved else None,
                                         balance.get("wall_balance_slope_W_K")), digest, result, solve_digest, res)


def run_case_near(start: RunState | None, **case_kw) -> tuple[Result, RunState]:
    """:func:`run_case_state` from ``start``, the run of a nearby case, for a search that moves a little at a
    time (a fit's evaluations, a timing search); a solve that fails from there is tried again from the cold
    start, so that a start can cost a search time but never a point a cold run would have solved."""
    if start is None:
        return run_case_state(**case_kw)
    try:
        return run_case_state(start=start, **case_kw)
    except SolverError:
        return run_case_state(**case_kw)


def _sweep_point(kw: dict) -> dict | SolverError:
    """One point of :func:`sweep`, run in a worker: a solver failure comes back as a value, so that one
    bad point does not stop the others."""
    try:
        return run_case(**kw).to_dict()
    except SolverError as e:
        return e


def _prepare_pool(kws: list[dict]) -> None:
    """What every worker of a local sweep needs, done once here before the pool forks (the workers start
    with it in memory): on a first run after install each worker would otherwise compile the same kernels
    at the same time. The first point's case (the property kernels, the machine's geometry caches) here;
    the cycle kernels start compiling in the background now and are finished by the executor before it
    forks (:func:`expander_sim.solver.first_run.prepare`), which also loads the property tables of the
    sweep's fluids (``Executor(fluids=...)``)."""
    start_background_compile()
    try:
        assemble(**{k: v for k, v in kws[0].items() if k not in _RUN_ONLY})
    except (InputError, SolverError, TypeError):
        pass  # that point's worker reports it, as without this warm-up


def _with_loaded_machines(kws: list[dict]) -> list[dict]:
    """``kws`` with each machine named by a string loaded once, here, for every point (parsing and checking
    a machine file costs 5-10 ms, and a local pool's points would otherwise each do it again). A name that
    does not load is left as it is: its points report it, as before. Not for a dask cluster, whose workers
    read the data files of their own installation."""
    specs: dict[str, MachineSpec | None] = {}
    out = []
    for kw in kws:
        g = kw.get("geometry")
        if isinstance(g, (str, os.PathLike)):
            key = os.fspath(g)
            if key not in specs:
                try:
                    specs[key] = load_machine(key)
                except Exception:  # noqa: BLE001 - its points raise it again, where they did before
                    specs[key] = None
            if specs[key] is not None:
                kw = {**kw, "geometry": specs[key]}
        out.append(kw)
    return out


#: run_case's number keywords (taken as Python floats) and the flags their errors name, as assemble's do
_NUMBERS = {"p_supply": "p", "rpm": "rpm", "T_supply": "T", "p_exhaust": "p-exhaust", "T_wall": "T-wall",
            "open_deg": "open", "close_deg": "close", "superheat": "superheat", "exhaust_open_deg": "exhaust-open",
            "exhaust_close_deg": "exhaust-close"}

#: the keywords a case of :func:`sweep` may carry: run_case's
_CASE_KEYS = frozenset(inspect.signature(run_case).parameters)

#: run_case keywords that are not assemble's
_RUN_ONLY = ("traces", "settings", "progress", "T_ambient", "start")


def _kind(v: object) -> str:
    """How a message shows a value of the wrong kind: a scalar as itself, a container by its type."""
    return v if v is None or isinstance(v, (str, int, float)) else f"a {type(v).__name__}"


def sweep(cases: Iterable[dict], jobs: int | None = None, scheduler: str | None = None,
          progress: Callable[[int, dict | SolverError], None] | None = None, errors: str = "raise",
          **common) -> Iterator[dict | SolverError]:
    """Run :func:`run_case` for each dict of ``cases`` (merged over ``common``), yielding the results in
    the order of ``cases``.

    ``jobs`` worker processes (``None``: all cores) or a dask ``scheduler`` address run the points (see
    :mod:`expander_sim.executor`); the results are the same bit for bit either way. ``progress(i, result)``
    is called as each point finishes, in completion order (to store or count it at once). A point whose
    solver fails raises its :class:`SolverError` (``errors="raise"``) or yields it in its place
    (``errors="yield"``).
    """
    if errors not in ("raise", "yield"):
        raise InputError("errors", errors, "raise or yield")
    from .executor import Executor

    if progress is not None and not callable(progress):
        raise InputError("progress", progress, "a function progress(i, result), or None")
    if isinstance(cases, (Mapping, str, bytes)) or not isinstance(cases, _AnyIterable):
        raise InputError("cases", _kind(cases), "an iterable of dicts of run_case keywords, one per point")
    kws = []
    for i, c in enumerate(cases):
        if not isinstance(c, Mapping):
            raise InputError(f"cases[{i}]", _kind(c), "a dict of run_case keywords")
        if "progress" in c:  # a point runs in a worker: its callback would be called there, if it pickled
            raise InputError(f"cases[{i}]: progress", c["progress"], "no per-point progress (sweep's own progress= "
                             "is called as each point finishes)")
        kws.append({**common, **c})
    for kw in kws:  # a key run_case does not take is a typo in the data: named before any point runs
        unknown = sorted(set(kw) - _CASE_KEYS)
        if unknown:
            raise InputError("case key", unknown[0], "a run_case keyword: " + ", ".join(sorted(_CASE_KEYS)))
    if scheduler is None and kws:
        kws = _with_loaded_machines(kws)
        _prepare_pool(kws)
    fluids = sorted({str(kw.get("fluid", "steam")) for kw in kws})
    with Executor(jobs=jobs, scheduler=scheduler, fluids=fluids) as ex:
        for r in ex.imap(_sweep_point, kws, on_done=progress):
            if isinstance(r, SolverError) and errors == "raise":
                raise r
            yield r
