"""A user machine (``expsim run --geometry my.toml``; see ``geometries/pdsim_piston.toml``)::

    name = "mine"
    type = "user"
    cycle_deg = 360                      # 360, 720, 1080 ... shaft deg per machine cycle
    inlets = ["port"]                    # inlet kinds this machine accepts (first = default)
    [tested_rpm]
    port = [1000, 2000]                  # speeds for `expsim sweep` without --rpm
    [[chambers]]                         # one table per chamber, index 0, 1, ...
    name = "A"
    volume = { type = "cosine", V_dead_cc = 3, V_disp_cc = 20, phase_deg = 0 }
    #   or  { type = "table", theta_deg = [...], V_cc = [...] }   (periodic cubic spline, exact dV)
    wall = { type = "cylinder", bore_mm = 29.4 }                  # or { type = "constant", area_mm2 = ... }
    [[paths]]
    name = "suction"
    a = "supply"                         # a chamber index, "supply" or "exhaust"
    b = 0
    Cd = 1.0                             # multiplies the geometric area (default 1)
    area = { type = "cosine_window", open_deg = 0, close_deg = 45, diameter_mm = 6, k = 8, phase = "absolute" }
    #   or { type = "trapezoid", open_deg, close_deg, ramp_deg, A_max_mm2 }  (50 % points at open/close)
    #   or { type = "constant", A_max_mm2 }   or { type = "table", theta_deg = [...], A_mm2 = [...] }

Every key is declared in the schema (machine/schema.py USER_ITEMS, USER_LAWS) and checked when the file
is loaded (machine/file_check.py): a missing, unknown, mistyped or out-of-range key raises InputError
naming ``<file>: chambers[i].volume.V_dead_cc``. This builder reads the checked numbers through the same
declarations and checks what needs the whole table (increasing angles, positive volumes).
"""
from __future__ import annotations

import copy
import math
import pickle
from dataclasses import replace

import numpy as np

from ...errors import InputError
from ...geometry import ports, user as ug
from ...geometry.info import MachineInfo, MachineKind
from ..sampled import DEFAULT_DEG_PER_POINT, FlowPathSample, SampledMachine
from ..schema import TOP, USER_ITEMS, USER_LAWS, check_number
from .common import CC, D2R, MM, MM2, Builder


# ------------------------------------------------------------------------------------- user-defined
# the shortest port window a user machine may have: four points of the run's grid; a 0.1 deg window fell between
# them and between the solver's steps, and the run saw no flow at all (a relative mass residual of 1e285)
MIN_WINDOW_DEG = 4 * DEFAULT_DEG_PER_POINT
MIN_WINDOW_RAD = math.radians(MIN_WINDOW_DEG)


def _unum(d: dict, key: str, where: str, keys: dict) -> float:
    """Number ``key`` of table ``d`` (checked on load) by its declaration in ``keys``, or its default."""
    if key not in d:
        return float(keys[key].default)
    return check_number(f"{where}.{key}", keys[key], d[key])


def _ulist(d: dict, key: str) -> np.ndarray:
    return np.asarray(d[key], dtype=float)  # a list of finite numbers of its least length (checked on load)


def _user_volume(d, where, theta, cyc):
    t = d["type"]
    keys = USER_LAWS["volume"][t]
    if t == "cosine":
        turns = cyc / (2.0 * math.pi)
        if abs(turns - round(turns)) > 1e-9:  # the law repeats every revolution: the volume would jump at the wrap
            raise InputError(f"{where}.type", "cosine", f"a volume law that repeats over the cycle: the cosine law "
                             f"repeats every 360 deg, and cycle_deg is {cyc / D2R:g} (a whole number of revolutions, "
                             "360, 720, ..., or a volume table over the cycle)")
        Vdead = _unum(d, "V_dead_cc", where, keys) * CC
        Vdisp = _unum(d, "V_disp_cc", where, keys) * CC
        ph = _unum(d, "phase_deg", where, keys) * D2R
        return ug.cosine_volume(theta, Vdead, Vdisp, ph), ug.cosine_dvolume(theta, Vdisp, ph), Vdisp
    th = _ulist(d, "theta_deg") * D2R
    Vt = _ulist(d, "V_cc") * CC
    if th.size != Vt.size or np.any(np.diff(th) <= 0) or th[-1] - th[0] >= cyc or np.any(Vt <= 0):
        raise InputError(f"{where}.theta_deg/V_cc", f"{th.size}/{Vt.size} points",
                         "equal lengths, increasing angles spanning < one cycle, volumes > 0")
    sp = ug.periodic_spline(th, Vt, cyc)
    V = ug.spline_eval(sp, theta, cyc)
    if V.min() <= 0:
        raise InputError(f"{where}.V_cc", "spline undershoots to <= 0", "a smoother volume table")
    return V, ug.spline_eval(sp, theta, cyc, 1), float(Vt.max() - Vt.min())


