"""Lumped wall thermal balance: the machine's wall temperature from its steady heat balance.

One wall node per machine (the casing, cylinder/housing and head of a 5 cc aluminium model engine of
~300 g conduct well: a Biot number h L / k ~ 10 x 0.005 / 150 ~ 3e-4 across the wall, and the
temperature difference along the casing carries far less heat than the gas-side exchange, so one
temperature describes it to the accuracy the data allows; the thesis measured no wall temperature to
resolve more nodes). In the running steady state the wall neither gains nor loses energy over a cycle:

    Q_gas(T_w) + f_fric * Q_fric(T_w) = Q_amb(T_w)                                          (1)

    Q_gas   cycle-mean heat from the chamber fluid into the wall [W] (convection plus the latent heat
            of condensation minus re-evaporation; the solver's wall accumulator, -sum(heat_J) / t_cycle)
    Q_fric  friction power T_f * omega [W], all of it dissipated in the machine body (f_fric = 1:
            bearings, piston/liner and seals of a model engine sit in its one aluminium body)
    Q_amb   loss to the room: (h_conv + h_rad) A_ext (T_w - T_amb) + UA_mount (T_w - T_amb)

External natural convection: Churchill & Chu (1975), "Correlating equations for laminar and turbulent
free convection from a horizontal cylinder", Int. J. Heat Mass Transfer 18, 1049-1053 (Incropera &
DeWitt, Fundamentals of Heat and Mass Transfer, 6th ed., Eq. 9.34), valid for Ra_D <= 1e12:

    Nu_D = {0.60 + 0.387 Ra_D^(1/6) / [1 + (0.559/Pr)^(9/16)]^(8/27)}^2,
    Ra_D = g beta (T_w - T_amb) D^3 / (nu alpha),  beta = 1 / T_film (ideal gas), T_film = (T_w + T_amb)/2.

Radiation to surroundings at T_amb (small body in a large room): h_rad = eps sigma (T_w^2 + T_amb^2)
(T_w + T_amb) (Incropera Eq. 1.9). Air properties at 1 atm from Incropera Table A.4 (interpolated).
The machine's outer area, characteristic diameter, emissivity and mount conductance are data in its
TOML file (``[wall_balance]``), each with its source.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import InputError, SolverError
from ..parameter import check_range
from .wall_params import WALL_PARAMS

SIGMA = 5.670374419e-8   # Stefan-Boltzmann constant [W/m2/K4] (CODATA 2018)
G = 9.80665              # standard gravity [m/s2]
T_AMBIENT_DEFAULT_K = 293.15  # test cell; logged in the SQA tests but never tabulated (operating_conditions.csv)
# the rooms the outside correlations are used for [K] (-50 to +80 C: their air properties span 200-600 K of film)
T_AMBIENT_RANGE_K = (223.15, 353.15)

# Air at 1 atm, Incropera & DeWitt 6th ed. Table A.4: T [K], kinematic viscosity [m2/s], k [W/m/K], Pr [-]
_AIR_T = np.array([200.0, 250.0, 300.0, 350.0, 400.0, 450.0, 500.0, 550.0, 600.0])
_AIR_NU = np.array([7.590, 11.44, 15.89, 20.92, 26.41, 32.39, 38.79, 45.57, 52.69]) * 1e-6
_AIR_K = np.array([18.1, 22.3, 26.3, 30.0, 33.8, 37.3, 40.7, 43.9, 46.9]) * 1e-3
_AIR_PR = np.array([0.737, 0.720, 0.707, 0.700, 0.690, 0.686, 0.684, 0.683, 0.685])

# closure of Eq. (1): |r| <= TOL_W + REL_TOL (|Q_gas| + Q_fric) (the cyclic solve's own heat noise is ~0.1 %
# of the gross exchange)
TOL_W = 0.3
REL_TOL = 0.005

# keys of a machine file's [wall_balance] section
WALL_BALANCE_KEYS = ("outer_area_m2", "outer_diameter_m", "emissivity", "UA_mount_W_K")
#: the unit each is read in (a table's ``unit``, if given, must be it)
WALL_BALANCE_UNITS = {"outer_area_m2": "m2", "outer_diameter_m": "m", "emissivity": "-", "UA_mount_W_K": "W/K"}


def air_properties(T: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinematic viscosity nu [m2/s], conductivity k [W/m/K] and Prandtl number [-] of air at 1 atm and
    temperature T [K] (200-600 K; Incropera Table A.4, linear interpolation)."""
    T = np.asarray(T, dtype=float)
    if np.any((T < _AIR_T[0]) | (T > _AIR_T[-1])):
        raise ValueError(f"air film temperature outside {_AIR_T[0]:g}-{_AIR_T[-1]:g} K: {T}")
    return np.interp(T, _AIR_T, _AIR_NU), np.interp(T, _AIR_T, _AIR_K), np.interp(T, _AIR_T, _AIR_PR)


