"""Cyclic steady state: repeat machine cycles until work and mass flow settle and mass in equals mass out."""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Callable

import numpy as np

from ..errors import InputError, SolverError, interruptible
from ..parameter import check_range
from .explicit import integrate_cycle
from .first_run import compile_notice
from .kernel import MachineArrays
from .stiff import integrate_cycle_stiff
from .state import COL_P, COL_T, COL_X, N_COL, Layout
from .symmetry import rotational_symmetry


#: the finest trace resolution [shaft deg]: a Wankel's 1080 deg cycle in 1.08e5 rows (30 MB of states)
MIN_OUT_STEP_DEG = 0.01
#: the largest count a setting may hold: the kernels take them as 64-bit integers
MAX_COUNT = 10**15
#: the most times the stall test cuts the step tolerances by 3 (3^-7 ~ 1/2200: a tolerance of 1e-5 to 5e-9). A case
#: that never settles, as one with no net flow, runs on to max_cycles at that tightness rather than cutting until the
#: steps exhaust the right-hand-side budget (the 25-cycle stall test reached 7 cuts in the default 200 cycles)
MAX_STALL_CUTS = 7
#: the most times the cycles are run again from their start state, with the step tolerances cut by 10, after a state
#: left the property table, before that is reported. Step errors each within the tolerance can add up, one-signed, over
#: ~2e4 steps of a slow cycle: a Wankel on steam at 30 rpm heated a chamber pushing out on its exhaust port (1.2 bar)
#: from 494 to 773 K in its first two windows under the stiff steps at rtol_stiff 3e-5, where the explicit steps and
#: the stiff ones at 3e-6 keep it at 494 K and settle within 0.002 % of a fine reference (rtol 1e-7, 1 deg steps). A
#: state that leaves the table at every tolerance (an over-expansion below its lowest pressure) is still reported
MAX_TABLE_RETRIES = 2
#: what the solver error of a state that left the table adds: it is raised only once every retry has left it too
_RETRIED = ("; the same with the cycles run again from their start state at "
            + " and ".join(f"{10 ** i:g}" for i in range(1, MAX_TABLE_RETRIES + 1)) + " times tighter step tolerances")


