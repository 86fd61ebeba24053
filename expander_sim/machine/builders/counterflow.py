"""The counter-flow four-stroke: slider-crank with timed inlet and exhaust valves in the head."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import InputError
from ...geometry.info import MachineKind
from ..sampled import FlowPathSample, OperatingPoint, SampledMachine
from .common import Builder, omega_of, resolve_timing, timed_valve, valve_row
from .piston import piston, piston_arrays, piston_info


@dataclass
class ExhaustTimedPoint(OperatingPoint):
    """An operating point that also commands the exhaust valve [crank deg], overriding the machine's
    exhaust timing table. The two angles are read as that table is (``operation.exhaust_timing``):
    ``after_tdc``, both angles after TDC (open 60, close 140: open from 60 to 140 deg after TDC, App.
    Table 18's columns); ``about_exhaust_tdc``, open before / close after the gas-exchange TDC at 360 deg.
    Only machines with a commanded exhaust valve (:attr:`Counterflow.commanded_exhaust`) take it."""

    exhaust_open_deg: float | None = None
    exhaust_close_deg: float | None = None


def exhaust_timing(spec, table: str, op: OperatingPoint, cyc_deg: float, after: bool) -> tuple[float, float, str]:
    """(open before TDC, close after TDC, source) of the exhaust valve [deg]: the table's row, with the
    point's ``exhaust_open_deg``/``exhaust_close_deg`` (an :class:`ExhaustTimedPoint`) in its place.
    A bad override is refused by its flag (``exhaust-open``/``exhaust-close``)."""
    o, c, src = resolve_timing(spec, table, op, cyc_deg, override=False, what="exhaust", after_tdc=after)
    given = {"exhaust-open": getattr(op, "exhaust_open_deg", None),
             "exhaust-close": getattr(op, "exhaust_close_deg", None)}
    if all(v is None for v in given.values()):
        return o, c, src
    for flag, v in given.items():
        if v is not None and not -cyc_deg < v < cyc_deg:
            raise InputError(flag, v, f"within (-{cyc_deg:g}, {cyc_deg:g}) crank deg of TDC for the exhaust valve")
    if given["exhaust-open"] is not None:
        o = -float(given["exhaust-open"]) if after else float(given["exhaust-open"])
    if given["exhaust-close"] is not None:
        c = float(given["exhaust-close"])
    if not 0.0 < o + c < cyc_deg:
        flag = "exhaust-close" if given["exhaust-close"] is not None else "exhaust-open"
        where = (f"opens {-o:g} and closes {c:g} deg after TDC" if after
                 else f"opens {o:g} before and closes {c:g} deg after TDC")
        raise InputError(flag, given[flag], f"an exhaust pulse of (0, {cyc_deg:g}) crank deg; here it {where}")
    typed = ", ".join(f"--{k} {v:g}" for k, v in given.items() if v is not None)
    return o, c, f"user override ({typed}); other edge from {src}"


class Counterflow(Builder):
    """Slider-crank with timed inlet and exhaust valves. ``[operation]`` says how the valves were fired:
    ``cycle_deg`` 360 (a pulse each on every revolution: two-stroke operation of the four-stroke engine)
    or 720 (one admission every other revolution), and ``exhaust_timing`` how to read the exhaust table:
    ``after_tdc`` (both columns are angles after the TDC of the same revolution) or ``about_exhaust_tdc``
    (720 only: open before / close after the gas-exchange TDC at 360 deg)."""

    READINGS = {360.0: ("after_tdc",), 720.0: ("about_exhaust_tdc", "after_tdc")}
    commanded_exhaust = True   # the exhaust is a timed valve: ExhaustTimedPoint may override its timing

    @staticmethod
    def cycle_deg(spec) -> float:
        v = spec.params().num("operation", "cycle_deg")
        if v not in Counterflow.READINGS:
            raise InputError(f"{spec.label}: operation.cycle_deg", v, "360 or 720")
        return v

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        P, g, disp = piston(spec)
        cyc_deg = float(round(math.degrees(cyc)))   # the spec sampled it from cycle_deg (360 or 720)
        reading = P.str_("operation", "exhaust_timing", Counterflow.READINGS[cyc_deg],
                         default=Counterflow.READINGS[cyc_deg][0])
        V, dV, A = piston_arrays(g, theta)
        valve = timed_valve(spec, inlet, op)
        ex_valve = timed_valve(spec, spec.data.get("exhaust_valve", "solenoid"))
        omega = omega_of(op)
        dp_in = op.p_supply - op.p_exhaust
        f_ex = P.num("valves", "exhaust_dp_fraction")
        dp_ex = f_ex * (op.p_supply - op.p_exhaust)
        tt = spec.data.get("timing_tables", {})
        if inlet not in tt or "exhaust" not in tt:
            raise InputError(f"{spec.label}: timing_tables", tt, f"entries for {inlet} and exhaust")
        o, c, src = resolve_timing(spec, tt[inlet], op, cyc_deg)
        CA_in, tin = valve_row(spec, inlet, valve, o, c, 0.0, cyc, theta, omega, dp_in, src, op)
        after = reading == "after_tdc"
        eo, ec, esrc = exhaust_timing(spec, tt["exhaust"], op, cyc_deg, after)
        if after:
            esrc += "; both columns read as angles after TDC (operation.exhaust_timing = after_tdc)"
            tdc_ex = 0.0
        else:
            esrc += "; about the exhaust TDC at 360 deg (operation.exhaust_timing = about_exhaust_tdc)"
            tdc_ex = 2 * math.pi
        CA_ex, tex = valve_row(spec, "exhaust", ex_valve, eo, ec, tdc_ex, cyc, theta, omega, dp_ex,
                                esrc, op, hot_seat=False)
        tex["tdc_deg"] = math.degrees(tdc_ex)
        tex["reading"] = reading   # how exhaust_open_deg / exhaust_close_deg read (ExhaustTimedPoint)
        info = piston_info(g, disp, MachineKind.COUNTERFLOW, cyc, exhaust_timing=reading)
        return SampledMachine(spec.name, inlet, theta, cyc, 1, V, dV, A,
                              [FlowPathSample("inlet", "supply", 0, CA_in),
                               FlowPathSample("exhaust", 0, "exhaust", CA_ex)],
                              disp, info, {"inlet": tin, "exhaust": tex}, ["cylinder"])