def nusselt_churchill_chu(Ra: np.ndarray | float, Pr: np.ndarray | float) -> np.ndarray:
    """Mean Nusselt number [-] of free convection around a horizontal cylinder, Ra_D <= 1e12
    (Churchill & Chu 1975; Incropera Eq. 9.34). Ra [-] >= 0, Pr [-] > 0."""
    Ra = np.asarray(Ra, dtype=float)
    Pr = np.asarray(Pr, dtype=float)
    f = (1.0 + (0.559 / Pr) ** (9.0 / 16.0)) ** (8.0 / 27.0)
    return (0.60 + 0.387 * np.maximum(Ra, 0.0) ** (1.0 / 6.0) / f) ** 2


def h_natural_convection(T_w: np.ndarray | float, T_amb: np.ndarray | float,
                         D: float) -> np.ndarray:
    """Free-convection coefficient [W/m2/K] of a horizontal cylinder of diameter D [m] at surface
    temperature T_w [K] in still air at T_amb [K] (Churchill-Chu, properties at the film temperature)."""
    T_w = np.asarray(T_w, dtype=float)
    T_amb = np.asarray(T_amb, dtype=float)
    T_f = 0.5 * (T_w + T_amb)
    nu, k, Pr = air_properties(T_f)
    alpha = nu / Pr
    Ra = G * np.abs(T_w - T_amb) / T_f * D ** 3 / (nu * alpha)
    return nusselt_churchill_chu(Ra, Pr) * k / D


def h_radiation(T_w: np.ndarray | float, T_amb: np.ndarray | float, emissivity: float) -> np.ndarray:
    """Linearised radiation coefficient [W/m2/K] of a small grey body at T_w [K] in large surroundings at
    T_amb [K]: eps sigma (T_w^2 + T_amb^2)(T_w + T_amb) (Incropera Eq. 1.9)."""
    T_w = np.asarray(T_w, dtype=float)
    T_amb = np.asarray(T_amb, dtype=float)
    return emissivity * SIGMA * (T_w ** 2 + T_amb ** 2) * (T_w + T_amb)


def ambient_loss_W(T_w: np.ndarray | float, T_amb: np.ndarray | float, outer: dict) -> np.ndarray:
    """Heat flow from the wall to the room [W] (negative when the wall is colder than the room):
    [(h_conv + h_rad) A_ext + UA_mount] (T_w - T_amb). ``outer``: ``outer_area_m2`` [m2],
    ``outer_diameter_m`` [m], ``emissivity`` [-], ``UA_mount_W_K`` [W/K] (a machine's [wall_balance])."""
    T_w = np.asarray(T_w, dtype=float)
    h = h_natural_convection(T_w, T_amb, outer["outer_diameter_m"]) + h_radiation(T_w, T_amb, outer["emissivity"])
    return (h * outer["outer_area_m2"] + outer["UA_mount_W_K"]) * (T_w - T_amb)


def outer_surface(machine_data: dict) -> dict:
    """The ``[wall_balance]`` numbers of a machine file's data (``{key: {value, source}}`` or plain values)
    as floats in SI units; an InputError names a missing or out-of-range key."""
    sec = machine_data.get("wall_balance") or {}
    out = {}
    for key in WALL_BALANCE_KEYS:
        if key not in sec:
            raise InputError(f"machine file: wall_balance.{key}", "missing", "a number with its source")
        v = sec[key]
        # the diameter is the natural-convection correlation's length: 0 divides by zero (an area of 0 is an
        # insulated surface, its loss the mount's alone)
        out[key] = check_range(f"machine file: wall_balance.{key}", v.get("value") if isinstance(v, dict) else v,
                               0.0, 10.0 if key != "emissivity" else 1.0, lo_open=key == "outer_diameter_m")
    return out