def _user_area(d, where, theta, cyc):
    """Geometric area [m2] on the grid, and a timing note."""
    t = d["type"]
    keys = USER_LAWS["area"][t]
    if "diameter_mm" in d:  # the peak area: exactly one of diameter_mm, A_max_mm2 (checked on load)
        A_max = 0.25 * math.pi * (_unum(d, "diameter_mm", where, keys) * MM) ** 2
    elif "A_max_mm2" in keys:
        A_max = _unum(d, "A_max_mm2", where, keys) * MM2
    if t in ("cosine_window", "trapezoid"):
        o = _unum(d, "open_deg", where, keys) * D2R
        c = _unum(d, "close_deg", where, keys) * D2R
        note = {"open_deg": o / D2R, "close_deg": c / D2R}
        # a close angle below the open one wraps across the cycle's start (350 -> 60: 70 deg); angles equal modulo
        # the cycle, or a cycle or more apart, name no window (they were read as always open, or shut)
        if not (abs(c - o) < cyc and math.remainder(c - o, cyc) != 0.0):
            raise InputError(f"{where}.close_deg", d["close_deg"],
                             f"an angle less than one cycle ({cyc / D2R:g} deg) from open_deg ({d['open_deg']:g}) and "
                             "not equal to it (below it, the window wraps across the cycle's start); an always open "
                             "path is type = \"constant\"")
        # the open span: between the 50 % points of a trapezoid, the zero-area ends of a cosine window
        span = math.remainder(c - o, cyc) % cyc
        tol = 1.0 - 1e-9  # 11 - 10 deg in radians is a hair under 1 deg
        if span < MIN_WINDOW_RAD * tol or cyc - span < MIN_WINDOW_RAD * tol:  # open, or shut, for a moment
            raise InputError(f"{where}.close_deg", d["close_deg"], f"an angle at least {MIN_WINDOW_DEG:g} deg from "
                             f"open_deg ({d['open_deg']:g}) either way round the cycle: a shorter open (or shut) "
                             f"spell falls between the points of the run's {DEFAULT_DEG_PER_POINT:g} deg grid and "
                             "between the solver's steps")
        if t == "cosine_window":
            k = _unum(d, "k", where, keys)
            return ports.cosine_window(theta, o, c, A_max, k, d.get("phase", keys["phase"].default), period=cyc), note
        r = _unum(d, "ramp_deg", where, keys) * D2R
        if span + r > cyc:  # the closing ramp would run into the next opening: a step in the area
            raise InputError(f"{where}.ramp_deg", d["ramp_deg"], f"<= {(cyc - span) / D2R:.6g} deg (the window's "
                             f"span, {span / D2R:.6g} deg, and its ramp within one cycle)")
        return ports.trapezoid_window(theta, o, c, r, A_max, period=cyc), note
    if t == "constant":
        return np.full(theta.size, A_max), {}
    th = _ulist(d, "theta_deg") * D2R
    At = _ulist(d, "A_mm2") * MM2
    if th.size != At.size or np.any(np.diff(th) <= 0) or np.any(At < 0) or th[-1] - th[0] >= cyc:
        raise InputError(f"{where}.theta_deg/A_mm2", f"{th.size}/{At.size} points",
                         "equal lengths, increasing angles within one cycle, areas >= 0")
    return ug.periodic_linear(theta, th, At, cyc), {}


#: user machines sampled, by all that a sample reads: a user machine's sample does not depend on the operating point
#: (its area laws are in shaft angle), so a sweep's points, a fit's evaluations and a repeated case sample the same
#: one (its port windows, 0.3-0.5 ms of a 2.5 ms PDSim piston case); its arrays are shared read-only, as the
#: Wankel's grids are (SampledMachine)
_SAMPLES: dict[bytes, SampledMachine] = {}
_SAMPLES_MAX = 64


