"""Pieces every machine builder uses: timed valves with the machine's calibration, timing tables with
the user's overrides, a valve's crank-angle area row with its hot-seat floor, and the builder base class."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ...errors import InputError
from ...geometry.info import MachineInfo
from ...valves.data import timed_valve_from_params
from ...valves.timed import timed_valve_CA, valve_events
from ...valves.timing import TimingTable
from ..locations import timings_dir
from ..sampled import OperatingPoint
from ..schema import VALVE_TOP

MM, CC, MM2 = 1e-3, 1e-6, 1e-6
D2R = math.pi / 180.0


@lru_cache(maxsize=64)
def _table(name: str, root: str) -> TimingTable:
    return TimingTable.from_csv(timings_dir() / f"{name}.csv")


def timed_valve(spec, vname: str, op=None):
    """The TimedValve ``vname`` (a valve file used by the machine) with the machine's calibration; with
    the operating point ``op`` of a valve that holds the supply (an inlet), its drop-out delay grows above
    the valve's temperature rating (:func:`hot_close_factor`)."""
    if vname not in spec.valves:
        raise InputError(f"{spec.label}: valve_files", vname, "listed in valve_files")
    vd = spec.valves[vname]
    cal = spec.calibration

    def c(v, p):
        key = f"{v}_{p}"
        if key not in cal:
            raise InputError(f"valves/{v}.toml: calibration.{p}", "missing", "a table with value, min, max")
        return cal[key].value

    ref = vd.get("reference_valve")
    if ref:
        A = 0.25 * math.pi * (c(ref, "d_orifice_mm") * MM) ** 2 * c(vname, "flow_ratio")
        Cd = c(ref, "Cd")
    else:
        A = 0.25 * math.pi * (c(vname, "d_orifice_mm") * MM) ** 2
        Cd = c(vname, "Cd")
    if "delay" not in vd:
        raise InputError(f"valves/{vname}.toml: delay", "missing", "a table with dp_bar and t_ms")
    params = {"Cd": Cd, "t_stroke_open_ms": c(vname, "t_stroke_open_ms"),
              "t_stroke_close_ms": c(vname, "t_stroke_close_ms"),
              "k_close_delay": c(vname, "k_close_delay") * (hot_close_factor(spec, vname, op) if op else 1.0)}
    if f"{vname}_tau_coil_ms" in cal:   # optional: coil time constant (valves/timed.py)
        params["tau_coil_ms"] = c(vname, "tau_coil_ms")
    return timed_valve_from_params(vname, params, vd["delay"], vd.get("shape", "cosine"), A)


def resolve_timing(spec, table: str, op: OperatingPoint, period_deg: float, override: bool = True,
                   what: str = "inlet", after_tdc: bool = False,
                   advance_key: str | None = None) -> tuple[float, float, str]:
    """(open_before_tdc_deg, close_after_tdc_deg, source) from the table, with the op's overrides.
    ``after_tdc``: the table's opening column is an angle after TDC, not before it. ``advance_key``: a
    ``geometry`` number of the machine [deg] that moves the tabulated pulse earlier, keeping its length
    (not a typed timing: that is the user's)."""
    o, c, src = _table(table, str(timings_dir())).lookup(op.fluid_name, op.p_supply, op.rpm)
    if after_tdc:
        o = -o
    typed = override and (op.open_deg is not None or op.close_deg is not None)
    shift = spec.params().num("geometry", advance_key) if advance_key and not typed else 0.0
    if shift:
        o, c = o + shift, c - shift
        src += f"; its start moved {shift:g} deg earlier (geometry.{advance_key})"
    if typed:
        parts = []
        if op.open_deg is not None:
            o = float(op.open_deg)
            parts.append(f"open {o:g} deg before TDC")
        if op.close_deg is not None:
            c = float(op.close_deg)
            parts.append(f"close {c:g} deg after TDC")
        src = "user override (" + ", ".join(parts) + "); other edge from " + src
    # name each edge as the user gave it: the flag (--open / --close) or the timing table's column
    names = {e: e if override and getattr(op, f"{e}_deg") is not None else f"timings/{table}.csv: {e}"
             + (f" + geometry.{advance_key}" if shift else "") for e in ("open", "close")}
    for e, v in (("open", o), ("close", c)):
        if not -period_deg < v < period_deg:
            raise InputError(names[e], v, f"within (-{period_deg:g}, {period_deg:g}) crank deg of TDC for the "
                             f"{what} valve")
    if not 0.0 < o + c < period_deg:
        typed = [e for e in ("close", "open") if names[e] == e]
        raise InputError(typed[0] if typed else f"timings/{table}.csv: open + close", c if typed[:1] == ["close"]
                         else o, f"open before TDC + close after TDC within (0, {period_deg:g}) crank deg for the "
                         f"{what} valve; here {o:g} + {c:g} = {o + c:g}")
    return o, c, src