@dataclass
class WallBalance:
    """The solved wall: temperature, the three terms of Eq. (1), and the converged cycle at T_w."""

    T_wall_K: float
    heat_gas_W: float
    heat_friction_W: float
    heat_ambient_W: float
    iterations: int
    result: Any      # the simulation's result at T_wall_K (whatever ``simulate`` returns)
    extra: Any       # what ``terms`` returned besides the two heats (e.g. the friction torque)
    slope_W_K: float | None = None  # dr/dT_w near the root, from the settled points the search met (or None)

    @property
    def residual_W(self) -> float:
        return self.heat_gas_W + self.heat_friction_W - self.heat_ambient_W


# the wall temperatures the search may try [K]: up to the wall model's range (WALL_PARAMS["T_wall"], which --T-wall
# is checked against), down to 200 K (expanding gas cools a wall below the room; the search starts at room - 40 K)
WALL_T_MIN_K = 200.0
WALL_T_MAX_K = WALL_PARAMS["T_wall"].max


class NoWallRoot(SolverError):
    """No root of Eq. (1) in the widened search range."""


class SecantRoot:
    """The safeguarded secant of :func:`solve_wall_balance` as a state: give it the residual r [W] at
    ``T`` [K] and it moves ``T`` to the next temperature to try. r falls with T (a hotter wall takes less
    heat from the gas and loses more outside), steeply where the wall condenses and flat above it.

    Before a bracket: secant steps through the last two points, each at most twice the step before and
    40 K (the secant from the cold side overshoots the knee between the steep and the flat part, and the
    step's growth limit keeps it near), the search range widened by 50 K at most four times. With a
    bracket lo < root < hi: the secant between the newest point and the bracket's end on the other side
    of the root (regula falsi, Illinois variant: the residual of an end kept twice is halved, so the
    steps do not creep to the root from one side), bisection if that leaves the bracket.

    ``slope`` [W/K]: dr/dT of a nearby case's balance at its root (:func:`settled_slope`; a case started from
    that one's end state, at another supply pressure say). Its first step is then Newton's, -r / slope, at
    most 20 K, instead of a fixed 5 K; without one (or one that does not fall with T) the fixed step."""

    def __init__(self, T_guess: float, T_lo: float, T_hi: float, slope: float | None = None):
        self.slope = slope if slope is not None and slope < 0.0 else None
        self.T_lo, self.T_hi = float(T_lo), float(T_hi)
        self.T = float(min(max(T_guess, T_lo), T_hi))
        self.last: tuple[float, float] | None = None  # the point before (T, r)
        self.lo: tuple[float, float] | None = None    # bracket ends (T, r): r(lo) > 0 > r(hi)
        self.hi: tuple[float, float] | None = None
        self.kept: str | None = None                  # the end the last bracketed step was taken from
        self.widen = 0

    def add(self, r: float, trusted: bool = True) -> float | None:
        """Record the residual r [W] at ``self.T`` and return the next temperature (also ``self.T``), or
        None when the bracket has closed to less than 0.01 K (no step is worth taking; ``T`` unchanged).
        A residual that is not ``trusted`` (an estimate from a cycle still far from periodic) moves the
        secant but not the bracket, so that its error cannot shut the root out."""
        T = self.T
        if trusted and r > 0 and (self.lo is None or T >= self.lo[0]):
            self.lo = (T, r)
        elif trusted and r <= 0 and (self.hi is None or T <= self.hi[0]):
            self.hi = (T, r)
        if self.lo is not None and self.hi is not None and abs(self.hi[0] - self.lo[0]) < 0.01:
            return None
        if self.lo is not None and self.hi is not None:
            Tn = self._bracketed(T, r)
        elif self.last is None:
            if self.slope is not None:
                Tn = T + max(min(-r / self.slope, FIRST_STEP_MAX_K), -FIRST_STEP_MAX_K)
            else:
                # second point a few kelvin towards the root: the gas side of a condensing wall moves ~10 W/K
                Tn = T + math.copysign(min(5.0, 0.5 * (self.T_hi - self.T_lo)), r)
            Tn = min(max(Tn, self.T_lo), self.T_hi)
        else:
            Tn = self._open(*self.last, T, r)
        self.last = (T, r)
        self.T = Tn
        return Tn

    def _bracketed(self, T: float, r: float) -> float:
        name = "hi" if r > 0 else "lo"  # the end on the other side of the root
        Te, re = getattr(self, name)
        if self.kept == name:  # Illinois: the same end a second time in a row
            re *= 0.5
            setattr(self, name, (Te, re))
        self.kept = name
        a, b = self.lo[0], self.hi[0]
        Tn = T - r * (T - Te) / (r - re) if r != re else 0.5 * (a + b)
        return Tn if min(a, b) < Tn < max(a, b) else 0.5 * (a + b)

    def _open(self, Ta: float, ra: float, Tb: float, rb: float) -> float:
        step = -rb * (Tb - Ta) / (rb - ra) if rb != ra and (rb - ra) * (Tb - Ta) < 0 else math.copysign(20.0, rb)
        cap = min(2.0 * abs(Tb - Ta), 40.0) if Tb != Ta else 40.0
        Tn = Tb + max(min(step, cap), -cap)
        if Tn > self.T_hi or Tn < self.T_lo:
            # widened at most four times, and never beyond the wall model's range (a wall hotter than that
            # would have its film above the fluid's tables, or water's critical point)
            at_edge = (Tn > self.T_hi and self.T_hi >= WALL_T_MAX_K) or (Tn < self.T_lo and self.T_lo <= WALL_T_MIN_K)
            if self.widen >= 4 or at_edge:
                side = ("hotter than" if rb > 0 else "colder than") + f" {self.T_hi if rb > 0 else self.T_lo:.1f} K"
                raise NoWallRoot(f"wall balance: no root between {self.T_lo:.1f} and {self.T_hi:.1f} K "
                                  f"(residual {rb:+.2f} W at {Tb:.1f} K: the wall's heat balance would put it "
                                  f"{side}, outside the wall model's range; impose a wall temperature with --T-wall)")
            self.widen += 1
            self.T_lo = max(self.T_lo - 50.0 * (Tn < self.T_lo), WALL_T_MIN_K)
            self.T_hi = min(self.T_hi + 50.0 * (Tn > self.T_hi), WALL_T_MAX_K)
        return min(max(Tn, self.T_lo), self.T_hi)


