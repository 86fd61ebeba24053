"""The figures of one simulated operating point as a typed record (:class:`Result`), made from a
:class:`~expander_sim.assemble.Case` and the solver's :class:`~expander_sim.solver.driver.CycleResult`.
``Result.to_dict()`` is what ``expsim run --json`` prints and what validation reads."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from .assemble import Case
from .errors import InputError
from .solver.driver import CycleResult
from .solver.state import Col


@dataclass
class Traces:
    """One machine cycle on the output grid: shaft angle [deg], shaft torque [N m], per chamber V [m3],
    p [Pa], T [K], x [-] (None where single-phase), m [kg], dV/dtheta [m3/rad]; per path mdot [kg/s]."""

    theta_deg: list
    torque_Nm: list
    chambers: list
    paths: list


@dataclass
class Result:
    """One operating point at cyclic steady state. SI units; ``None`` where a figure does not apply."""

    geometry: str
    fluid: str
    inlet: str
    rpm: float
    p_supply_Pa: float
    T_supply_K: float
    p_exhaust_Pa: float
    losses: list
    torque_indicated_Nm: float
    torque_friction_Nm: float
    torque_brake_Nm: float
    power_indicated_W: float
    power_brake_W: float
    imep_Pa: float | None
    mass_flow_kg_s: float
    mass_per_cycle_kg: float
    filling_factor: float | None
    isentropic_efficiency: float | None  # work_J / (m_in dh_s): negative where the cycle takes in work
    exhaust_quality: float | None
    exhaust_phase: str
    h_exhaust_J_kg: float | None
    T_exhaust_K: float | None
    heat_to_wall_J: float
    converged: bool
    cycles: int
    mass_balance_rel: float
    energy_balance_rel: float
    conservation_mass_rel: float
    conservation_energy_rel: float
    displacement_m3: float
    n_chambers: int
    cycle_deg: float
    timing: dict | None
    n_rhs: int
    solver_method: str
    wall_time_s: float
    condensate_kg: float = 0.0
    leakage_kg: float = 0.0
    leakage_paths_kg: dict = field(default_factory=dict)
    T_wall_K: float | None = None
    heat_model: str | None = None
    # the wall heat balance when the wall temperature is solved (losses/wall_balance.py), else None
    wall_heat_gas_W: float | None = None
    wall_heat_friction_W: float | None = None
    wall_heat_ambient_W: float | None = None
    wall_balance_residual_W: float | None = None
    wall_balance_solves: int | None = None
    wall_balance_slope_W_K: float | None = None  # d(residual)/dT_w at the solved wall [W/K]
    # the friction of the motored test the friction model describes (losses.friction.motored_torque) [N m]:
    # brake + this is the model's figure of a table torque that adds the motored friction back (thesis 3.5.1)
    torque_motored_Nm: float = 0.0
    T_ambient_K: float | None = None
    # None when converged; else why not, with the figure and the tolerance (solver.driver.convergence_reason)
    convergence_reason: str | None = None
    # None, or why the exhaust figures (h_exhaust_J_kg, T_exhaust_K, exhaust_quality) are None
    exhaust_note: str | None = None
    # None, or why the wall temperature is a default, neither solved from the machine's heat balance nor imposed
    wall_note: str | None = None
    # the highest chamber pressure at the converged cycle's accepted steps [Pa] (GT-POWER's peak cylinder
    # pressure; the thesis's p-V figures say whether a chamber filled to the supply)
    p_peak_Pa: float | None = None
    traces: Traces | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict: every field, with the traces (when kept) merged in at the top level."""
        d = asdict(self)
        tr = d.pop("traces")
        if tr is not None:
            d.update(tr)
        return d


def exhaust_enthalpy(res: CycleResult) -> tuple[float | None, str | None]:
    """Mean enthalpy of the net flow into the exhaust [J/kg], or None with the reason when there is no
    such flow: at a low pressure ratio and speed a machine with a high compression ratio recompresses the
    gas it draws back from the exhaust above the supply pressure and pumps it into the supply (it works as
    a compressor), and a mean exhaust state of a net inflow means nothing. A net outflow with nothing drawn
    from the supply is no flow either: over a periodic cycle it is the round-off of the flows out and back
    (1e-12 kg a cycle on an inlet that never lifts; its sign is chance)."""
    if res.m_out_kg > 0 and res.m_in_kg > 0 and math.isfinite(res.H_out_J):
        return res.H_out_J / res.m_out_kg, None
    if not (res.m_out_kg < 0 and res.m_in_kg < 0):
        return None, (f"no net flow into the exhaust ({res.m_out_kg:.3g} kg per cycle; {res.m_in_kg:.3g} kg from "
                      f"the supply): no exhaust state")
    return None, (f"net flow reversed: {-res.m_out_kg:.3g} kg per cycle drawn from the exhaust and "
                  f"{-res.m_in_kg:.3g} kg pushed into the supply (the machine works as a compressor at this "
                  f"pressure ratio and speed); no exhaust state")


