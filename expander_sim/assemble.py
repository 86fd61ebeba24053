"""Build one case for the solver: the machine sampled at the operating point, its reservoirs, leak paths,
wall model rows and starting state, as one typed :class:`Case`.

The API (:mod:`expander_sim.api`) calls :func:`assemble`, then the solver, then :mod:`expander_sim.result`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable

import numpy as np

from .errors import InputError
from .fluids import get_fluid
from .fluids.fluid import Fluid
from .fluids.transport import has_condensation
from .fluids.supply import (SupplyState, check_pressure, exhaust_pressure, isentropic_exhaust_enthalpy,
                             supply_state)
from .geometry.info import MachineKind
from .losses.friction import FRICTION_PARAMS
from .losses.leakage import LEAKAGE_PARAMS, leakage_paths
from .losses.wall import N_PAR
from .losses.wall_balance import WALL_BALANCE_KEYS
from .losses.wall_params import (HEAT_PARAMS, WALL_PARAMS, check_model, default_model, default_wall_temperature,
                                 pack_machine_wall, rows_at_wall_temperature)
from .machine import FlowPathSample, MachineSpec, OperatingPoint, SampledMachine, load_machine
from .machine.builders import BUILDERS, has_commanded_exhaust
from .machine.builders.counterflow import ExhaustTimedPoint
from .machine.sampled import inlet_timing
from .solver.kernel import MachineArrays
from .solver.steps import event_angles

LOSS_NAMES = ("heat", "condensation", "leakage", "friction")
WALL_MODES = (None, "fixed", "balance")


def unused_inputs(enabled: frozenset[str], heat_model: object = None, T_wall: object = None, T_ambient: object = None,
                  wall_solved: bool = True, names: dict[str, str] | None = None) -> list[str]:
    """Why inputs that were given change nothing, one line each (none: all are read): a wall heat model with no
    wall heat transfer, a wall temperature with neither wall heat nor friction, a room temperature where the wall
    is not solved from its heat balance (``wall_solved``). ``names``: how the messages name the inputs (the
    command line's flags; default the API's keywords)."""
    names = {"heat_model": "heat_model", "T_wall": "T_wall", "T_ambient": "T_ambient", "losses": "losses",
             **(names or {})}
    shown = ",".join(sorted(enabled)) or "none"
    out = []
    if heat_model is not None and not enabled & {"heat", "condensation"}:
        out.append(f"{names['heat_model']} {heat_model} has no effect with {names['losses']} {shown} (no wall heat "
                   "transfer)")
    if T_wall is not None and not enabled & {"heat", "condensation", "friction"}:
        out.append(f"{names['T_wall']} {T_wall} has no effect with {names['losses']} {shown} (no wall heat transfer, "
                   "no friction)")
    if T_ambient is not None and not wall_solved:
        out.append(f"{names['T_ambient']} {T_ambient} has no effect: the wall temperature is not solved from its heat "
                   "balance here (imposed by T_wall or wall='fixed', no wall heat, or no [wall_balance] in the "
                   "machine file)")
    return out


def parse_losses(losses: str | Iterable[str]) -> frozenset[str]:
    """``all``, ``none`` or a comma list of loss names -> the set of enabled losses.

    The rule for empty items: an empty item (``"heat,,"``, ``",,"``, ``""``, ``["heat", ""]``) is an
    InputError naming ``losses``, the value typed and what is allowed, wherever it stands: it is a typo
    (a name left out), and ``none`` is how no losses are spelled. A Python list may be empty (no losses).
    """
    allowed = "all, none or a comma list of " + ", ".join(LOSS_NAMES)
    if isinstance(losses, str):
        text = losses.strip().lower()
        if text == "all":
            return frozenset(LOSS_NAMES)
        items = [t.strip() for t in text.split(",")]
    elif isinstance(losses, (list, tuple, set, frozenset)) and all(isinstance(x, str) for x in losses):
        items = [x.strip().lower() for x in losses]
    else:
        raise InputError("losses", losses, allowed)
    if "" in items:
        raise InputError("losses", losses, allowed + " without empty items (none for no losses)")
    if items == ["none"]:
        items = []
    for it in items:
        if it not in LOSS_NAMES:
            raise InputError("losses", it, allowed)
    return frozenset(items)


@dataclass
class Case:
    """Everything the solver and the report need for one operating point (SI units)."""

    fluid: Fluid
    spec: MachineSpec
    op: OperatingPoint
    sm: SampledMachine
    supply: SupplyState
    h_s_out: float                   # isentropic exhaust enthalpy from the supply state [J/kg]
    mach: MachineArrays
    supply_paths: list[int]
    exhaust_paths: list[int]
    labels: list[str]
    y0: np.ndarray
    enabled: frozenset[str]
    leak_names: list[str] = field(default_factory=list)
    T_wall: float | None = None
    heat_model: str | None = None
    friction_params: dict = field(default_factory=dict)
    wall_solved: bool = False        # T_wall is the first guess of the wall heat balance (losses/wall_balance.py)
    heat_values: dict = field(default_factory=dict)
    wall_note: str | None = None     # why the wall is at its default temperature, neither solved nor imposed

    @property
    def dh_s(self) -> float:
        return self.supply.h - self.h_s_out


def _kernel_array(a) -> np.ndarray:
    """``a`` as the kernels are compiled for it: C-contiguous, float, writeable. A read-only array (a sampled
    grid shared through a memo) is another Numba type, and would compile every kernel again for it."""
    return np.require(a, dtype=float, requirements=("C", "W"))


def build_arrays(sm: SampledMachine, omega: float, reservoirs: dict[str, dict], heat_model: np.ndarray,
                 heat_par: np.ndarray) -> tuple[MachineArrays, list[int], list[int], list[str]]:
    """Turn a sampled machine into kernel arrays; paths oriented supply -> chamber -> exhaust."""
    n = sm.n_ch
    names = list(reservoirs)
    node = {name: n + i for i, name in enumerate(names)}
    pa, pb, rows, supply, exhaust, labels = [], [], [], [], [], []
    for j, path in enumerate(sm.paths):
        a = path.a if isinstance(path.a, (int, np.integer)) else node[path.a]
        b = path.b if isinstance(path.b, (int, np.integer)) else node[path.b]
        if b == node.get("supply") or a == node.get("exhaust"):
            a, b = b, a
        pa.append(int(a))
        pb.append(int(b))
        rows.append(np.asarray(path.CA, dtype=float))
        labels.append(path.name)
        if a == node.get("supply"):
            supply.append(j)
        if b == node.get("exhaust"):
            exhaust.append(j)
    CA = np.ascontiguousarray(np.array(rows).reshape(len(rows), -1))
    mach = MachineArrays(
        cycle=float(sm.cycle_rad), omega=float(omega),
        V=_kernel_array(sm.V), dV=_kernel_array(sm.dV), A_wall=_kernel_array(sm.A_wall),
        path_a=np.array(pa, dtype=np.int64), path_b=np.array(pb, dtype=np.int64),
        CA=CA, events=event_angles(CA, float(sm.cycle_rad)),
        res_p=np.array([reservoirs[r]["p"] for r in names]),
        res_h=np.array([reservoirs[r]["h"] for r in names]),
        res_s=np.array([reservoirs[r]["s"] for r in names]),
        heat_model=np.ascontiguousarray(heat_model, dtype=np.int64),
        heat_par=np.ascontiguousarray(heat_par, dtype=float),
    )
    return mach, supply, exhaust, labels


def _with_leak_paths(sm: SampledMachine, values: dict[str, float]) -> tuple[SampledMachine, list[str]]:
    """The sampled machine with the seal and seat leaks of :mod:`expander_sim.losses.leakage` added as
    constant-area paths (a new SampledMachine: the sampled one is not changed)."""
    lp = {k: values[k] for k in LEAKAGE_PARAMS if k in values}
    lp["inlet"] = sm.inlet
    extra = [FlowPathSample(name, a, b, np.full(sm.theta.size, ca)) for name, a, b, ca in leakage_paths(sm.info, lp)]
    return replace(sm, paths=list(sm.paths) + extra), [p.name for p in extra]


def _wall_rows(enabled: frozenset[str], model_name: str, fl: Fluid, sm: SampledMachine, T_w: float,
               values: dict[str, float], A_adiabatic: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    if not enabled & {"heat", "condensation"}:
        return np.zeros(sm.n_ch, dtype=np.int64), np.zeros((sm.n_ch, N_PAR))
    hp = {HEAT_PARAMS[k]: values[k] for k in HEAT_PARAMS if k in values}
    hp["A_adiabatic"] = A_adiabatic
    mult = hp.pop("multiplier", 1.0)
    if "heat" not in enabled:
        mult = 0.0  # condensation alone: no convective term
    return pack_machine_wall(model_name, fl, sm, T_w, multiplier=mult,
                             condensation=None if "condensation" in enabled else False, **hp)


def check_conditions(fluid: str, p_supply: float, T_supply: float | None = None, p_exhaust: float | None = None,
                     superheat: float | None = None) -> tuple[Fluid, float, SupplyState]:
    """The fluid, the exhaust pressure [Pa] and the supply state of an operating point, each checked (an
    InputError naming the flag): what a sweep checks for all its points before it runs any."""
    fl = get_fluid(fluid)
    p_exhaust = exhaust_pressure(fl, p_exhaust)
    check_pressure(fl, p_supply, "p")
    if p_supply <= p_exhaust:
        raise InputError("p", f"{p_supply / 1e5:g}bar", f"above the exhaust pressure {p_exhaust / 1e5:g}bar")
    return fl, p_exhaust, supply_state(fl, p_supply, T_supply, superheat)


@dataclass(frozen=True)
class PointStates:
    """An operating point's fluid states that depend only on its fluid and pressures: the checked conditions
    (:func:`check_conditions`), the exhaust reservoir's state at the supply temperature and the isentropic exhaust
    enthalpy."""

    fluid: Fluid
    p_exhaust: float
    supply: SupplyState
    exhaust_h: float
    exhaust_s: float
    exhaust_rho: float
    exhaust_u: float
    h_s_out: float


#: the point states of the conditions run in this process, by the fluid as named and the numbers: a sweep over speed
#: or a fit's evaluations repeat them (three table inversions, 0.2 ms of a 2 ms case); a fluid whose table was built
#: again (another Fluid object) is looked up afresh
_POINTS: dict[tuple, PointStates] = {}
_POINTS_MAX = 4096


def point_states(fluid: str, p_supply: float, T_supply: float | None = None, p_exhaust: float | None = None,
                 superheat: float | None = None) -> PointStates:
    """:func:`check_conditions` and the states derived from them (:class:`PointStates`), each checked as there."""
    key = (fluid, p_supply, T_supply, p_exhaust, superheat)
    memo = all(v is None or type(v) is float for v in key[1:]) and isinstance(fluid, str)  # noqa: E721
    if memo:
        known = _POINTS.get(key)
        if known is not None and known.fluid is get_fluid(fluid):
            return known
    fl, p_exh, sup = check_conditions(fluid, p_supply, T_supply, p_exhaust, superheat)
    ex = fl.state_pT(p_exh, sup.T)
    ps = PointStates(fl, p_exh, sup, *(float(np.asarray(ex[k])) for k in ("h", "s", "rho", "u")),
                      h_s_out=isentropic_exhaust_enthalpy(fl, sup, p_exh))
    if memo:
        if len(_POINTS) >= _POINTS_MAX:
            _POINTS.clear()
        _POINTS[key] = ps
    return ps


def assemble(geometry: str | MachineSpec = "wankel", fluid: str = "steam", p_supply: float = 10e5,
             rpm: float = 600.0, inlet: str | None = None, T_supply: float | None = None,
             p_exhaust: float | None = None, open_deg: float | None = None, close_deg: float | None = None,
             losses: str | Iterable[str] = "all", T_wall: float | None = None, heat_model: str | None = None,
             params: dict | None = None, calibrated: bool = True, superheat: float | None = None,
             wall: str | None = None, exhaust_open_deg: float | None = None,
             exhaust_close_deg: float | None = None) -> Case:
    """The :class:`Case` of one operating point (arguments as :func:`expander_sim.api.run_case`)."""
    enabled = parse_losses(losses)
    if wall not in WALL_MODES:
        raise InputError("wall", wall, "fixed or balance")
    pts = point_states(fluid, p_supply, T_supply, p_exhaust, superheat)
    fl, p_exhaust, sup = pts.fluid, pts.p_exhaust, pts.supply
    spec = geometry if isinstance(geometry, MachineSpec) else load_machine(geometry)
    if calibrated:
        spec = spec.for_inlet(inlet)
    if params:
        spec = spec.with_params(where_of=lambda k: f"params.{k}", **params)
    op = _operating_point(spec, exhaust_open_deg, exhaust_close_deg, rpm=rpm, p_supply=float(p_supply),
                          p_exhaust=float(p_exhaust), inlet=inlet, open_deg=open_deg, close_deg=close_deg,
                          fluid_name=fl.name, T_supply=float(sup.T), leakage="leakage" in enabled)
    sm = spec.sample(op)
    if (open_deg is not None or close_deg is not None) and inlet_timing(sm.timing)[0] is None:
        flag, v = ("open", open_deg) if open_deg is not None else ("close", close_deg)
        raise InputError(flag, v, f"only on a commanded inlet valve (solenoid, injector); {spec.name}/{sm.inlet} "
                         "admits through ports or area laws")
    values = {k: p.value for k, p in spec.calibration_parameters().items()}
    leak_names: list[str] = []
    if "leakage" in enabled:
        sm, leak_names = _with_leak_paths(sm, values)
    # "" is a name (refused below), not "the default"
    model_name = heat_model if heat_model is not None else (spec.data.get("losses", {}).get("heat_model")
                                                            or default_model(sm.info.kind))
    heat_on = bool(enabled & {"heat", "condensation"})
    # a model named by the machine file is reported under its key, not as the --heat-model flag; the default one,
    # named by neither, under the flag that would choose another
    from_file = heat_model is None and spec.data.get("losses", {}).get("heat_model") is not None
    model_field = f"{spec.label}: losses.heat_model" if from_file else "heat-model"
    if heat_model is not None and not heat_on:
        check_model(heat_model, sm.info)  # a bad name is refused even where the losses do not use it
    T_w = None
    if heat_on:
        model_name = check_model(model_name, sm.info, model_field)
    if T_wall is not None:
        T_wall = WALL_PARAMS["T_wall"].check("T-wall", T_wall)
    if heat_on or "friction" in enabled:
        # the wall's temperature, and the oil's of the running friction: as imposed, or the default (friction
        # without heat once ran at the motored test's 303 K, far colder than a steam machine runs: an outside
        # probe found a 10 bar uni-flow's friction 2.6 times the one at its default wall)
        T_w = T_wall if T_wall is not None else default_wall_temperature(fl, p_supply, p_exhaust, sup.T)
    try:
        hm, hpar = _wall_rows(enabled, model_name, fl, sm, T_w, values,
                              BUILDERS[spec.type].adiabatic_wall_area(spec, sm.info))
    except InputError as e:
        if e.field != "heat-model":
            raise
        default = " (this machine's default model; without wall heat, --losses leakage,friction, it runs)" \
            if heat_model is None and not from_file else ""
        raise InputError(model_field, e.value, e.allowed + default) from None
    reservoirs = {
        "supply": {"p": p_supply, "h": sup.h, "s": sup.s},
        # the exhaust reservoir's own state matters only for back-flow into the chambers, and is its start state:
        # the API settles it to the mean of what the machine lets out where it draws back more than 2 % of that
        # (exhaust_plenum.py; no measured validation point does)
        "exhaust": {"p": p_exhaust, "h": pts.exhaust_h, "s": pts.exhaust_s},
    }
    mach, supply_paths, exhaust_paths, labels = build_arrays(sm, rpm * 2 * math.pi / 60.0, reservoirs, hm, hpar)
    # start every chamber at the exhaust pressure and supply temperature: emptied, not yet cooled
    rho0, u0 = pts.exhaust_rho, pts.exhaust_u
    V0 = sm.V[:, 0]
    y0 = np.concatenate([rho0 * V0, rho0 * V0 * u0, np.zeros(sm.n_ch)])
    friction = {k: values[k] for k in FRICTION_PARAMS if k in values}
    # the wall temperature is solved from the machine's heat balance unless imposed (--T-wall, or
    # wall="fixed") or the machine file gives no outer surface to lose heat through
    solved = heat_on and "wall_balance" in spec.data and (wall == "balance" or (wall is None and T_wall is None))
    wall_note = None
    rule = "between the exhaust saturation and supply temperatures" if has_condensation(fl) else "the supply's"
    if heat_on and not solved and T_wall is None and wall != "fixed":
        if wall == "balance":  # asked for, and nothing to solve it with: not a silent imposed wall
            raise InputError("wall", wall, f"a machine file with a [wall_balance] section (its outer surface: "
                             f"{', '.join(WALL_BALANCE_KEYS)}); {spec.label} has none: impose the wall with T_wall")
        wall_note = (f"the wall is at the default {T_w:.2f} K ({rule}): {spec.label} has no [wall_balance] to solve "
                     "its heat balance with (--T-wall imposes another)")
    elif "friction" in enabled and not heat_on and T_wall is None and has_friction_model(sm):
        # the running friction reads the oil at the wall's temperature (losses.friction): an outside probe found a
        # friction-only run's brake torque half the one with the wall solved, with nothing said
        wall_note = (f"the friction's oil is at the default wall temperature {T_w:.2f} K ({rule}): without wall heat "
                     "transfer the wall's heat balance is not solved (--T-wall imposes another)")
    return Case(fluid=fl, spec=spec, op=op, sm=sm, supply=sup, h_s_out=pts.h_s_out,
                mach=mach, supply_paths=supply_paths, exhaust_paths=exhaust_paths, labels=labels, y0=y0,
                enabled=enabled, leak_names=leak_names, T_wall=T_w,
                heat_model=model_name if heat_on else None, friction_params=friction, wall_solved=solved,
                heat_values=values, wall_note=wall_note)


def _operating_point(spec: MachineSpec, exhaust_open_deg: float | None, exhaust_close_deg: float | None,
                     **point) -> OperatingPoint:
    """The operating point; with an exhaust timing override an :class:`ExhaustTimedPoint`, which only a
    machine with a commanded exhaust valve (the counter-flow's solenoid) takes."""
    given = {"exhaust-open": exhaust_open_deg, "exhaust-close": exhaust_close_deg}
    if all(v is None for v in given.values()):
        return OperatingPoint(**point)
    if not has_commanded_exhaust(spec.type):
        flag = next(k for k, v in given.items() if v is not None)
        raise InputError(flag, given[flag], f"only on a machine with a commanded exhaust valve (counterflow); "
                         f"{spec.name} ({spec.type}) exhausts through ports or area laws")
    return ExhaustTimedPoint(**point, exhaust_open_deg=exhaust_open_deg, exhaust_close_deg=exhaust_close_deg)


def with_wall(case: Case, T_w: float) -> MachineArrays:
    """The case's kernel arrays with the wall rows at wall temperature T_w [K] (as packed at T_w)."""
    return case.mach._replace(heat_par=rows_at_wall_temperature(case.mach.heat_model, case.mach.heat_par,
                                                                case.fluid, T_w))


def has_friction(case: Case) -> bool:
    return "friction" in case.enabled and has_friction_model(case.sm)


def has_friction_model(sm: SampledMachine) -> bool:
    """Whether the machine's rubbing parts are modelled (a user machine's file describes none)."""
    return sm.info.kind is not MachineKind.USER