# the largest first step from a nearby case's slope [K]: the residual's slope changes several times over the
# condensation knee, so a step beyond it is the secant's to take, on this case's own points
FIRST_STEP_MAX_K = 20.0
# the settled points that give a balance's slope near its root: at least this far from it [K] (closer, the
# cycles' heat noise of ~0.1-0.5 W is as large as the difference), the nearest such
SLOPE_MIN_DT_K = 1.0
SLOPE_MAX_DT_K = 25.0


def settled_slope(points: list[tuple[float, float]], T: float, r: float) -> float | None:
    """dr/dT [W/K] at the root (T, r) of a balance from the settled points (T_j, r_j) its search met: the
    secant to the nearest one between SLOPE_MIN_DT_K and SLOPE_MAX_DT_K away; None if there is none or
    the secant does not fall with T (r falls with T_w: :class:`SecantRoot`)."""
    best = None
    for Tj, rj in points:
        d = abs(Tj - T)
        if SLOPE_MIN_DT_K <= d <= SLOPE_MAX_DT_K and (best is None or d < abs(best[0] - T)):
            best = (Tj, rj)
    if best is None:
        return None
    g = (r - best[1]) / (T - best[0])
    return g if g < 0.0 else None


def _band(q_gas: float, q_fric: float, tol_W: float, rel_tol: float) -> float:
    """The closure band of Eq. (1) [W]: tol_W + rel_tol (|Q_gas| + |Q_fric|)."""
    return tol_W + rel_tol * (abs(q_gas) + abs(q_fric))


def _closed(q_gas: float, q_fric: float, r: float, tol_W: float, rel_tol: float) -> bool:
    return abs(r) <= _band(q_gas, q_fric, tol_W, rel_tol)