_ENDS = np.array([0.0, 1.0])  # the qualities of the dome's ends


def exhaust_state(fl, p: float, h: float) -> tuple[float | None, str]:
    """Dryness [-] and phase of the exhaust at p [Pa] and mean enthalpy h [J/kg]."""
    try:
        hl, hv = (float(v) for v in fl.state_px(p, _ENDS)["h"])
    except Exception:  # noqa: BLE001 - no dome at this pressure in the table
        return None, "single-phase"
    if h > hv:
        return None, "superheated"
    if h < hl:
        # below the liquid line: no mixture has it; the cycle-mean of a net flow small against the flows that
        # go out and come back (near-zero pressure drop) is not an exhaust state
        return None, "none"
    return (h - hl) / (hv - hl), "wet"


def exhaust_temperature(fl, p: float, h: float, phase: str) -> float | None:
    """Mixed-cup temperature of the exhaust [K]: the state at the back pressure p [Pa] with the cycle's
    mean exhaust enthalpy h [J/kg], as a thermocouple in a well-mixed exhaust plenum sees it (the
    saturation temperature when the exhaust is wet). None when h lies outside the fluid's table."""
    if not math.isfinite(h):
        return None
    if phase == "wet":
        return float(np.asarray(fl.T_sat(p)))
    return fl.T_ph(p, h)


def _no_exhaust_temperature(fl, p: float, h: float, m_out: float) -> str:
    """Why the exhaust at p [Pa] with mean enthalpy h [J/kg] has no temperature: above the table's top (a net
    flow tiny against the flows out and back, whose mean enthalpy means no state), or below its coldest gas."""
    T_max = float(fl.limits["T_max"])
    try:
        above = h > fl.h_pT(p, T_max)
    except InputError:
        above = True
    if above:
        return _tiny_net_flow(h, f"lies above the fluid table's top at {p / 1e5:.4g} bar ({T_max:.4g} K)", m_out,
                              "no exhaust temperature")
    return (f"the net exhaust flow's mean enthalpy ({h / 1e3:.4g} kJ/kg) lies below the table's coldest gas at "
            f"{p / 1e5:.4g} bar: no exhaust temperature (its mean enthalpy is kept)")


def _tiny_net_flow(h: float, where: str, m_out: float, lost: str) -> str:
    """The exhaust note of a net flow whose mean enthalpy [J/kg] means no state (``where`` it lies, what is
    ``lost`` with it): a net flow tiny against the flows out and back through the exhaust."""
    return (f"the net exhaust flow's mean enthalpy ({h / 1e3:.4g} kJ/kg) {where}: the net flow ({m_out:.3g} kg per "
            "cycle) is too small against the flows out and back for a mean exhaust state (its mean enthalpy is "
            f"kept: {lost})")


def loss_figures(res: CycleResult, case: Case) -> dict:
    """``condensate_kg``: the largest wall film of each chamber during the converged cycle, summed [kg];
    ``leakage_kg``: sum over the leakage paths of |net mass through the path| per cycle [kg];
    ``leakage_paths_kg``: net mass a -> b of each leakage path per cycle [kg]."""
    leak = set(case.leak_names)
    per = {lab: float(res.path_mass_kg[j]) for j, lab in enumerate(case.labels) if lab in leak}
    film = getattr(res, "film_max_kg", None)
    return {
        "condensate_kg": float(np.sum(film)) if film is not None else 0.0,
        "leakage_kg": float(sum(abs(v) for v in per.values())),
        "leakage_paths_kg": per,
    }


def _traces(res: CycleResult, case: Case) -> Traces:
    st = res.states
    x = st[:, :, Col.X]
    return Traces(
        theta_deg=np.degrees(res.theta).tolist(),
        torque_Nm=(st[:, :, Col.P] * st[:, :, Col.DV]).sum(axis=1).tolist(),
        chambers=[
            {"V_m3": st[:, i, Col.V].tolist(), "p_Pa": st[:, i, Col.P].tolist(), "T_K": st[:, i, Col.T].tolist(),
             "x": [None if v < 0 else float(v) for v in x[:, i]],
             "m_kg": (st[:, i, Col.RHO] * st[:, i, Col.V]).tolist(), "dV_m3_rad": st[:, i, Col.DV].tolist()}
            for i in range(case.sm.n_ch)],
        paths=[{"name": case.labels[j], "mdot_kg_s": res.flows[:, j].tolist()} for j in range(len(case.labels))],
    )


#: the most the exhaust paths may draw back (b -> a) per kg of net flow into the exhaust for that flow's mean enthalpy
#: to be an exhaust state [-]: the gas drawn back enters at the exhaust reservoir's assumed state (the supply
#: temperature at the exhaust pressure), which a net flow smaller than it carries into its mean. Below it the mean
#: still leans on that state, by the share drawn back (0.04 at most over the validation points; 0.4 on an
#: over-expanded PDSim piston from 5 bar to 1 atm at 3600 rpm)
EXHAUST_BACKFLOW_MAX = 1.0


