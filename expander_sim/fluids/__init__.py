"""Real-fluid property tables: ``get_fluid(name, **ranges) -> Fluid``.

Tables are built once from CoolProp's HEOS backend (Bell et al. 2014, Ind. Eng. Chem. Res. 53(6)
2498-2508, DOI 10.1021/ie4033999; IAPWS-95 for water), cached on disk, and interpolated by the Numba
kernels of :mod:`expander_sim.fluids.kernels`. Importing this package does not import CoolProp.
"""
from __future__ import annotations

import math
import sys
import time
import warnings

from ..errors import InputError
from ..parameter import is_number
from . import cache
from .constants import constants
from .fluid import Fluid, _state_pT_vec
from .kernels import FluidTable, props_p_s, props_rho_u
from .names import COOLPROP_ALIASES, COOLPROP_NAMES

__all__ = ["get_fluid", "Fluid", "FluidTable", "props_rho_u", "props_p_s", "N_GRID"]

#: nodes per side of every table patch
N_GRID = 100
#: CPU time of one table build at N_GRID on this project's reference 2-core machine (steam: 17 s) [s];
#: the first-run notice scales it with the node count
BUILD_ESTIMATE_S = 20.0
#: compile time of the property kernels a run needs first (Fluid's vector kernels), same machine [s]
PROPERTY_COMPILE_ESTIMATE_S = 10.0

_ALIASES = {"steam": "Water", "water": "Water", "nitrogen": "Nitrogen", "n2": "Nitrogen", "air": "Air"}
_RANGE_KEYS = ("p_min", "p_max", "T_max", "p_dome_max", "n_grid")
_MEMORY: dict = {}
_compile_announced = False  # the property kernels' first-run compile announced in this process
#: called (no arguments) before a table is built: a table build means a first run, and the solver uses
#: the build's time to compile its kernels in another process (expander_sim.solver.first_run)
TABLE_BUILD_HOOKS: list = []


def default_ranges(name: str) -> dict:
    """Default table ranges of CoolProp fluid ``name``: p_min, p_max [Pa], T_max [K] (and p_dome_max [Pa]).

    Water: 0.3-40 bar, 500 C (dome tabulated up to 44 bar). Gas-like fluids (see
    :func:`condensable`): 0.2-40 bar, 800 K with the dome kept below 0.3 p_crit (gas or steam trapped in a
    clearance and recompressed adiabatically from the exhaust to 7-10 bar reaches 550-650 K, above the
    350 C of the supply range). Condensable fluids (ORC fluids, CO2) start as saturated vapour, so the
    dome is tabulated over the whole table: p_max = min(40 bar, 0.7 p_crit / 1.1): the table reaches
    1.1 p_max and stays below 0.7 p_crit, because closer to the critical point the wet patches of 100
    nodes miss the 1e-6 quality rule of tests/test_fluids_accuracy.py (R245fa, R134a, toluene exceed it
    from 0.74-0.78 p_crit in a table built to 0.8 p_crit). Every
    table starts above the triple point (p_min >= 1.3 p_triple: the table reaches down to 0.8 p_min) and
    ends at the equation of state's T_max if that is below 800 K.
    """
    if name == "Water":
        return {"p_min": 0.3e5, "p_max": 40e5, "T_max": 773.15}
    c = constants(name)
    p_min = max(0.2e5, math.ceil(1.3 * c.p_triple / 1e4) * 1e4)
    T_max = float(min(800.0, c.T_max_eos))
    if not condensable(name):
        return {"p_min": p_min, "p_max": 40e5, "T_max": T_max}
    p_max = min(40e5, math.floor(0.7 * c.p_crit / 1.1 / 1e4) * 1e4)
    return {"p_min": p_min, "p_max": p_max, "T_max": T_max, "p_dome_max": 1.1 * p_max}


def condensable(name: str) -> bool:
    """True if CoolProp fluid ``name`` has a single-temperature saturation dome reaching above the gas
    supply temperature (T_crit > T_GAS_DEFAULT_K): ORC fluids, water, CO2. Nitrogen, air, argon, helium
    cannot be condensed at room temperature and are supplied as gases."""
    from .supply import T_GAS_DEFAULT_K  # the supply module owns the default; it imports this package

    c = constants(name)
    return c.pure and c.T_crit > T_GAS_DEFAULT_K