def solve_wall_balance(simulate: Callable[[float, Any], Any], terms: Callable[[Any, float], tuple],
                       ambient_W: Callable[[float], float], T_guess: float, T_lo: float, T_hi: float,
                       tol_W: float = TOL_W, rel_tol: float = REL_TOL, max_iter: int = 25,
                       warm: Any = None, slope: float | None = None) -> WallBalance:
    """Root of Eq. (1) in T_w [K] by a safeguarded secant (:class:`SecantRoot`), one converged cycle per step.

    ``simulate(T_w, warm)`` runs the machine to cyclic steady state at wall temperature T_w, starting from
    ``warm`` (the previous result; the argument ``warm`` at first) and returns a result; ``terms(result, T_w)``
    returns ``(Q_gas_W, Q_fric_W, extra)``; ``ambient_W(T_w)`` the loss to the room [W]. The balance
    r(T) = Q_gas + Q_fric - Q_amb falls with T_w (a hotter wall takes less heat from the gas and loses more
    outside). Converged when |r| <= tol_W + rel_tol (|Q_gas| + Q_fric) (the cyclic solve's own heat noise
    is ~0.1 % of the gross exchange). The bracket [T_lo, T_hi] is widened by 50 K steps (at most
    four) if r does not change sign in it; SolverError if no root is found. ``slope``: a nearby case's
    dr/dT at its root, for the first step (:class:`SecantRoot`).
    """
    cache: dict[float, tuple] = {}
    last = [warm]

    def r(T: float) -> float:
        res = simulate(T, last[0])
        last[0] = res
        q_gas, q_fric, extra = terms(res, T)
        q_amb = float(ambient_W(T))
        cache[T] = (res, q_gas, q_fric, q_amb, extra)
        return q_gas + q_fric - q_amb

    def done(T: float, rv: float) -> bool:
        _, q_gas, q_fric, _, _ = cache[T]
        return _closed(q_gas, q_fric, rv, tol_W, rel_tol)

    def result(T: float, n: int) -> WallBalance:
        res, q_gas, q_fric, q_amb, extra = cache[T]
        points = [(Tj, c[1] + c[2] - c[3]) for Tj, c in cache.items()]
        return WallBalance(float(T), q_gas, q_fric, q_amb, n, res, extra,
                           settled_slope(points, T, q_gas + q_fric - q_amb))

    root = SecantRoot(T_guess, T_lo, T_hi, slope)
    n = 0
    while n < max_iter:
        T = root.T
        rv = r(T)
        n += 1
        if done(T, rv):
            return result(T, n)
        if root.add(rv) is None:
            Ta, ra = root.last
            return result(T if abs(rv) < abs(ra) else Ta, n)
    raise SolverError(f"wall balance not closed after {n} solves (residual {rv:+.2f} W at {T:.1f} K)")


