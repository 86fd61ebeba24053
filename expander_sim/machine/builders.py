"""Per-type machine builders: turn a MachineSpec's data into sampled arrays at an operating point.

Types: ``uniflow`` (two-stroke slider-crank, head solenoid/injector inlet, piston-uncovered exhaust
ports), ``counterflow`` (four-stroke slider-crank, valves fired every revolution (360 deg) or every other (720
deg), solenoid inlet and exhaust), ``wankel``
(three chambers, peripheral inlet ports alone or in series with solenoids, side exhaust ports), and
``user`` (volume and area laws given in the TOML file).

A user machine (``expsim run --geometry my.toml``; see ``geometries/pdsim_piston.toml``)::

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

Every missing or out-of-range field raises InputError naming ``<file>: <section>.<key>``.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..geometry import ports, slider_crank as sc, user as ug, wankel as wk
from ..valves.combine import series_CA
from ..valves.data import timed_valve_from_params
from ..valves.timed import timed_valve_CA, valve_events
from ..valves.timing import TimingTable
from .spec import FlowPathSample, OperatingPoint, SampledMachine, timings_dir

MM, CC, MM2 = 1e-3, 1e-6, 1e-6
D2R = math.pi / 180.0


@lru_cache(maxsize=64)
def _table(name: str, root: str) -> TimingTable:
    return TimingTable.from_csv(timings_dir() / f"{name}.csv")


def timed_valve(spec, vname: str):
    """The TimedValve ``vname`` (a valve file used by the machine) with the machine's calibration."""
    if vname not in spec.valves:
        raise InputError(f"{spec.label}: valve_files", vname, "listed in valve_files")
    vd = spec.valves[vname]
    cal = spec.calibration

    def c(v, p):
        key = f"{v}_{p}"
        if key not in cal:
            raise InputError(f"valves/{v}.toml: calibration.{p}", "missing", "a table with value, min, max")
        return cal[key]["value"]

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
              "t_stroke_close_ms": c(vname, "t_stroke_close_ms"), "k_close_delay": c(vname, "k_close_delay")}
    if f"{vname}_tau_coil_ms" in cal:   # optional: coil time constant (valves/timed.py)
        params["tau_coil_ms"] = c(vname, "tau_coil_ms")
    return timed_valve_from_params(vname, params, vd["delay"], vd.get("shape", "cosine"), A)


def resolve_timing(spec, table: str, op: OperatingPoint, period_deg: float, override: bool = True,
                   what: str = "inlet", after_tdc: bool = False) -> tuple[float, float, str]:
    """(open_before_tdc_deg, close_after_tdc_deg, source) from the table, with the op's overrides.
    ``after_tdc``: the table's opening column is an angle after TDC, not before it."""
    o, c, src = _table(table, str(timings_dir())).lookup(op.fluid_name, op.p_supply, op.rpm)
    if after_tdc:
        o = -o
    if override and (op.open_deg is not None or op.close_deg is not None):
        parts = []
        if op.open_deg is not None:
            o = float(op.open_deg)
            parts.append(f"open {o:g} deg before TDC")
        if op.close_deg is not None:
            c = float(op.close_deg)
            parts.append(f"close {c:g} deg after TDC")
        src = "user override (" + ", ".join(parts) + "); other edge from " + src
    for f, v in (("open_deg", o), ("close_deg", c)):
        if not -period_deg < v < period_deg:
            raise InputError(f, v, f"within (-{period_deg:g}, {period_deg:g}) crank deg of TDC for the {what} valve")
    if not 0.0 < o + c < period_deg:
        raise InputError("open_deg + close_deg", o + c,
                         f"a {what} pulse of (0, {period_deg:g}) crank deg (open before TDC + close after TDC)")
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


def _valve_fluid_temperature(op) -> float:
    """Temperature [K] of the fluid the inlet valve holds: the supply's. The operating point carries no
    supply temperature, so the project's supply conventions are used (``api.run_case``): steam is dry
    saturated vapour at the supply pressure, gases come from bottles at 303.15 K."""
    T = getattr(op, "T_supply", None)
    if T:
        return float(T)
    if str(op.fluid_name).lower() in ("water", "steam"):
        from ..fluids import get_fluid  # noqa: PLC0415 - cached table; only for steam points

        return float(np.asarray(get_fluid("steam").T_sat(op.p_supply)))
    return 303.15


