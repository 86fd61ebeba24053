"""The Wankel: three chambers on an epitrochoid, peripheral inlet ports alone or in series with solenoid
valves (and with the supply fitting), side-housing exhaust ports."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ...errors import InputError
from ...geometry import ports, wankel as wk
from ...geometry.info import MachineInfo, MachineKind
from ...valves.combine import series_CA
from ..sampled import FlowPathSample, SampledMachine
from ..schema import SECTIONS
from .common import CC, D2R, MM, MM2, Builder, omega_of, resolve_timing, timed_valve, valve_fluid_temperature, valve_row


# ------------------------------------------------------------------------------------------- Wankel
def wankel_geometry(spec) -> dict:
    P = spec.params()
    e = P.num("geometry", "eccentricity_mm") * MM
    B = P.num("geometry", "rotor_width_mm") * MM
    Vd = P.num("geometry", "displacement_cc") * CC
    R = wk.generating_radius(Vd, e, B)
    if R / e <= 3.2:
        raise InputError(f"{spec.label}: geometry.displacement_cc", Vd / CC,
                         f"a displacement giving K = R/e > 3.2 (got {R / e:.2f})")
    g = {"e": e, "B": B, "R": R, "Vd": Vd,
         "V_extra": P.num("geometry", "V_extra_cc") * CC,
         "psi_in": math.pi / 2 + P.num("geometry", "inlet_port_angle_to_minor_axis_deg") * D2R,
         "port_len": P.num("geometry", "inlet_port_length_mm") * MM,
         "port_w": P.num("geometry", "inlet_port_width_mm") * MM,
         "Cd_in": P.num("geometry", "Cd_inlet_port"),
         "Cd_ex": P.num("geometry", "Cd_exhaust_port"),
         "A_ex": P.num("geometry", "exhaust_port_area_mm2") * MM2,
         "ex_open": P.num("geometry", "exhaust_open_rotor_deg_after_tdc") * D2R,
         "ex_close": P.num("geometry", "exhaust_close_rotor_deg_after_tdc") * D2R,
         "ex_ramp": P.num("geometry", "exhaust_ramp_rotor_deg") * D2R,
         "flank_measured": P.num("geometry", "rotor_flank_measured_mm") * MM}
    if g["port_w"] > B:  # the inlet port is cut in the trochoid housing's running surface, across the rotor's width
        raise InputError(f"{spec.label}: geometry.inlet_port_width_mm", g["port_w"] / MM,
                         f"<= the rotor width {B / MM:g} mm")
    if g["ex_close"] <= g["ex_open"]:
        raise InputError(f"{spec.label}: geometry.exhaust_close_rotor_deg_after_tdc", g["ex_close"] / D2R,
                         f"> exhaust_open_rotor_deg_after_tdc = {g['ex_open'] / D2R:g}")
    return g


@lru_cache(maxsize=16)
def _rotor_grids(e: float, R: float, B: float, V_extra: float, psis: tuple, port_len: float, port_w: float,
                 theta_bytes: bytes):
    """Volume [m3], dV/dtheta [m3/rad] and wall area [m2] of the three chambers, (3, n) each, and the open
    area [m2] of each inlet port to each chamber, on the grid ``theta`` [rad] (given as its bytes, to be a
    key): geometry alone, the same for every operating point and every fitted parameter of a machine, so
    that the runs behind a validation (a parameter step, a pressure end) take it from here (5 ms a run).
    Returned read-only: shared by every caller."""
    theta = np.frombuffer(theta_bytes)
    V = np.stack([wk.chamber_volume(theta, k, e, R, B, V_extra) for k in range(3)])
    dV = np.stack([wk.chamber_dvolume(theta, k, e, R, B) for k in range(3)])
    A = np.stack([wk.chamber_wall_area(theta, k, e, R, B) for k in range(3)])
    ports = tuple(tuple(wk.peripheral_port_area(theta, k, e, R, psi, port_len, port_w) for psi in psis)
                  for k in range(3))
    for a in (V, dV, A, *(x for row in ports for x in row)):
        a.flags.writeable = False
    return V, dV, A, ports


class Wankel(Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        return 1080.0

    @staticmethod
    def adiabatic_wall_area(spec, info: MachineInfo) -> float:
        """The rotor flank's area [m2] where the file's ``losses.rotor_flank`` is "adiabatic", else 0."""
        if (spec.data.get("losses") or {}).get("rotor_flank", SECTIONS["losses"]["rotor_flank"].default) != "adiabatic":
            return 0.0
        return wk.rotor_flank_area(info.eccentricity_m, info.generating_radius_m, info.rotor_width_m)

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        g = wankel_geometry(spec)
        e, R, B = g["e"], g["R"], g["B"]
        omega = omega_of(op)
        n = theta.size
        paths_in, paths_ex = [], []
        psis = [g["psi_in"], g["psi_in"] + math.pi]
        timing: dict = {}
        sol_CA = None
        if inlet == "solenoid":
            valve = timed_valve(spec, "solenoid", op)
            dp = op.p_supply - op.p_exhaust
            table = spec.data.get("timing_tables", {}).get("solenoid")
            if not table:
                raise InputError(f"{spec.label}: timing_tables.solenoid", "missing", "a table name")
            # Table 4-14 gives the pulse's length (dt = 80) but not where it starts (App. D.3): the start is
            # a setting of the rig, one for every speed and fluid
            o, c, src = resolve_timing(spec, table, op, 360.0, advance_key="solenoid_start_before_tdc_deg")
            sol_CA = []
            for j, psi in enumerate(psis):
                tdc = math.pi / 2 if math.sin(psi) > 0 else 1.5 * math.pi  # the TDC this port serves
                ca_v, tinfo = valve_row(spec, "solenoid", valve, o, c, tdc, 2 * math.pi, theta, omega, dp,
                                         src + "; shaft deg about the TDC of the chamber at the port", op)
                tinfo["tdc_shaft_deg"] = math.degrees(tdc)
                tinfo["dt_rotor_deg"] = (o + c) / 3.0
                timing[f"solenoid_{j + 1}"] = tinfo
                sol_CA.append(ca_v)
        elif inlet != "port":
            raise InputError("inlet", inlet, "port or solenoid for the Wankel")
        # supply pipework/fitting feeding each port: a sharp-edged orifice in series with the uncovered
        # port (and with the solenoid valve, between its supply line and the port). The solenoid
        # configuration's line may have its own bore (solenoid_feed_d_mm): fitting the valves changed the
        # pipework at the ports (3.2.1, Figures 3-2 and 3-3), and with the port configuration's bore the
        # solenoid configuration cannot reach the 1.1-1.9 times the port's torque it measured (Tables 3-5, 3-7)
        feed_CA = None
        P = spec.params()
        d_sol = P.num("geometry", "solenoid_feed_d_mm") if inlet == "solenoid" else 0.0
        d_feed = (d_sol if d_sol > 0 else P.num("geometry", "port_feed_d_mm")) * MM
        if d_feed > 0:
            feed_CA = P.num("geometry", "port_feed_Cd") \
                * 0.25 * math.pi * d_feed ** 2
        timing["port_feed"] = {"d_m": d_feed or None, "CA_m2": feed_CA}
        V, dV, A, port_area = _rotor_grids(e, R, B, g["V_extra"], tuple(psis), g["port_len"], g["port_w"],
                                           np.ascontiguousarray(theta, dtype=float).tobytes())
        for k in range(3):
            CA_in = np.zeros(n)
            for j in range(len(psis)):
                CA_port = g["Cd_in"] * port_area[k][j]
                if sol_CA is not None:
                    CA_port = series_CA(CA_port, sol_CA[j])
                if feed_CA is not None:
                    CA_port = series_CA(CA_port, feed_CA)
                CA_in = CA_in + CA_port
            tdc_k = wk.tdc_shaft_angles(k)[0]
            CA_ex = g["Cd_ex"] * ports.trapezoid_window(theta - tdc_k, 3 * g["ex_open"], 3 * g["ex_close"],
                                                        3 * g["ex_ramp"], g["A_ex"], period=3 * math.pi)
            paths_in.append(FlowPathSample(f"inlet_ch{k + 1}", "supply", k, CA_in))
            paths_ex.append(FlowPathSample(f"exhaust_ch{k + 1}", k, "exhaust", CA_ex))
        timing["inlet_ports"] = {
            "exposure_rotor_deg": 120.0, "port_centre_polar_deg": math.degrees(g["psi_in"]),
            "source": "geometry: apexes uncover the peripheral ports (3.2.1: 120 rotor deg between half-open points)"}
        timing["exhaust_ports"] = {
            "open_rotor_deg_after_tdc": math.degrees(g["ex_open"]),
            "close_rotor_deg_after_tdc": math.degrees(g["ex_close"]),
            "source": "side-housing window (3.2.1: 60 rotor deg; opens as the inlet closes, 3.5.2)"}
        flank_arc = wk.flank_arc_length(e, R)
        vmin = wk.v_min(e, R, B)
        f = float
        info = MachineInfo(
            kind=MachineKind.WANKEL, n_chambers=3, cycle_rad=cyc, displacement_m3=g["Vd"],
            compression_ratio=f((g["Vd"] + vmin + g["V_extra"]) / (vmin + g["V_extra"])),
            eccentricity_m=e, generating_radius_m=R, rotor_width_m=B, V_min_m3=f(vmin + g["V_extra"]),
            V_extra_m3=g["V_extra"], flank_arc_m=f(flank_arc), housing_perimeter_m=f(wk.housing_perimeter(e, R)),
            rotor_flank_measured_m=g["flank_measured"] or None,
            # the rotor and its apex seals soak at about the supply temperature (continuous running;
            # leakage model: thermal growth of the apex seals, losses/leakage.py)
            seal_temperature_K=valve_fluid_temperature(op),
            tdc_shaft_deg=tuple(tuple(math.degrees(a) for a in wk.tdc_shaft_angles(k)) for k in range(3)))
        return SampledMachine(spec.name, inlet, theta, cyc, 3, V, dV, A, paths_in + paths_ex, g["Vd"], info,
                              timing, ["chamber 1", "chamber 2", "chamber 3"])