class CycleWallBalance:
    """Eq. (1) closed while the cycles settle, in one cyclic solve (``solve_cycles``' ``on_cycle``): the
    secant of :class:`SecantRoot` steps the wall temperature between cycles instead of between converged
    solves. The solve converges on a cycle that is settled at an unchanged wall temperature and closes the
    balance on its own figures, so the reported wall satisfies Eq. (1) as :func:`solve_wall_balance`'s
    does, in about one cycle per step instead of two to seven.

    A cycle after a change of wall temperature is not yet periodic: it starts with the condensate film of
    the old wall, which condenses further or evaporates over the cycle, and the latent heat of that film
    change passes through the wall on top of what the settled cycle exchanges (a 10 K step of the headline
    Wankel at 300 rpm: 10.6 mg of film evaporates over the next cycle, 22 J in 0.58 s or 38 W, and that
    cycle's residual is -19.3 W where the settled one is about +9 W). A step is therefore taken from the
    cycle's own residual less that stored heat, ``storage_W(cycle)`` (latent heat times the film's growth
    over the cycle, per cycle time; zero on a periodic cycle and for a dry gas): +18.3 W in that example,
    one cycle per step instead of two. The estimate misses what the gas left in the chambers still
    carries, so a residual from a cycle whose mass imbalance exceeds ``periodic`` moves the secant but
    does not set an end of its bracket (:meth:`SecantRoot.add`). A step's first cycle whose imbalance
    exceeds ``usable`` (a film that keeps growing for many cycles, as on a wall condensing with next to no
    flow through the machine, is no one-cycle lag) is not priced: the step waits for the next cycle's own
    residual, and so does every step once a step's first cycle has told its second one poorly (off by more
    than half of it). Whether the balance is closed is judged on each cycle's own heat only. The first
    cycle from a cold start (uniform chambers) is far from its cycle, but the first step is a fixed 5 K
    the way its residual points, which it tells (84 steam runs: 10 % fewer cycles than waiting for the
    second).

    Called with one cycle's figures (``heat_J``, ``cycle_rad``, ``p_peak_Pa``, ``change``,
    ``film_change_kg``: see ``solve_cycles``), it returns ``(T_next, closed)``: the wall temperature for
    the next cycles (None: keep it) and whether Eq. (1) closes on this cycle. ``T_cycle`` is the wall
    temperature of the last cycle it was given, ``last`` that cycle's ``(q_gas, q_fric, q_amb, extra)``.
    """

    def __init__(self, terms: Callable[[Any, float], tuple], ambient_W: Callable[[float], float], T_guess: float,
                 T_lo: float, T_hi: float, storage_W: Callable[[Any], float] = lambda cycle: 0.0,
                 tol_W: float = TOL_W, rel_tol: float = REL_TOL, periodic: float = 1e-3, usable: float = 3e-2,
                 slope: float | None = None):
        self.terms, self.ambient_W, self.storage_W = terms, ambient_W, storage_W
        self.tol_W, self.rel_tol, self.periodic, self.usable = tol_W, rel_tol, periodic, usable
        self.root = SecantRoot(T_guess, T_lo, T_hi, slope)
        self.settled: list[tuple[float, float]] = []  # (T, r) of periodic cycles past a step's first
        self.T_cycle = self.root.T
        self.steps = 0          # wall temperatures tried after the first
        self.closed = False
        self.last: tuple | None = None
        self.at_T = 0           # of them at the present wall temperature
        self.dT = 0.0           # the step that led to it [K]
        self.first: float | None = None  # the estimated residual of its first cycle [W]
        self.two_cycles = False  # the estimates proved poor: each step from a step's second cycle

    def __call__(self, cycle: Any) -> tuple[float | None, bool]:
        T = self.root.T
        q_gas, q_fric, extra = self.terms(cycle, T)
        q_amb = float(self.ambient_W(T))
        self.T_cycle, self.last = T, (q_gas, q_fric, q_amb, extra)
        rv = q_gas + q_fric - q_amb
        self.at_T += 1
        tol = _band(q_gas, q_fric, self.tol_W, self.rel_tol)
        imbalance = abs(cycle.mass_balance_rel)
        trusted = imbalance <= self.periodic
        first = self.at_T == 1 and self.dT != 0.0  # a step's first cycle
        # its residual less the heat its film change stored: an estimate of the settled residual
        r_step = rv - self.storage_W(cycle) if first else rv
        # a step's first cycle that closes the balance only by its film's transient has not closed it
        self.closed = abs(rv) <= tol and abs(r_step) <= tol
        if self.at_T == 2 and self.first is not None and abs(self.first - rv) > 0.5 * abs(rv) + tol:
            # a step's first cycle told its second one poorly (a lag the film does not explain): from here
            # on every step waits for its second cycle
            self.two_cycles = True
        self.first = r_step if first else None
        if trusted and not first:
            self.settled.append((T, rv))
        if self.closed:
            return None, True
        if first and (self.two_cycles or imbalance > self.usable):
            # the estimate is used while such estimates have proved good and the cycle is near periodic (a
            # film that grows for many cycles, as on a wall condensing with next to no flow through the
            # machine, is not a step's one-cycle lag)
            return None, False
        if abs(r_step) <= tol:
            return None, False  # closes once settled at this temperature, it seems: see the next cycle
        before = copy.copy(self.root)
        T_next = self.root.add(r_step, trusted)
        if T_next is None:
            # the bracket closed beside the root (a step's estimated residual is not its settled one):
            # start it again from here
            self.root = SecantRoot(T, self.root.T_lo, self.root.T_hi)
            T_next = self.root.add(r_step, trusted)
        if first and not trusted and abs(T_next - T) < 0.5 * abs(self.dT):
            # near the root, where the estimate's error can be as large as the step it asks for (steps
            # that shrink only as fast as that error does): the next cycle at this temperature tells
            self.root = before
            return None, False
        self.steps += 1
        self.at_T, self.dT = 0, T_next - T
        return T_next, False

    def balance(self, result: Any) -> WallBalance | None:
        """The solved wall if the cycles ended on a cycle that closes Eq. (1) (``result``: the solve's)."""
        if not self.closed:
            return None
        q_gas, q_fric, q_amb, extra = self.last
        slope = settled_slope(self.settled, self.T_cycle, q_gas + q_fric - q_amb)
        return WallBalance(self.T_cycle, q_gas, q_fric, q_amb, self.steps + 1, result, extra, slope)