def hot_seat_leak_CA(spec, vname: str, op) -> tuple[float, dict]:
    """Cd*A [m2] of the seat leak of the closed valve ``vname`` when the fluid is hotter than the
    valve's temperature rating (valves/<vname>.toml ``rated_temperature_C`` and calibration
    ``hot_seat_gap_um``): the soft seat of a valve rated 100 C no longer seals 180 C steam (thesis 3.4).
    Below the rating the seat is tight (the cold seat leak is ``seat_gap_m`` of heat/leakage.py).
    Leak = Cd_seat x gap x pi x d_orifice (the seat circumference of the valve's own orifice)."""
    vd = spec.valves.get(vname, {})
    key = f"{vname}_hot_seat_gap_um"
    rated = vd.get("rated_temperature_C")
    if rated is None or key not in spec.calibration:
        return 0.0, {}
    if not getattr(op, "leakage", True):
        return 0.0, {"disabled": "leakage switched off"}
    T = _valve_fluid_temperature(op)
    gap = spec.calibration[key]["value"] * 1e-6
    ref = vd.get("reference_valve") or vname
    d = spec.calibration[f"{ref}_d_orifice_mm"]["value"] * MM
    Cd_seat = float(vd.get("seat_Cd", 0.6))
    hot = T > float(rated) + 273.15
    CA = Cd_seat * gap * math.pi * d if hot else 0.0
    return CA, {"fluid_T_K": T, "rated_temperature_C": float(rated), "hot": hot, "seat_leak_CA_m2": CA}


def _omega(op) -> float:
    return op.rpm * 2.0 * math.pi / 60.0


class _Builder:
    @staticmethod
    def cycle_deg(spec) -> float:
        raise NotImplementedError

    @classmethod
    def check(cls, spec) -> None:
        for inlet in spec.inlets:
            op = OperatingPoint(rpm=300.0, p_supply=10e5, p_exhaust=1.2e5, inlet=inlet, fluid_name="Nitrogen")
            spec.sample(op, n_grid=int(round(cls.cycle_deg(spec) / 2.0)))


# ------------------------------------------------------------------------------------ slider-crank
def _piston(spec):
    P = spec.params()
    g = {
        "bore": P.num("geometry", "bore_mm", 1, 500, lo_open=True) * MM,
        "stroke": P.num("geometry", "stroke_mm", 1, 500, lo_open=True) * MM,
        "rod": P.num("geometry", "rod_mm", 1, 2000, lo_open=True) * MM,
        "V_clear": P.num("geometry", "clearance_cc", 0, 1e4, lo_open=True) * CC,
    }
    if g["rod"] <= 0.5 * g["stroke"] * 1.05:
        raise InputError(f"{spec.label}: geometry.rod_mm", g["rod"] / MM, f"> 1.05 x crank radius "
                         f"{0.5 * g['stroke'] / MM:g} mm")
    disp = sc.piston_area(g["bore"]) * g["stroke"]
    stated = P.num("geometry", "displacement_cc", 0, 1e4, default=0.0) * CC
    if stated > 0 and abs(disp / stated - 1) > 0.02:
        raise InputError(f"{spec.label}: geometry.bore_mm/stroke_mm", f"{disp / CC:.3f} cc",
                         f"a swept volume within 2 % of displacement_cc = {stated / CC:g} cc")
    return P, g, disp


def _piston_arrays(g, theta):
    V = sc.volume(theta, g["bore"], g["stroke"], g["rod"], g["V_clear"])[None, :]
    dV = sc.dvolume(theta, g["bore"], g["stroke"], g["rod"])[None, :]
    A = sc.wall_area(theta, g["bore"], g["stroke"], g["rod"], g["V_clear"])[None, :]
    return V, dV, A