class User(Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        return check_number(f"{spec.label}: cycle_deg", TOP["cycle_deg"], spec.data.get("cycle_deg"))

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        try:
            calibration = sorted((k, p.value) for k, p in spec.calibration.items())
            key = pickle.dumps((spec.label, spec.name, spec.data, calibration, inlet, theta.size, float(cyc)),
                               protocol=5)
        except Exception:  # noqa: BLE001 - data that does not pickle: sampled every time
            key = None
        sm = _SAMPLES.get(key) if key is not None else None
        if sm is None:
            sm = _sample(spec, inlet, theta, cyc)
            for a in (sm.theta, sm.V, sm.dV, sm.A_wall, *(pth.CA for pth in sm.paths)):
                a.setflags(write=False)
            if key is not None:
                if len(_SAMPLES) >= _SAMPLES_MAX:
                    _SAMPLES.clear()
                _SAMPLES[key] = sm
        # its containers each caller's own (the arrays stay shared, read-only)
        return replace(sm, paths=[replace(pth) for pth in sm.paths], timing=copy.deepcopy(sm.timing),
                       chamber_names=list(sm.chamber_names))


def _sample(spec, inlet, theta, cyc) -> SampledMachine:
    chs = spec.data["chambers"]  # at least one, each checked on load (machine/file_check.py)
    n = theta.size
    V = np.empty((len(chs), n))
    dV = np.empty_like(V)
    A = np.empty_like(V)
    disp = 0.0
    names = []
    for i, ch in enumerate(chs):
        where = f"{spec.label}: chambers[{i}]"
        V[i], dV[i], d_i = _user_volume(ch["volume"], f"{where}.volume", theta, cyc)
        disp = max(disp, d_i)
        wall = ch["wall"]
        wkeys = USER_LAWS["wall"][wall["type"]]
        if wall["type"] == "cylinder":
            A[i] = ug.cylinder_wall_area(V[i], _unum(wall, "bore_mm", f"{where}.wall", wkeys) * MM)
        else:
            A[i] = _unum(wall, "area_mm2", f"{where}.wall", wkeys) * MM2
        names.append(str(ch.get("name", f"chamber {i + 1}")))
    paths = []
    timing = {}
    for j, pd in enumerate(spec.data["paths"]):
        where = f"{spec.label}: paths[{j}]"
        Cd = _unum(pd, "Cd", where, USER_ITEMS["paths"])
        Ag, tinfo = _user_area(pd["area"], f"{where}.area", theta, cyc)
        name = str(pd.get("name", f"path{j}"))
        if any(pth.name == name for pth in paths):  # the timing and the traces name a path by it
            raise InputError(f"{where}.name", name, "a name no other path has")
        paths.append(FlowPathSample(name, pd["a"], pd["b"], Cd * Ag))
        if tinfo:
            timing[name] = {**tinfo, "source": f"{spec.label} (user-defined area law)"}
    ends = [(pth.a, pth.b) for pth in paths if float(np.max(pth.CA)) > 0.0]  # of the paths open sometime
    for end in ("supply", "exhaust"):  # a machine the fluid cannot pass through has no cyclic state
        if not any(end in ab for ab in ends):
            raise InputError(f"{spec.label}: paths", f"no open path to the {end}",
                             f"at least one path with a = or b = \"{end}\" and an area > 0 somewhere in the cycle")
    for i in range(len(chs)):  # nor a chamber that nothing reaches (its gas stays at its start state)
        if not any(i in ab for ab in ends):
            raise InputError(f"{spec.label}: chambers[{i}]", names[i], "a chamber with a path of area > 0 "
                             "somewhere in the cycle")
    # and the open paths must join the supply to the exhaust through the chambers: two chambers fed by the
    # supply and emptied into the exhaust by paths that never meet ran 200 cycles to an unbalanced end
    reached, edges = {"supply"}, [set(ab) for ab in ends]
    while True:
        more = {n for e in edges if e & reached for n in e} - reached
        if not more:
            break
        reached |= more
    if "exhaust" not in reached:
        raise InputError(f"{spec.label}: paths", "no route from the supply to the exhaust",
                         "paths (of area > 0 somewhere in the cycle) that join the supply, through chambers, "
                         "to the exhaust")
    extra = spec.data.get("info", {})  # a table (checked on load)
    dims = {key.replace("_mm", "_m"): spec.params().num("info", key) * MM
            for key in ("bore_mm", "stroke_mm") if key in extra}
    info = MachineInfo(kind=MachineKind.USER, n_chambers=len(chs), cycle_rad=cyc, displacement_m3=disp, **dims)
    return SampledMachine(spec.name, inlet, theta, cyc, len(chs), V, dV, A, paths, disp, info, timing, names)