def balance_wall(simulate: Callable[[float, Any], Any], friction_torque_of: Callable[[Any, float], float],
                 machine_data: dict, omega: float, T_guess: float, T_supply: float,
                 T_ambient: float | None = None, latent_J_kg: float = 0.0,
                 slope: float | None = None) -> tuple[float, Any, float, dict]:
    """The API's one call: solve Eq. (1) for a machine and return ``(T_w [K], result, T_f [N m], report)``.

    ``simulate(T_w, warm, on_cycle)`` returns a converged cycle (``heat_J`` per chamber from the wall into
    the fluid [J], ``cycle_rad``, ``p_peak_Pa``) from ``warm``'s end state (None: the cold start), calling
    ``on_cycle`` (if not None) after every cycle as ``solve_cycles`` does, with the wall temperature it
    returns applied to the cycles after: first one such solve (:class:`CycleWallBalance`), then, only if
    its cycles did not close the balance, :func:`solve_wall_balance` from where it stopped.
    ``friction_torque_of(result, T_w)`` is its friction torque [N m] at wall temperature T_w [K]; ``machine_data`` the machine file (its
    ``[wall_balance]``); ``omega`` [rad/s]; ``T_guess``, ``T_supply``,
    ``T_ambient`` [K]; ``latent_J_kg`` the latent heat of the wall film [J/kg] (0 for a dry gas), which
    prices the film a cycle stores or releases (:class:`CycleWallBalance`); ``slope`` [W/K] the balance's
    dr/dT at a nearby case's root (``report["wall_balance_slope_W_K"]`` of a run this one starts from), for
    the first step (:class:`SecantRoot`). The search range is the room
    temperature - 40 K (expanding gas can cool the wall below the room) to max(T_supply, room) + 40 K
    (friction heat), below 600 K (the wall model's range).
    ``report``: ``wall_heat_gas_W``, ``wall_heat_friction_W``, ``wall_heat_ambient_W``,
    ``wall_balance_residual_W``, ``wall_balance_solves`` (the wall temperatures tried),
    ``wall_balance_slope_W_K`` (dr/dT at the root, :func:`settled_slope`; None when the search met no
    settled point for it), ``T_ambient_K``.
    """
    outer = outer_surface(machine_data)
    T_amb = T_AMBIENT_DEFAULT_K if T_ambient is None else float(T_ambient)

    def terms(res, T: float) -> tuple[float, float, float]:
        t_cycle = res.cycle_rad / omega
        T_f = float(friction_torque_of(res, T))
        return float(-np.sum(res.heat_J)) / t_cycle, T_f * omega, T_f

    T_lo = max(T_amb - 40.0, 250.0)
    T_hi = min(max(T_supply, T_amb) + 40.0, WALL_T_MAX_K)

    def ambient(T: float) -> float:
        return float(ambient_loss_W(T, T_amb, outer))

    def storage(cycle) -> float:
        return latent_J_kg * cycle.film_change_kg * omega / cycle.cycle_rad

    coupled = CycleWallBalance(terms, ambient, T_guess, T_lo, T_hi, storage, slope=slope)
    try:
        res = simulate(coupled.T_cycle, None, coupled)
        sol = coupled.balance(res)
    except NoWallRoot:
        # the secant on unsettled cycles ran out of its widened range (their heat is not yet the machine's):
        # left to the solve below, one converged cycle per step, which judges the range on settled cycles
        res, sol = None, None
    if sol is None:
        root = coupled.root
        sol = solve_wall_balance(lambda T, warm: simulate(T, warm, None), terms, ambient,
                                 coupled.T_cycle if res is not None else T_guess, root.T_lo, root.T_hi, warm=res,
                                 slope=slope)
    report = {"wall_heat_gas_W": sol.heat_gas_W, "wall_heat_friction_W": sol.heat_friction_W,
              "wall_heat_ambient_W": sol.heat_ambient_W, "wall_balance_residual_W": sol.residual_W,
              "wall_balance_solves": sol.iterations, "wall_balance_slope_W_K": sol.slope_W_K, "T_ambient_K": T_amb}
    return sol.T_wall_K, sol.result, sol.extra, report