def _events_deg(ev: dict, tdc_rad: float) -> dict:
    out = {"delay_open_ms": ev["delay_open_s"] * 1e3, "delay_close_ms": ev["delay_close_s"] * 1e3,
           "peak_lift": ev["peak_lift"]}
    for k in ("opening_start", "opening_end", "closing_start", "closed"):
        v = ev[k + "_rad"]
        out[k + "_deg_after_tdc"] = None if v is None else math.degrees(v - tdc_rad)
    return out


def _valve_timing(valve, o_deg, c_deg, tdc_rad, period_rad, omega, dp, src) -> tuple[float, float, dict]:
    th_o = tdc_rad - o_deg * D2R
    th_c = tdc_rad + c_deg * D2R
    ev = valve_events(th_o, th_c, period_rad, omega, valve, dp)
    info = {"open_before_tdc_deg": o_deg, "close_after_tdc_deg": c_deg, "source": src,
            "valve": valve.name, "CA_max_m2": valve.CA_max, "dp_Pa": dp, **_events_deg(ev, tdc_rad)}
    return th_o, th_c, info


def valve_fluid_temperature(op) -> float:
    """Temperature [K] of the fluid the inlet valve holds: the supply's. The operating point carries no
    supply temperature, so the project's supply conventions are used (``api.run_case``): steam is dry
    saturated vapour at the supply pressure, gases come from bottles at 303.15 K."""
    T = getattr(op, "T_supply", None)
    if T:
        return float(T)
    if str(op.fluid_name).lower() in ("water", "steam"):
        from ...fluids import get_fluid  # noqa: PLC0415 - cached table; only for steam points

        return float(np.asarray(get_fluid("steam").T_sat(op.p_supply)))
    return 303.15


def hot_close_factor(spec, vname: str, op) -> float:
    """Factor on the drop-out (closing) delay of valve ``vname`` holding fluid hotter than its rating:
    1 + c (T - T_rated)/100 K above it, 1 below (c: calibration ``hot_close_per_100K``, 0 = no effect;
    T: :func:`valve_fluid_temperature`). Why: the thesis's solenoid valves, rated 10 bar at 100 C (3.4),
    ran on 180 C steam, and it blames them for the measured admissions that outlast the command
    ("especially with the higher temperatures for 10 bar steam (180 C)", App. G; the 30 deg command that
    lasted 90 deg, 4.4.2). A plunger and guide tube growing by different amounts drag on the spring's
    return, as the Wankel's apex seals grew and bound in steam (3.6), and a seat softened above its
    rating holds the plunger longer. Nitrogen at 303 K is below the rating: its delay is the cold one."""
    key = f"{vname}_hot_close_per_100K"
    temps = _valve_temperatures(spec, vname, op) if key in spec.calibration else None
    if temps is None:
        return 1.0
    T, T_rated = temps
    return 1.0 + spec.calibration[key].value * max(T - T_rated, 0.0) / 100.0