def _exhaust_figures(case: Case, h_out: float | None) -> tuple[float | None, str, float | None]:
    """Dryness, phase and temperature of the exhaust of mean enthalpy ``h_out`` [J/kg] (None: no net flow)."""
    p = case.op.p_exhaust
    if h_out is None:
        return None, "reversed", None
    x_out, phase = exhaust_state(case.fluid, p, h_out)
    T_out = exhaust_temperature(case.fluid, p, h_out, phase) if phase != "none" else None
    return x_out, phase, T_out


def make_result(case: Case, res: CycleResult, torque_f: float, wall_time_s: float, traces: bool,
                T_wall: float | None, balance: dict, torque_motored: float = 0.0) -> Result:
    """The Result of a solved case; ``torque_f`` the friction torque [N m], ``T_wall`` the wall temperature
    [K] of the solved cycle, ``balance`` the wall heat balance terms (empty when the wall was imposed)."""
    sm, op, sup = case.sm, case.op, case.supply
    cyc = res.cycle_rad
    torque_i = res.work_J / cyc
    m_in = res.m_in_kg
    h_out, note = exhaust_enthalpy(res)
    x_out, ex_phase, T_out = _exhaust_figures(case, h_out)
    back = res.m_back_kg
    if ex_phase == "none":
        note = _tiny_net_flow(h_out, f"is below the saturated liquid's at {op.p_exhaust / 1e5:.4g} bar", res.m_out_kg,
                              "no dryness")
    elif T_out is None and h_out is not None and ex_phase in ("superheated", "single-phase"):
        note = _no_exhaust_temperature(case.fluid, op.p_exhaust, h_out, res.m_out_kg)
    elif h_out is not None and back > EXHAUST_BACKFLOW_MAX * res.m_out_kg:
        # the flow drawn back enters at the exhaust reservoir's assumed state, and a net flow smaller than it carries
        # that assumption into its mean (an outside probe: 77 K and x 0.89 for nitrogen from a 303 K supply,
        # adiabatic, the chamber never below 221 K, the port drawing back 1.2 mg of the 1.7 mg it let out)
        note = _tiny_net_flow(h_out, f"mixes in the {back:.3g} kg per cycle drawn back from the exhaust at the "
                              "exhaust reservoir's assumed state, more than the net flow", res.m_out_kg,
                              "no dryness, no temperature")
        x_out, ex_phase, T_out = None, "none", None
    dh_s = case.dh_s
    disp = float(sm.displacement_m3)
    return Result(
        geometry=case.spec.name, fluid=case.fluid.name, inlet=sm.inlet, rpm=op.rpm, p_supply_Pa=op.p_supply,
        T_supply_K=sup.T, p_exhaust_Pa=op.p_exhaust, losses=sorted(case.enabled),
        torque_indicated_Nm=torque_i, torque_friction_Nm=torque_f, torque_brake_Nm=torque_i - torque_f,
        torque_motored_Nm=torque_motored,
        power_indicated_W=torque_i * res.omega, power_brake_W=(torque_i - torque_f) * res.omega,
        imep_Pa=res.work_J / (disp * sm.n_ch) if disp > 0 else None,
        mass_flow_kg_s=m_in / (cyc / res.omega), mass_per_cycle_kg=m_in,
        filling_factor=m_in / (sup.rho * disp * sm.n_ch) if disp > 0 else None,
        isentropic_efficiency=res.work_J / (m_in * dh_s) if m_in > 0 and dh_s > 0 else None,
        exhaust_quality=x_out, exhaust_phase=ex_phase, h_exhaust_J_kg=h_out, exhaust_note=note,
        wall_note=case.wall_note,
        T_exhaust_K=T_out,
        heat_to_wall_J=float(-res.heat_J.sum()),
        converged=bool(res.converged), convergence_reason=res.convergence_reason, cycles=res.cycles,
        mass_balance_rel=res.mass_balance_rel,
        energy_balance_rel=res.energy_balance_rel, conservation_mass_rel=res.conservation_mass_rel,
        conservation_energy_rel=res.conservation_energy_rel, displacement_m3=disp, n_chambers=sm.n_ch,
        cycle_deg=math.degrees(cyc), timing=sm.timing, n_rhs=res.n_rhs, solver_method=res.method,
        wall_time_s=wall_time_s, **loss_figures(res, case), T_wall_K=T_wall, heat_model=case.heat_model, **balance,
        p_peak_Pa=float(res.p_peak_Pa) if math.isfinite(res.p_peak_Pa) else None,
        traces=_traces(res, case) if traces and res.states is not None else None,
    )