def resolve_name(name: str) -> str:
    """CoolProp name of a fluid name or alias (case-insensitive); InputError if unknown."""
    key = str(name).strip().lower()
    if key in _ALIASES:
        return _ALIASES[key]
    for n in COOLPROP_NAMES:
        if n.lower() == key:
            return n
    if key in COOLPROP_ALIASES:
        return COOLPROP_ALIASES[key]
    raise InputError("fluid", name, "one of steam, water, nitrogen, n2, air or a CoolProp fluid name: "
                     + ", ".join(COOLPROP_NAMES))


def get_fluid(name: str, **ranges) -> Fluid:
    """Fluid with tabulated real-fluid properties.

    Args: name: CoolProp fluid name or alias (steam/water, nitrogen/n2, air), case-insensitive.
    ranges: optional p_min, p_max [Pa], T_max [K], p_dome_max [Pa] (highest tabulated saturation
    pressure in gas mode), n_grid (nodes per patch side). Defaults: water 0.3-40 bar, T <= 773.15 K;
    others 0.2-40 bar, T <= 500 K. Returns a Fluid, cached in memory and on disk (EXPSIM_CACHE or
    ~/.cache/expsim). CoolProp is imported only when a table has to be built.
    """
    cp_name = resolve_name(name)
    full = default_ranges(cp_name)
    full["n_grid"] = N_GRID
    for k, v in ranges.items():
        if k not in _RANGE_KEYS:
            raise InputError("range", k, "one of " + ", ".join(_RANGE_KEYS))
        if not (is_number(v) and v > 0.0):  # True is not 1 Pa, nor "1e5" a number
            raise InputError(k, v, "a positive finite number (SI units)")
        if k == "n_grid" and not float(v).is_integer():  # 7.9 nodes is not 7
            raise InputError(k, v, "an integer in [8, 1000]")
        full[k] = float(v)
    full["n_grid"] = int(full["n_grid"])
    if not 8 <= full["n_grid"] <= 1000:
        raise InputError("n_grid", full["n_grid"], "an integer in [8, 1000]")
    mkey = (cp_name, tuple(sorted(full.items())))
    fl = _MEMORY.get(mkey)
    if fl is not None:
        return fl
    path = cache.cache_path(cp_name, full)
    tab = cache.load(path) if path.exists() else None
    if tab is None:
        from .build import build_table  # scipy + CoolProp: only when a table must be built

        for hook in TABLE_BUILD_HOOKS:
            hook()
        est = BUILD_ESTIMATE_S * (full["n_grid"] / N_GRID) ** 2
        print(f"expsim: building the {cp_name} property table from CoolProp (once per fluid and ranges, "
              f"about {est:.0f} s; cached in {path.parent})...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            tab = build_table(cp_name, full, full["n_grid"])
        except (InputError, ValueError) as e:
            if ranges and isinstance(e, InputError):  # the caller's own ranges: their field names are the caller's
                raise
            if ranges:  # CoolProp's own refusal of the caller's ranges (p_max = 1e300 Pa: a negative density)
                given = ", ".join(f"{k}={full[k]:.6g}" for k in ranges)
                raise InputError("ranges", given, f"ranges CoolProp can tabulate {cp_name} over (it fails: "
                                 f"{str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
            # default ranges: the user typed only the fluid name, so name the fluid and the reason
            raise InputError("fluid", name, f"a fluid whose property table can be built over "
                             f"{full['p_min'] / 1e5:.4g}-{full['p_max'] / 1e5:.4g} bar, up to {full['T_max']:.5g} K; "
                             f"{cp_name} fails: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
        print(f"expsim: built the {cp_name} property table in {time.perf_counter() - t0:.0f} s",
              file=sys.stderr, flush=True)
        try:
            cache.save(path, tab)
        except OSError as e:  # a read-only cache must not stop a run
            warnings.warn(f"expsim: could not write property cache {path}: {e}")
    global _compile_announced
    if not _compile_announced and cache.needs_compile(_state_pT_vec):
        _compile_announced = True  # one notice: the kernels compile once per process, not once per fluid
        print(f"expsim: compiling the property kernels (first run after install only, about "
              f"{PROPERTY_COMPILE_ESTIMATE_S:.0f} s; cached afterwards)", file=sys.stderr, flush=True)
    fl = Fluid(cp_name, full, tab)
    _MEMORY[mkey] = fl
    return fl