@dataclass(frozen=True)
class SolverSettings:
    """Integration and convergence settings (defaults chosen by the step-halving test, tests/test_solver)."""

    rtol: float = 1e-5          # relative tolerance of an explicit step on the chamber states
    rtol_stiff: float = 3e-5    # the same for the 4th-order Rosenbrock steps (1e-4 left cycle-to-cycle noise of
    #                             ~1 % in the work of a 5 bar, 100 rpm uni-flow case and kept it from converging)
    atol_scale: float = 1e-3    # absolute tolerance as a fraction of rtol * reference mass / energy
    max_step_deg: float = 4.0   # largest step [shaft deg]; the steps land on every valve event (solver.steps.event_angles)
    max_cycles: int = 200
    tol_cycle: float = 1e-4     # relative change of cycle work and mass flow between cycles
    tol_mass: float = 1e-5      # |m_in - m_out| / m_in over the converged cycle
    tol_energy: float = 1e-5    # energy residual over the converged cycle, relative to the larger of m_in * dh_s,
    #                             |Q| and |W| (_cycle_figures)
    out_step_deg: float = 1.0   # resolution of the recorded traces [shaft deg]
    # "auto": explicit Dormand-Prince unless a cycle costs more than auto_rhs_per_deg right-hand sides
    # per shaft degree (stiffness: a small chamber on a wide-open port), then Rosenbrock for the rest
    method: str = "auto"
    auto_rhs_per_deg: float = 12.0
    # Anderson acceleration of the cycle-to-cycle map of the chamber states (the gas left in a clearance
    # volume makes plain repetition converge only geometrically, ~0.4 per cycle)
    accelerate: bool = True
    # cycles without convergence after which the step tolerances are cut by 3 (again after as many more): a case
    # still unsettled then is held up by the steps' cycle-to-cycle noise, and at 25 some settled on a wrong point
    # first (a PDSim piston on air at 1 rpm, its mass flow 22.5 % low against a fine reference, reported
    # converged; at 10: +0.03 %). Over a 288-case sample (every machine, both fluids, 100-4000 rpm, 3-20 bar,
    # losses on and off), 10 against 25: 13 % fewer right-hand sides, 2141 cycles against 2590, every case that
    # moved closer to a fine reference (rtol 1e-7, 1 deg steps); cases settled within 10 cycles unchanged
    # (twenty-fourth session)
    stall_cycles: int = 10
    # settle a machine whose n chambers repeat every cycle / n (the Wankel) on windows of cycle / n with the
    # chambers relabelled between them (solver/symmetry.py): the same steady state for 1/n of the cycles
    symmetric: bool = True
    recorded_tries: int = 5     # recorded (traces) cycles tried for one balanced within tol_mass/tol_energy
    # right-hand sides one solve may take in all (~40-60 s): a validation run takes 1e4-1e6, a 1e-7 cc chamber 6e6
    max_rhs: int = 20_000_000

    def __post_init__(self) -> None:
        # one line naming the setting, not a ZeroDivisionError deep in a cycle; the balance tolerances at most
        # 1e-3, so that "converged" still means a balanced cycle
        for name, lo, hi in (("rtol", 0.0, 1e-2), ("rtol_stiff", 0.0, 1e-2), ("atol_scale", 0.0, 1.0),
                             ("max_step_deg", 0.0, 90.0), ("tol_cycle", 0.0, 0.1), ("tol_mass", 0.0, 1e-3),
                             ("tol_energy", 0.0, 1e-3), ("out_step_deg", 0.0, 30.0), ("auto_rhs_per_deg", 0.0, 1e6)):
            check_range(f"settings.{name}", getattr(self, name), lo, hi, lo_open=True)
        # the traces hold cycle / out_step_deg rows of every chamber's state: 1e-9 deg asked for 212 TiB
        check_range("settings.out_step_deg", self.out_step_deg, MIN_OUT_STEP_DEG, 30.0, unit="deg")
        for name in ("max_cycles", "stall_cycles", "recorded_tries", "max_rhs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_COUNT:
                raise InputError(f"settings.{name}", v, f"an integer in [1, {MAX_COUNT:.0e}]")
        if self.method not in ("auto", "explicit", "stiff"):
            raise InputError("settings.method", self.method, "one of auto, explicit, stiff")
        for name in ("accelerate", "symmetric"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"settings.{name}", getattr(self, name), "True or False")


@dataclass
class CycleResult:
    """Figures of the last (converged) cycle and its crank-angle traces. SI units.

    ``converged`` is true only when the cycle these figures come from is balanced within the settings'
    ``tol_mass`` / ``tol_energy`` (and the cycle-to-cycle change had settled); otherwise
    ``convergence_reason`` says which test failed, with the figure and the tolerance."""

    converged: bool
    cycles: int                 # cycles integrated, rounded up (a window of a symmetric machine is 1/n of one)
    cycle_rad: float
    omega: float
    work_J: float               # sum over chambers of the cycle integral of p dV
    work_chamber_J: np.ndarray  # (n_ch,)
    heat_J: np.ndarray          # (n_ch,) heat from the wall into the chamber fluid (gas and film)
    path_mass_kg: np.ndarray    # (n_paths,) net mass a -> b over the cycle
    path_enthalpy_J: np.ndarray  # (n_paths,)
    path_back_kg: np.ndarray    # (n_paths,) mass b -> a over the cycle (the gross flow against the path's direction)
    m_in_kg: float
    m_out_kg: float
    m_back_kg: float            # mass drawn back from the exhaust over the cycle (path_back of the exhaust paths)
    H_in_J: float
    H_out_J: float
    film_change_kg: float       # wall film at the end of the cycle less at its start, all chambers (0 when periodic)
    mass_balance_rel: float     # (m_in - m_out) / m_in
    energy_balance_rel: float   # (H_in - H_out + Q - W) / max(m_in * dh_s, |Q|, |W|)
    conservation_mass_rel: float   # (m_in - m_out - d m_stored) / m_in: round-off only
    conservation_energy_rel: float
    n_steps: int
    n_rhs: int
    method: str
    history: list = field(default_factory=list)
    theta: np.ndarray | None = None      # (n_out,) [rad]
    states: np.ndarray | None = None     # (n_out, n_ch, N_COL), columns solver.state.Col (P, T, X, ...)
    flows: np.ndarray | None = None      # (n_out, n_paths) [kg/s] a -> b
    film_max_kg: np.ndarray | None = None
    y_end: np.ndarray | None = None      # state vector at the end of the last cycle
    # Peak chamber pressure of the cycle the figures above come from, with or without traces: the largest
    # pressure at the integrator's own nodes (cycle start and every accepted step end, kernel._track_peak),
    # not at the 1-degree output grid, so no extra recorded cycle is needed for it.
    p_peak_Pa: float = float("nan")
    p_peak_chamber_Pa: np.ndarray | None = None  # (n_ch,) the same per chamber
    convergence_reason: str | None = None  # None when converged, else why not (one short line)


@dataclass(frozen=True)
class WarmStart:
    """A converged cycle's end state to start a nearby case from (a finite-difference step of one of its
    parameters or of its supply pressure): it then settles in a few cycles instead of a cold solve, to the
    same cyclic steady state within the convergence tolerances. ``chambers`` is the controlled head of the
    state vector (m, U, film per chamber), ``method`` the integrator the cycle needed, ``T_wall`` [K] its
    wall temperature (the first guess of a wall heat balance; None when imposed), ``wall_slope`` [W/K] that
    balance's dr/dT there (its first step; None: none known)."""

    chambers: np.ndarray
    method: str
    T_wall: float | None = None
    wall_slope: float | None = None

    @classmethod
    def of(cls, res: "CycleResult", T_wall: float | None = None, wall_slope: float | None = None) -> "WarmStart":
        n = res.work_chamber_J.shape[0]
        return cls(res.y_end[:Layout(n, 0).controlled.stop].copy(), res.method, T_wall, wall_slope)


def reference_scales(mach: MachineArrays, rho_ref: float, e_ref: float) -> np.ndarray:
    """Absolute tolerance scale of the controlled states (mass, energy, film) [kg, J, kg]."""
    n = mach.V.shape[0]
    m_ref = rho_ref * mach.V.max(axis=1)
    lay = Layout(n, 0)  # the controlled head of y: mass, energy, film
    scale = np.empty(lay.controlled.stop)
    scale[lay.mass] = m_ref
    scale[lay.energy] = m_ref * e_ref
    scale[lay.film] = m_ref
    return scale


# after each cycle: (machine arrays for the next cycles or None to keep them, whether the cycle is acceptable)
CycleHook = Callable[[SimpleNamespace], "tuple[MachineArrays | None, bool]"]


def solve_cycles(tab, mach: MachineArrays, y0_chambers: np.ndarray, supply: list[int], exhaust: list[int],
                 dh_s: float, rho_ref: float, e_ref: float, settings: SolverSettings = SolverSettings(),
                 traces: bool = True, progress=None, on_cycle: CycleHook | None = None) -> CycleResult:
    """Run cycles from the chamber state ``y0_chambers`` (m, U, film per chamber) to cyclic steady state.

    ``supply``/``exhaust`` list the indices of the paths whose end a is the supply reservoir / whose end
    b is the exhaust reservoir (mass in = their net a -> b flow). ``dh_s`` [J/kg] is the
    isentropic enthalpy drop that scales the energy residual (with the cycle's heat and work: see
    :func:`_cycle_figures`).

    With ``traces`` one more cycle is integrated from the settled state and recorded on the
    ``out_step_deg`` grid (``theta``, ``states``, ``flows``); without it the run stops at the converged
    cycle. Either way the result carries that cycle's figures, its largest film (``film_max_kg``) and its
    peak chamber pressure (``p_peak_Pa``).

    ``progress(cycles, figs)``, if given, is called after every integration with the cycles integrated so
    far (rounded up) and its figures, with ``span_rad`` the angle it covered (``cycle_rad``, or a window of it:
    solver/symmetry.py).

    ``on_cycle(cycle)``, if given, is called after every cycle with its figures (the keys of
    :func:`_cycle_figures`, ``cycle_rad``, ``p_peak_Pa`` and ``change``, the larger relative change of
    work and mass flow from the cycle before, inf for the first) and returns ``(new_mach, ok)``: machine
    arrays to integrate the following cycles with (None: keep them) and whether this cycle is acceptable
    to it. The run converges only on a cycle that is acceptable, with no change of machine between it and
    the cycle it is compared with (the wall heat balance closes this way while the cycles settle).
    """
    n = mach.V.shape[0]
    k = mach.CA.shape[0]
    lay = Layout(n, k)
    y = np.zeros(lay.size)
    y[lay.controlled] = y0_chambers
    y_initial = y.copy()
    scale_abs = settings.atol_scale * settings.rtol * reference_scales(mach, rho_ref, e_ref)
    max_step = np.radians(settings.max_step_deg)
    n_out = max(int(round(np.degrees(mach.cycle) / settings.out_step_deg)), 8)
    out_st = np.zeros((n_out, n, N_COL))
    out_flow = np.zeros((n_out, k))
    film_max = np.zeros(n)
    p_max = np.zeros(n)
    h = max_step / 10
    history: list[dict] = []
    converged = False
    prev = None
    last = None  # the figures of the cycle before, whatever machine it ran on
    total_steps = total_rhs = 0
    cycles = 0
    final = False
    recorded = 0
    resettled = False  # the recorded cycles drifted and the run settled again once (traces only)
    stiff = settings.method == "stiff"
    budget = 10**12 if settings.method == "explicit" else int(settings.auto_rhs_per_deg * np.degrees(mach.cycle))
    anderson = _Anderson(reference_scales(mach, rho_ref, e_ref), lay)
    tighten = 1.0
    sym = rotational_symmetry(mach, supply, exhaust) if settings.symmetric else None
    turns = 0.0  # cycles integrated (a window is 1/n of one)
    windows = 0  # integrations (the stall test counts them)
    stall_cuts = 0  # tolerance cuts by the stall test
    table_retries = 0  # times the cycles went back to the start state, tighter, after a state left the table
    first_rhs = 0  # right-hand sides spent in the first cycle (its explicit budget)
    while True:
        y[lay.accumulators] = 0.0
        film_max[:] = y[lay.film]
        p_max[:] = -np.inf
        y_start = y.copy()
        integrate, rtol = _integrator(stiff, settings, tighten)
        h_cycle = h
        # the recorded cycle is integrated whole: its traces are every chamber's own
        windowed = sym is not None and not final
        m_run = sym.window(mach) if windowed else mach
        per_cycle = sym.n if windowed else 1  # integrations a cycle takes
        share = 1.0 / per_cycle
        first_cycle = turns < 1.0 - 1e-9
        # the explicit budget is a rate (auto_rhs_per_deg); the first integrations from the start state also
        # carry its transient, which a whole first cycle spreads over the cycle: the windows of the first cycle
        # share that cycle's budget, so that a start transient alone does not make a machine "stiff"
        allowed = budget - first_rhs if first_cycle else int(budget * share)
        # the whole solve's budget bounds every integration too: a machine whose time scales are too far apart
        # (a chamber of 1e-12 cc on a port) would otherwise step for minutes
        left = settings.max_rhs - total_rhs
        cap = left if stiff else min(allowed, left)
        y_end, theta_at, j_at, n_steps = y, 0.0, 0, 0
        while True:
            with compile_notice(integrate, "the stiff cycle kernel" if stiff else "the cycle kernel"), \
                    interruptible():
                y_end, h_new, steps, n_rej, n_rhs, status, theta_at, j_at = integrate(
                    tab, m_run, 0.0, y_end, rtol, scale_abs * (rtol / settings.rtol), h, max_step, n_out, final,
                    out_st, out_flow, film_max, p_max, cap, theta_at, j_at)
            total_rhs += n_rhs
            n_steps += steps
            if first_cycle:
                first_rhs += n_rhs
            if status == 3 and cap == left:
                raise SolverError(f"the cycles took more than {settings.max_rhs:.3g} right-hand sides ({turns:.3g} "
                                  "cycles done): the machine's time scales are too far apart for this solver (a "
                                  "chamber tiny against its ports?); SolverSettings.max_rhs is the budget")
            if status != 3 or stiff:
                break
            # too stiff for explicit steps: the rest of this cycle linearly implicit, from where the explicit steps
            # stopped (those steps met the same tolerance: redoing them would only repeat them), and every cycle
            # after it (the cycle map is another integrator's: Anderson's history restarts)
            stiff = True
            anderson.reset()
            integrate, rtol = _integrator(stiff, settings, tighten)
            h = h_new
            left = settings.max_rhs - total_rhs
            cap = left
        if status == 1 and table_retries < MAX_TABLE_RETRIES:
            # the cycles again from the start state, more tightly: the state that left the table may have drifted
            # there over the integrations before this one
            table_retries += 1
            tighten /= 10.0
            anderson.reset()
            total_steps += n_steps
            y = y_initial.copy()
            h = h_cycle
            prev = last = None
            converged, final, recorded = False, False, 0  # a recording under way settles again first
            continue
        h = h_new
        turns += share
        windows += 1
        cycles = int(np.ceil(turns - 1e-9))
        total_steps += n_steps
        if status == 1:
            raise SolverError(_left_table(tab, integrate, (tab, m_run, 0.0, y_start, rtol,
                                                          scale_abs * (rtol / settings.rtol), h_cycle, max_step, n_out),
                                          cap) + _RETRIED)
        if status == 2 or not np.all(np.isfinite(y_end)):
            raise SolverError("integration step collapsed (stiff or unphysical state); check the machine data")
        figs = _cycle_figures(y_start, y_end, lay, supply, exhaust, dh_s)
        if windowed:  # the window's figures as the full cycle's, the next window's start relabelled
            figs = sym.unfold(figs, lay)
            p_max[:] = p_max.max()
            film_max[:] = film_max.max()
            y_end = sym.relabel(y_end, lay)
        history.append({"cycle": cycles, "turns": turns, "work_J": figs["work_J"], "m_in_kg": figs["m_in_kg"],
                        "mass_balance_rel": figs["mass_balance_rel"],
                        "energy_balance_rel": figs["energy_balance_rel"]})
        if progress is not None:
            progress(cycles, {**figs, "span_rad": mach.cycle * share, "cycle_rad": mach.cycle})
        y = y_end
        balanced = (abs(figs["mass_balance_rel"]) <= settings.tol_mass
                    and abs(figs["energy_balance_rel"]) <= settings.tol_energy)
        accepted, changed = True, False
        if on_cycle is not None:
            change = np.inf if last is None else max(_rel_change(figs, last, "work_J"),
                                                     _rel_change(figs, last, "m_in_kg"))
            new_mach, accepted = on_cycle(SimpleNamespace(**figs, cycle_rad=mach.cycle,
                                                          p_peak_Pa=float(p_max.max()), change=change))
            if new_mach is not None:
                old_mach = mach
                mach, changed, accepted, converged = new_mach, True, False, False
                sym = rotational_symmetry(mach, supply, exhaust, known=(old_mach, sym)) if settings.symmetric else None
                # its history (and this cycle) are of the cycle map of the machine before
                anderson.reset()
                if final:  # back to settling on the new machine; record later
                    final, recorded = False, 0
                    if not resettled:  # undo the recording's tightening (a settling again keeps it: not undone)
                        tighten *= 10.0
        last = figs
        balanced = balanced and accepted
        if final:
            # the recorded cycle is the one reported, so it must be balanced itself: one cycle's residual
            # is within the cycle-to-cycle noise of the step control, which can exceed the tolerances
            # (a pdsim_piston R134a case: 3e-5 mass, 3e-4 energy), so the cycle that converged may have
            # been a quiet one; if the recorded one is not balanced, record the next (a few times)
            recorded += 1
            if balanced or turns >= settings.max_cycles:
                break
            if recorded >= settings.recorded_tries:
                if resettled:
                    break
                # the recorded cycles still drift: a slowly settling case (a loss-free machine has no damping)
                # whose fixed point moved with the tighter steps. Settle again at this tightness, once, then
                # record from there
                final, recorded, resettled, converged, prev = False, 0, True, False, None
                anderson.reset()
            continue
        if prev is not None:
            dw = _rel_change(figs, prev, "work_J")
            dm = _rel_change(figs, prev, "m_in_kg")
            if dw <= settings.tol_cycle and dm <= settings.tol_cycle and balanced:
                converged = True
        prev = None if changed else figs  # a cycle of another machine is no reference for convergence
        if converged or turns >= settings.max_cycles - 1e-9:
            if not traces:
                break
            final = True  # one more cycle from the settled state (not an Anderson proposal), recorded
            # more tightly: the settled state is balanced within the cycle-to-cycle noise of the step
            # control, which can be above tol_mass / tol_energy; tighter steps let the recorded cycles
            # settle below it within a few tries (settled again at that tightness, not tighter still)
            if not resettled:
                tighten /= 10.0
            continue
        if not converged and windows % (settings.stall_cycles * per_cycle) == 0 and stall_cuts < MAX_STALL_CUTS:
            # still not settled: the step-to-step noise of the tolerance is above the convergence
            # tolerances (fast, starved cases); integrate more tightly from here on
            tighten /= 3.0
            stall_cuts += 1
            anderson.reset()
            prev = None
        if settings.accelerate and not changed:
            y_next = anderson.step(y_start[lay.controlled], y_end[lay.controlled])
            if y_next is not None:
                y = y_end.copy()
                y[lay.controlled] = y_next
    reason = convergence_reason(figs, settings, converged, cycles, accepted)
    res = CycleResult(converged=reason is None, convergence_reason=reason, cycles=cycles, cycle_rad=mach.cycle,
                      omega=mach.omega,
                      method="stiff" if stiff else "explicit",
                      n_steps=total_steps, n_rhs=total_rhs, history=history, y_end=y.copy(), **figs)
    if final:
        res.theta = np.arange(n_out) * (mach.cycle / n_out)
        res.states = out_st
        res.flows = out_flow
    res.film_max_kg = film_max.copy()
    res.p_peak_chamber_Pa = p_max.copy()
    res.p_peak_Pa = float(p_max.max())
    return res


def _integrator(stiff: bool, settings: SolverSettings, tighten: float) -> tuple[Callable, float]:
    """The cycle kernel of the method, stiff or explicit, and its step tolerance tightened by ``tighten``."""
    if stiff:
        return integrate_cycle_stiff, settings.rtol_stiff * tighten
    return integrate_cycle, settings.rtol * tighten


def _rel_change(figs: dict, before: dict, key: str) -> float:
    return abs(figs[key] - before[key]) / max(abs(figs[key]), 1e-30)


DIAGNOSE_STEP_DEG = 0.1  # output grid of the cycle integrated again to say where a state left the table


def _left_table(tab, integrate, args: tuple, budget: int) -> str:
    """The message for a chamber state that left the property table: where in the cycle, the last chamber
    pressures and temperatures seen before it left, and, when they lie near an end of the table, which
    one (the failing cycle integrated again from its start, recorded every DIAGNOSE_STEP_DEG; only on this
    failure: the integrators report no failing state)."""
    mach = args[1]
    span_deg = float(np.degrees(mach.span if mach.span > 0.0 else mach.cycle))  # the integration that failed
    n_out = max(int(round(span_deg / DIAGNOSE_STEP_DEG)), 8)
    args = args[:-1] + (n_out,)
    n, k = mach.V.shape[0], mach.CA.shape[0]
    out_st = np.zeros((n_out, n, N_COL))
    integrate(*args, True, out_st, np.zeros((n_out, k)), np.zeros(n), np.zeros(n), budget, 0.0, 0)
    rows = np.flatnonzero(out_st[:, :, COL_P].min(axis=1) > 0.0)  # rows past the failure stay unrecorded
    where = (f"the table covers {tab.p_lo / 1e5:.4g} to {tab.p_hi / 1e5:.4g} bar, up to {tab.T_max:.4g} K, "
             "vapour and wet states")
    if rows.size == 0:
        # the cycle starts from the chambers' start state (the exhaust pressure at the supply temperature) or the
        # state a cycle before left: a supply at the table's top leaves no room for the heating of the first steps
        return (f"chamber state left the fluid property table at the start of the cycle ({where}): a supply "
                f"temperature near the table's top ({tab.T_max:.4g} K) leaves no room for the heating by "
                "recompression and the wall; a lower --T, or --p-exhaust inside the table, starts it")
    j = int(rows[-1])
    p, T = out_st[j, :, COL_P], out_st[j, :, COL_T]
    deg = span_deg * j / n_out
    seen = (f"last seen at {deg:.1f} shaft deg: {p.min() / 1e5:.4g}-{p.max() / 1e5:.4g} bar, "
            f"{T.min():.4g}-{T.max():.4g} K; {where}")
    x = out_st[j, :, COL_X]
    wet = x[x >= 0.0]  # negative outside the dome
    # the state leaves the table after the last recorded row, fast where a chamber empties by condensation
    # (0.35 bar and falling, 0.1 deg before leaving at 0.24): the ends are judged a degree further on the
    # last step's trend too
    ahead = 1.0 / DIAGNOSE_STEP_DEG
    p_on = p + (p - out_st[j - 1, :, COL_P]) * ahead if j > 0 else p
    T_on = T + (T - out_st[j - 1, :, COL_T]) * ahead if j > 0 else T
    if wet.size and wet.min() < 0.01:
        hint = (f"the chamber fills with liquid (quality {wet.min():.2g}), and the table holds vapour and wet "
                "states only: a wall above the saturation temperature (--T-wall), or a higher --rpm, "
                "condenses less")
    elif min(p.min(), p_on.min()) < 1.1 * tab.p_lo:
        hint = ("the chamber pressure falls below the table's lowest pressure"
                + (" (a fluid whose triple point lies above 2 bar, as CO2's at 5.2 bar, cannot expand below it)"
                   if tab.p_lo > 2e5 else "")
                + ", by over-expansion or condensation on a cold wall: a higher --p, a fuller filling "
                "(lower --rpm) or a warmer --T-wall keeps it higher")
    elif max(p.max(), p_on.max()) > 0.9 * tab.p_hi:
        hint = "the machine compresses the fluid above the table's highest pressure: lower --p or --p-exhaust"
    elif max(T.max(), T_on.max()) > 0.95 * tab.T_max:
        hint = "the machine heats the fluid above the table's highest temperature: lower --T or --p"
    else:
        hint = "check the operating point (--p, --p-exhaust, --T) against these limits"
    return f"chamber state left the fluid property table during the cycle ({seen}): {hint}"


def convergence_reason(figs: dict, settings: SolverSettings, settled: bool, cycles: int,
                       accepted: bool = True) -> str | None:
    """None when the reported cycle ``figs`` is balanced within the tolerances, acceptable to the
    ``on_cycle`` hook (``accepted``) and the cycle-to-cycle change had settled (``settled``), else one
    short line naming the first failed test.

    Judged on the figures that are reported, not on the cycle before them: the recorded (traces) cycle
    after a converged one can still be off balance, and a case stopped at ``max_cycles`` is never
    converged, however small its residuals."""
    if not abs(figs["m_in_kg"]) > 0.0:  # the residuals are relative to it
        return f"no net mass flow through the machine after {cycles} cycles"
    checks = (("mass residual", figs["mass_balance_rel"], settings.tol_mass),
              ("energy residual", figs["energy_balance_rel"], settings.tol_energy))
    for name, value, tol in checks:
        if not abs(value) <= tol:  # also catches NaN
            return f"{name} {abs(value):.2g} above {tol:.2g} after {cycles} cycles"
    if not accepted:
        return f"the cycle-by-cycle test (wall heat balance) not met after {cycles} cycles"
    if not settled:
        return (f"cycle work and mass flow still changing by more than {settings.tol_cycle:.2g} per cycle "
                f"after {cycles} cycles")
    return None


class _Anderson:
    """Anderson acceleration (Walker & Ni, SIAM J. Numer. Anal. 49(4), 2011, 1715-1735) of the fixed
    point x = F(x) of the cycle map on the chamber states, depth 3, on states scaled by ``ref``. Each
    proposal is only a better starting state for the next cycle: convergence is still judged on the
    figures of real cycles."""

    # depth 3 rather than 2: over 288 cases (every machine, both fluids, 100-4000 rpm, 3-20 bar, with and without
    # losses) 5.7 % fewer cycles and 4.5 % fewer right-hand sides (depths 4 and 5: no better than 2); on the 66
    # validation points the same to 0.1 % (twenty-third session)
    def __init__(self, ref: np.ndarray, lay: Layout, depth: int = 3):
        self.ref = ref
        self.lay = lay
        self.depth = depth
        self.reset()

    def reset(self) -> None:
        self.X: list[np.ndarray] = []
        self.G: list[np.ndarray] = []

    def step(self, x: np.ndarray, fx: np.ndarray) -> np.ndarray | None:
        xs, fs = x / self.ref, fx / self.ref
        self.X.append(xs)
        self.G.append(fs - xs)
        if len(self.X) > self.depth + 1:
            self.X.pop(0)
            self.G.pop(0)
        if len(self.X) < 2:
            return None
        dG = np.array([self.G[i + 1] - self.G[i] for i in range(len(self.G) - 1)]).T
        dX = np.array([self.X[i + 1] - self.X[i] for i in range(len(self.X) - 1)]).T
        gamma, *_ = np.linalg.lstsq(dG, self.G[-1], rcond=None)
        xn = (xs + self.G[-1]) - (dX + dG) @ gamma
        y = xn * self.ref
        lay = self.lay
        if not np.all(np.isfinite(y)) or np.any(y[lay.mass] <= 0.0) or np.any(y[lay.film] < 0.0):
            self.reset()
            return None
        return y


def _cycle_figures(y0: np.ndarray, y1: np.ndarray, lay: Layout, supply: list[int], exhaust: list[int],
                   dh_s: float) -> dict:
    d = y1 - y0
    path_m = d[lay.path_mass]
    path_h = d[lay.path_enthalpy]
    back = d[lay.path_back]
    work = d[lay.work]
    heat = d[lay.heat]
    film = d[lay.film]
    film_energy = float(d[lay.film_enthalpy].sum())
    pm, ph = path_m.tolist(), path_h.tolist()  # Python floats: the sums below are the same, without numpy scalars
    m_in = float(sum(pm[j] for j in supply))
    m_out = float(sum(pm[j] for j in exhaust))
    H_in = float(sum(ph[j] for j in supply))
    H_out = float(sum(ph[j] for j in exhaust))
    dm_stored = float(d[lay.mass].sum() + film.sum())  # gas and film
    dU = float(d[lay.energy].sum())
    W = float(work.sum())
    Q = float(heat.sum())
    m_scale = max(abs(m_in), 1e-300)
    # the energy residual relative to the largest energy the cycle converts: the isentropic work of the mass
    # admitted, or the heat exchanged with the wall or the work where they are larger. With the exhaust at
    # the supply pressure dh_s -> 0 while the heat a condensing wall takes does not, and a residual over
    # m_in dh_s alone would ask the cycle to close to 1e-5 of next to nothing (a Wankel at 7.991 / 7.99 bar:
    # dh_s ~ 25 J/kg, m_in dh_s ~ 2 mJ against ~170 J of heat; 118 cycles, tightened four times, to settle
    # the integration noise below that)
    e_scale = max(abs(m_in * dh_s), abs(Q), abs(W), 1e-300)
    return {
        "work_J": W, "work_chamber_J": work.copy(), "heat_J": heat.copy(),
        "path_mass_kg": path_m.copy(), "path_enthalpy_J": path_h.copy(), "path_back_kg": back.copy(),
        "m_in_kg": m_in, "m_out_kg": m_out, "m_back_kg": float(sum(back[j] for j in exhaust)),
        "H_in_J": H_in, "H_out_J": H_out,
        "film_change_kg": float(film.sum()),
        "mass_balance_rel": (m_in - m_out) / m_scale,
        "energy_balance_rel": (H_in - H_out + Q - W) / e_scale,
        "conservation_mass_rel": (m_in - m_out - dm_stored) / m_scale,
        "conservation_energy_rel": (H_in - H_out + Q - W - dU - film_energy) / e_scale,
    }