def _valve_row(spec, vname, valve, o_deg, c_deg, tdc_rad, period_rad, theta, omega, dp, src, op,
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


def _piston_info(g, disp, op, machine):
    return {
        "machine_type": machine, "bore_m": g["bore"], "stroke_m": g["stroke"], "rod_m": g["rod"],
        "crank_radius_m": 0.5 * g["stroke"], "piston_area_m2": sc.piston_area(g["bore"]),
        "clearance_m3": g["V_clear"], "compression_ratio": (disp + g["V_clear"]) / g["V_clear"],
        "mean_piston_speed_m_s": sc.mean_piston_speed(g["stroke"], op.rpm),
        "piston_ring_circumference_m": math.pi * g["bore"],
    }


class Uniflow(_Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        return 360.0

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        P, g, disp = _piston(spec)
        h = P.num("geometry", "exhaust_port_height_mm", 0, 1e3, lo_open=True) * MM
        w = P.num("geometry", "exhaust_port_width_mm", 0, 1e3, lo_open=True) * MM
        if h >= g["stroke"]:
            raise InputError(f"{spec.label}: geometry.exhaust_port_height_mm", h / MM,
                             f"< stroke {g['stroke'] / MM:g} mm")
        Cd_ex = P.num("geometry", "Cd_exhaust_port", 0, 1, lo_open=True)
        V, dV, A = _piston_arrays(g, theta)
        CA_ex = Cd_ex * ports.wall_port_area(theta, g["stroke"], g["rod"], h, w)
        th_po = ports.wall_port_open_angle(g["stroke"], g["rod"], h)
        valve = timed_valve(spec, inlet)
        omega = _omega(op)
        dp = op.p_supply - op.p_exhaust
        table = spec.data.get("timing_tables", {}).get(inlet)
        if not table:
            raise InputError(f"{spec.label}: timing_tables.{inlet}", "missing", "a table name in valves/timings/")
        o, c, src = resolve_timing(spec, table, op, 360.0)
        CA_in, tinfo = _valve_row(spec, inlet, valve, o, c, 0.0, 2 * math.pi, theta, omega, dp, src, op)
        info = _piston_info(g, disp, op, "uniflow")
        info.update({"exhaust_port_height_m": h, "exhaust_port_width_m": w, "exhaust_port_area_max_m2": h * w})
        timing = {"inlet": tinfo, "exhaust_ports": {
            "open_deg_after_tdc": math.degrees(th_po), "close_deg_after_tdc": 360 - math.degrees(th_po),
            "source": "geometry: piston crown uncovers the wall ports"}}
        return SampledMachine(spec.name, inlet, theta, cyc, 1, V, dV, A,
                              [FlowPathSample("inlet", "supply", 0, CA_in),
                               FlowPathSample("exhaust", 0, "exhaust", CA_ex)],
                              disp, info, timing, ["cylinder"])


class Counterflow(_Builder):
    """Slider-crank with timed inlet and exhaust valves. ``[operation]`` says how the valves were fired:
    ``cycle_deg`` 360 (a pulse each on every revolution: two-stroke operation of the four-stroke engine)
    or 720 (one admission every other revolution), and ``exhaust_timing`` how to read the exhaust table:
    ``after_tdc`` (both columns are angles after the TDC of the same revolution) or ``about_exhaust_tdc``
    (720 only: open before / close after the gas-exchange TDC at 360 deg)."""

    READINGS = {360.0: ("after_tdc",), 720.0: ("about_exhaust_tdc", "after_tdc")}

    @staticmethod
    def cycle_deg(spec) -> float:
        v = spec.params().num("operation", "cycle_deg", 360, 720, default=720.0)
        if v not in Counterflow.READINGS:
            raise InputError(f"{spec.label}: operation.cycle_deg", v, "360 or 720")
        return v

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        P, g, disp = _piston(spec)
        cyc_deg = float(round(math.degrees(cyc)))   # the spec sampled it from cycle_deg (360 or 720)
        reading = P.str_("operation", "exhaust_timing", Counterflow.READINGS[cyc_deg],
                         default=Counterflow.READINGS[cyc_deg][0])
        V, dV, A = _piston_arrays(g, theta)
        valve = timed_valve(spec, inlet)
        ex_valve = timed_valve(spec, spec.data.get("exhaust_valve", "solenoid"))
        omega = _omega(op)
        dp_in = op.p_supply - op.p_exhaust
        f_ex = P.num("valves", "exhaust_dp_fraction", 0, 1)
        dp_ex = f_ex * (op.p_supply - op.p_exhaust)
        tt = spec.data.get("timing_tables", {})
        if inlet not in tt or "exhaust" not in tt:
            raise InputError(f"{spec.label}: timing_tables", tt, f"entries for {inlet} and exhaust")
        o, c, src = resolve_timing(spec, tt[inlet], op, cyc_deg)
        CA_in, tin = _valve_row(spec, inlet, valve, o, c, 0.0, cyc, theta, omega, dp_in, src, op)
        after = reading == "after_tdc"
        eo, ec, esrc = resolve_timing(spec, tt["exhaust"], op, cyc_deg, override=False, what="exhaust",
                                      after_tdc=after)
        if after:
            esrc += "; both columns read as angles after TDC (operation.exhaust_timing = after_tdc)"
            tdc_ex = 0.0
        else:
            esrc += "; about the exhaust TDC at 360 deg (operation.exhaust_timing = about_exhaust_tdc)"
            tdc_ex = 2 * math.pi
        CA_ex, tex = _valve_row(spec, "exhaust", ex_valve, eo, ec, tdc_ex, cyc, theta, omega, dp_ex,
                                esrc, op, hot_seat=False)
        tex["tdc_deg"] = math.degrees(tdc_ex)
        info = _piston_info(g, disp, op, "counterflow")
        info["exhaust_timing"] = reading
        return SampledMachine(spec.name, inlet, theta, cyc, 1, V, dV, A,
                              [FlowPathSample("inlet", "supply", 0, CA_in),
                               FlowPathSample("exhaust", 0, "exhaust", CA_ex)],
                              disp, info, {"inlet": tin, "exhaust": tex}, ["cylinder"])


# ------------------------------------------------------------------------------------------- Wankel
def wankel_geometry(spec) -> dict:
    P = spec.params()
    e = P.num("geometry", "eccentricity_mm", 0, 100, lo_open=True) * MM
    B = P.num("geometry", "rotor_width_mm", 0, 500, lo_open=True) * MM
    Vd = P.num("geometry", "displacement_cc", 0, 1e4, lo_open=True) * CC
    R = wk.generating_radius(Vd, e, B)
    if R / e <= 3.2:
        raise InputError(f"{spec.label}: geometry.displacement_cc", Vd / CC,
                         f"a displacement giving K = R/e > 3.2 (got {R / e:.2f})")
    g = {"e": e, "B": B, "R": R, "Vd": Vd,
         "V_extra": P.num("geometry", "V_extra_cc", 0, 100, default=0.0) * CC,
         "psi_in": math.pi / 2 + P.num("geometry", "inlet_port_angle_to_minor_axis_deg", -80, 80) * D2R,
         "port_len": P.num("geometry", "inlet_port_length_mm", 0, 100, lo_open=True) * MM,
         "port_w": P.num("geometry", "inlet_port_width_mm", 0, 500, lo_open=True) * MM,
         "Cd_in": P.num("geometry", "Cd_inlet_port", 0, 1, lo_open=True),
         "Cd_ex": P.num("geometry", "Cd_exhaust_port", 0, 1, lo_open=True),
         "A_ex": P.num("geometry", "exhaust_port_area_mm2", 0, 1e4, lo_open=True) * MM2,
         "ex_open": P.num("geometry", "exhaust_open_rotor_deg_after_tdc", 0, 180) * D2R,
         "ex_close": P.num("geometry", "exhaust_close_rotor_deg_after_tdc", 0, 180) * D2R,
         "ex_ramp": P.num("geometry", "exhaust_ramp_rotor_deg", 0, 60) * D2R,
         "flank_measured": P.num("geometry", "rotor_flank_measured_mm", 0, 500, default=0.0) * MM}
    if g["ex_close"] <= g["ex_open"]:
        raise InputError(f"{spec.label}: geometry.exhaust_close_rotor_deg_after_tdc", g["ex_close"] / D2R,
                         f"> exhaust_open_rotor_deg_after_tdc = {g['ex_open'] / D2R:g}")
    return g


class Wankel(_Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        return 1080.0

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        g = wankel_geometry(spec)
        e, R, B = g["e"], g["R"], g["B"]
        omega = _omega(op)
        n = theta.size
        V = np.empty((3, n))
        dV = np.empty((3, n))
        A = np.empty((3, n))
        paths_in, paths_ex = [], []
        psis = [g["psi_in"], g["psi_in"] + math.pi]
        timing: dict = {}
        sol_CA = None
        if inlet == "solenoid":
            valve = timed_valve(spec, "solenoid")
            dp = op.p_supply - op.p_exhaust
            table = spec.data.get("timing_tables", {}).get("solenoid")
            if not table:
                raise InputError(f"{spec.label}: timing_tables.solenoid", "missing", "a table name")
            o, c, src = resolve_timing(spec, table, op, 360.0)
            sol_CA = []
            for j, psi in enumerate(psis):
                tdc = math.pi / 2 if math.sin(psi) > 0 else 1.5 * math.pi  # the TDC this port serves
                ca_v, tinfo = _valve_row(spec, "solenoid", valve, o, c, tdc, 2 * math.pi, theta, omega, dp,
                                         src + "; shaft deg about the TDC of the chamber at the port", op)
                tinfo["tdc_shaft_deg"] = math.degrees(tdc)
                tinfo["dt_rotor_deg"] = (o + c) / 3.0
                timing[f"solenoid_{j + 1}"] = tinfo
                sol_CA.append(ca_v)
        elif inlet != "port":
            raise InputError("inlet", inlet, "port or solenoid for the Wankel")
        # supply pipework/fitting feeding each port: a sharp-edged orifice in series with the uncovered
        # port (and with the solenoid valve, which sits between the same supply line and the port)
        feed_CA = None
        P = spec.params()
        d_feed = P.num("geometry", "port_feed_d_mm", 0, 100, default=0.0) * MM
        if d_feed > 0:
            feed_CA = P.num("geometry", "port_feed_Cd", 0, 1, lo_open=True, default=0.65) \
                * 0.25 * math.pi * d_feed ** 2
        timing["port_feed"] = {"d_m": d_feed or None, "CA_m2": feed_CA}
        for k in range(3):
            V[k] = wk.chamber_volume(theta, k, e, R, B, g["V_extra"])
            dV[k] = wk.chamber_dvolume(theta, k, e, R, B)
            A[k] = wk.chamber_wall_area(theta, k, e, R, B)
            CA_in = np.zeros(n)
            for j, psi in enumerate(psis):
                CA_port = g["Cd_in"] * wk.peripheral_port_area(theta, k, e, R, psi, g["port_len"], g["port_w"])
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
        info = {
            "machine_type": "wankel", "eccentricity_m": e, "generating_radius_m": R, "rotor_width_m": B,
            "K": R / e, "V_min_m3": vmin + g["V_extra"], "V_min_envelope_m3": vmin, "V_extra_m3": g["V_extra"],
            "compression_ratio": (g["Vd"] + vmin + g["V_extra"]) / (vmin + g["V_extra"]),
            "flank_chord_m": math.sqrt(3) * R, "flank_arc_m": flank_arc,
            "rotor_flank_measured_m": g["flank_measured"] or None,
            "apex_seal_length_m": B, "apex_seal_total_m": 3 * B,
            "side_seal_length_m": 2 * 3 * flank_arc, "housing_perimeter_m": wk.housing_perimeter(e, R),
            "mean_apex_speed_m_s": wk.housing_perimeter(e, R) * op.rpm / 3.0 / 60.0,
            "rotor_rpm": op.rpm / 3.0,
            # the rotor and its apex seals soak at about the supply temperature (continuous running;
            # leakage model: thermal growth of the apex seals, heat/leakage.py)
            "seal_temperature_K": _valve_fluid_temperature(op), "tdc_shaft_deg": [[math.degrees(a) for a in wk.tdc_shaft_angles(k)] for k in range(3)],
        }
        info = {k: (float(v) if isinstance(v, np.floating) else v) for k, v in info.items()}
        return SampledMachine(spec.name, inlet, theta, cyc, 3, V, dV, A, paths_in + paths_ex, g["Vd"], info,
                              timing, ["chamber 1", "chamber 2", "chamber 3"])


# ------------------------------------------------------------------------------------- user-defined
def _unum(d: dict, key: str, where: str, lo=-math.inf, hi=math.inf, default=None, lo_open=False) -> float:
    if key not in d:
        if default is not None:
            return float(default)
        raise InputError(f"{where}.{key}", "missing", f"a number in [{lo:g}, {hi:g}]")
    v = d[key]
    if isinstance(v, dict):
        v = v.get("value")
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or (v <= lo if lo_open else v < lo) or v > hi:
        raise InputError(f"{where}.{key}", v, f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")
    return float(v)


def _ulist(d: dict, key: str, where: str, n_min=2) -> np.ndarray:
    v = d.get(key)
    if not (isinstance(v, list) and len(v) >= n_min and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            and math.isfinite(x) for x in v)):
        raise InputError(f"{where}.{key}", v, f"a list of at least {n_min} numbers")
    return np.asarray(v, dtype=float)


def _user_volume(d, where, theta, cyc):
    t = d.get("type")
    if t == "cosine":
        Vdead = _unum(d, "V_dead_cc", where, 0, 1e6, lo_open=True) * CC
        Vdisp = _unum(d, "V_disp_cc", where, 0, 1e6, lo_open=True) * CC
        ph = _unum(d, "phase_deg", where, -1e4, 1e4, default=0.0) * D2R
        return ug.cosine_volume(theta, Vdead, Vdisp, ph), ug.cosine_dvolume(theta, Vdisp, ph), Vdisp
    if t == "table":
        th = _ulist(d, "theta_deg", where, 4) * D2R
        Vt = _ulist(d, "V_cc", where, 4) * CC
        if th.size != Vt.size or np.any(np.diff(th) <= 0) or th[-1] - th[0] >= cyc or np.any(Vt <= 0):
            raise InputError(f"{where}.theta_deg/V_cc", f"{th.size}/{Vt.size} points",
                             "equal lengths, increasing angles spanning < one cycle, volumes > 0")
        sp = ug.periodic_spline(th, Vt, cyc)
        V = ug.spline_eval(sp, theta, cyc)
        if V.min() <= 0:
            raise InputError(f"{where}.V_cc", "spline undershoots to <= 0", "a smoother volume table")
        return V, ug.spline_eval(sp, theta, cyc, 1), float(Vt.max() - Vt.min())
    raise InputError(f"{where}.type", t, "cosine or table")


def _user_area(d, where, theta, cyc, spec, op):
    """Geometric area [m2] (or an effective area for ``timed``), and a timing note."""
    t = d.get("type")
    if "diameter_mm" in d:
        A_max = 0.25 * math.pi * (_unum(d, "diameter_mm", where, 0, 1e4, lo_open=True) * MM) ** 2
    elif t in ("cosine_window", "trapezoid", "constant"):
        A_max = _unum(d, "A_max_mm2", where, 0, 1e8, lo_open=True) * MM2
    else:
        A_max = None
    if t == "cosine_window":
        ph = d.get("phase", "relative")
        if ph not in ("relative", "absolute"):
            raise InputError(f"{where}.phase", ph, "relative or absolute")
        o = _unum(d, "open_deg", where, -1e4, 1e4) * D2R
        c = _unum(d, "close_deg", where, -1e4, 1e4) * D2R
        k = _unum(d, "k", where, 0, 1e3, lo_open=True)
        return ports.cosine_window(theta, o, c, A_max, k, ph, period=cyc), {"open_deg": o / D2R, "close_deg": c / D2R}
    if t == "trapezoid":
        o = _unum(d, "open_deg", where, -1e4, 1e4) * D2R
        c = _unum(d, "close_deg", where, -1e4, 1e4) * D2R
        r = _unum(d, "ramp_deg", where, 0, 360, lo_open=True) * D2R
        return ports.trapezoid_window(theta, o, c, r, A_max, period=cyc), {"open_deg": o / D2R, "close_deg": c / D2R}
    if t == "constant":
        return np.full(theta.size, A_max), {}
    if t == "table":
        th = _ulist(d, "theta_deg", where) * D2R
        At = _ulist(d, "A_mm2", where) * MM2
        if th.size != At.size or np.any(np.diff(th) <= 0) or np.any(At < 0) or th[-1] - th[0] >= cyc:
            raise InputError(f"{where}.theta_deg/A_mm2", f"{th.size}/{At.size} points",
                             "equal lengths, increasing angles within one cycle, areas >= 0")
        return ug.periodic_linear(theta, th, At, cyc), {}
    raise InputError(f"{where}.type", t, "cosine_window, trapezoid, constant or table")


class User(_Builder):
    @staticmethod
    def cycle_deg(spec) -> float:
        v = spec.data.get("cycle_deg")
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= 7200):
            raise InputError(f"{spec.label}: cycle_deg", v, "a cycle length in (0, 7200] shaft deg (360, 720, 1080)")
        return float(v)

    @staticmethod
    def sample(spec, op, inlet, theta, cyc) -> SampledMachine:
        chs = spec.data.get("chambers")
        if not (isinstance(chs, list) and chs):
            raise InputError(f"{spec.label}: chambers", chs, "at least one [[chambers]] table")
        n = theta.size
        V = np.empty((len(chs), n))
        dV = np.empty_like(V)
        A = np.empty_like(V)
        disp = 0.0
        names = []
        for i, ch in enumerate(chs):
            where = f"{spec.label}: chambers[{i}]"
            vol = ch.get("volume")
            if not isinstance(vol, dict):
                raise InputError(f"{where}.volume", vol, "a table with type = cosine or table")
            V[i], dV[i], d_i = _user_volume(vol, f"{where}.volume", theta, cyc)
            disp = max(disp, d_i)
            wall = ch.get("wall", {"type": "cylinder", "bore_mm": None})
            wt = wall.get("type")
            if wt == "cylinder":
                A[i] = ug.cylinder_wall_area(V[i], _unum(wall, "bore_mm", f"{where}.wall", 0, 1e4, lo_open=True) * MM)
            elif wt == "constant":
                A[i] = _unum(wall, "area_mm2", f"{where}.wall", 0, 1e10, lo_open=True) * MM2
            else:
                raise InputError(f"{where}.wall.type", wt, "cylinder or constant")
            names.append(str(ch.get("name", f"chamber {i + 1}")))
        paths = []
        timing = {}
        pl = spec.data.get("paths")
        if not (isinstance(pl, list) and pl):
            raise InputError(f"{spec.label}: paths", pl, "at least one [[paths]] table")
        nodes_ok = list(range(len(chs))) + ["supply", "exhaust"]
        for j, pd in enumerate(pl):
            where = f"{spec.label}: paths[{j}]"
            for end in ("a", "b"):
                if pd.get(end) not in nodes_ok or isinstance(pd.get(end), bool):
                    raise InputError(f"{where}.{end}", pd.get(end), "a chamber index 0.." f"{len(chs) - 1}, \"supply\" or \"exhaust\"")
            if pd["a"] == pd["b"]:
                raise InputError(f"{where}.b", pd["b"], "a node different from a")
            Cd = _unum(pd, "Cd", where, 0, 1.0, default=1.0, lo_open=True)
            area = pd.get("area")
            if not isinstance(area, dict):
                raise InputError(f"{where}.area", area, "a table with type = cosine_window, trapezoid, constant or table")
            Ag, tinfo = _user_area(area, f"{where}.area", theta, cyc, spec, op)
            name = str(pd.get("name", f"path{j}"))
            paths.append(FlowPathSample(name, pd["a"], pd["b"], Cd * Ag))
            if tinfo:
                timing[name] = {**tinfo, "source": f"{spec.label} (user-defined area law)"}
        info = {"machine_type": "user", "n_chambers": len(chs)}
        for key in ("bore_mm", "stroke_mm"):
            if key in spec.data.get("info", {}):
                info[key.replace("_mm", "_m")] = float(spec.data["info"][key]) * MM
        if "stroke_m" in info:
            info["mean_piston_speed_m_s"] = 2 * info["stroke_m"] * op.rpm / 60.0
        if "bore_m" in info:
            info["piston_ring_circumference_m"] = math.pi * info["bore_m"]
        return SampledMachine(spec.name, inlet, theta, cyc, len(chs), V, dV, A, paths, disp, info, timing, names)


BUILDERS = {"uniflow": Uniflow, "counterflow": Counterflow, "wankel": Wankel, "user": User}