def _valve_temperatures(spec, vname: str, op) -> tuple[float, float] | None:
    """(the fluid's temperature the valve holds, :func:`valve_fluid_temperature`, its rated temperature)
    [K] of valve ``vname``, or None if its file gives no ``rated_temperature_C``: what both effects of a
    valve run above its rating (the seat leak, the late drop-out) compare."""
    rated = spec.valves.get(vname, {}).get("rated_temperature_C")
    return None if rated is None else (valve_fluid_temperature(op), float(rated) + 273.15)


def hot_seat_leak_CA(spec, vname: str, op) -> tuple[float, dict]:
    """Cd*A [m2] of the seat leak of the closed valve ``vname`` when the fluid is hotter than the
    valve's temperature rating (valves/<vname>.toml ``rated_temperature_C`` and calibration
    ``hot_seat_gap_um``): the soft seat of a valve rated 100 C no longer seals 180 C steam (thesis 3.4).
    Below the rating the seat is tight (the cold seat leak is ``seat_gap_m`` of losses/leakage.py).
    Leak = Cd_seat x gap x pi x d_orifice (the seat circumference of the valve's own orifice)."""
    vd = spec.valves.get(vname, {})
    key = f"{vname}_hot_seat_gap_um"
    temps = _valve_temperatures(spec, vname, op) if key in spec.calibration else None
    if temps is None:
        return 0.0, {}
    if not getattr(op, "leakage", True):
        return 0.0, {"disabled": "leakage switched off"}
    T, T_rated = temps
    gap = spec.calibration[key].value * 1e-6
    ref = vd.get("reference_valve") or vname
    d = spec.calibration[f"{ref}_d_orifice_mm"].value * MM
    Cd_seat = float(vd.get("seat_Cd", VALVE_TOP["seat_Cd"].default))
    hot = T > T_rated
    CA = Cd_seat * gap * math.pi * d if hot else 0.0
    return CA, {"fluid_T_K": T, "rated_temperature_C": float(vd["rated_temperature_C"]), "hot": hot,
                "seat_leak_CA_m2": CA}


def omega_of(op) -> float:
    return op.rpm * 2.0 * math.pi / 60.0


class Builder:
    @staticmethod
    def cycle_deg(spec) -> float:
        raise NotImplementedError

    @classmethod
    def check(cls, spec) -> None:
        for inlet in spec.inlets:
            op = OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet=inlet, fluid_name="Nitrogen")
            cyc_deg = cls.cycle_deg(spec)
            if cyc_deg < 32.0:  # a machine cycle of fewer than 16 points of a 2 deg grid is no machine
                raise InputError(f"{spec.label}: cycle_deg", cyc_deg, ">= 32 deg (a machine cycle in shaft degrees)")
            # on the run's own grid (0.25 deg): a port window a coarser grid steps over is one a run sees (the
            # check runs once per file content, machine/files.check_once)
            spec.sample(op)

    @staticmethod
    def adiabatic_wall_area(spec, info: MachineInfo) -> float:
        """The part [m2] of each chamber's wetted area that exchanges no heat with the wall node (none)."""
        return 0.0



def valve_row(spec, vname, valve, o_deg, c_deg, tdc_rad, period_rad, theta, omega, dp, src, op,
               hot_seat: bool = True):
    """CA row [m2] of a timed valve on ``theta`` and its timing record; with ``hot_seat``, floored by the
    seat leak of the closed valve when the fluid is hotter than its rating (:func:`hot_seat_leak_CA`)."""
    th_o, th_c, tinfo = _valve_timing(valve, o_deg, c_deg, tdc_rad, period_rad, omega, dp, src)
    CA = timed_valve_CA(theta, th_o, th_c, period_rad, omega, valve, dp)
    if hot_seat:
        ca_leak, linfo = hot_seat_leak_CA(spec, vname, op)
        if ca_leak > 0:
            CA = np.maximum(CA, ca_leak)
        if linfo:
            tinfo["hot_seat_leak"] = linfo
    return CA, tinfo

