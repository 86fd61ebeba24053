"""The uni-flow two-stroke: slider-crank, a timed head inlet valve (solenoid or injector), exhaust ports
in the cylinder wall uncovered by the piston crown."""
from __future__ import annotations

import math

from ...errors import InputError
from ...geometry import ports
from ...geometry.info import MachineKind
from ..sampled import FlowPathSample, SampledMachine
from .common import MM, Builder, omega_of, resolve_timing, timed_valve, valve_row
from .piston import piston, piston_arrays, piston_info


class Uniflow(Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        return 360.0

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        P, g, disp = piston(spec)
        h = P.num("geometry", "exhaust_port_height_mm") * MM
        w = P.num("geometry", "exhaust_port_width_mm") * MM
        if h >= g["stroke"]:
            raise InputError(f"{spec.label}: geometry.exhaust_port_height_mm", h / MM,
                             f"< stroke {g['stroke'] / MM:g} mm")
        if w >= math.pi * g["bore"]:  # the ports are cut in the liner's circumference
            raise InputError(f"{spec.label}: geometry.exhaust_port_width_mm", w / MM,
                             f"< the bore's circumference {math.pi * g['bore'] / MM:.4g} mm (total width of the ports)")
        Cd_ex = P.num("geometry", "Cd_exhaust_port")
        V, dV, A = piston_arrays(g, theta)
        CA_ex = Cd_ex * ports.wall_port_area(theta, g["stroke"], g["rod"], h, w)
        th_po = ports.wall_port_open_angle(g["stroke"], g["rod"], h)
        valve = timed_valve(spec, inlet, op)
        omega = omega_of(op)
        dp = op.p_supply - op.p_exhaust
        table = spec.data.get("timing_tables", {}).get(inlet)
        if not table:
            raise InputError(f"{spec.label}: timing_tables.{inlet}", "missing", "a table name in valves/timings/")
        o, c, src = resolve_timing(spec, table, op, 360.0)
        CA_in, tinfo = valve_row(spec, inlet, valve, o, c, 0.0, 2 * math.pi, theta, omega, dp, src, op)
        info = piston_info(g, disp, MachineKind.UNIFLOW, cyc, exhaust_port_height_m=h, exhaust_port_width_m=w)
        timing = {"inlet": tinfo, "exhaust_ports": {
            "open_deg_after_tdc": math.degrees(th_po), "close_deg_after_tdc": 360 - math.degrees(th_po),
            "source": "geometry: piston crown uncovers the wall ports"}}
        return SampledMachine(spec.name, inlet, theta, cyc, 1, V, dV, A,
                              [FlowPathSample("inlet", "supply", 0, CA_in),
                               FlowPathSample("exhaust", 0, "exhaust", CA_ex)],
                              disp, info, timing, ["cylinder"])
