"""The Fluid object: vectorised, range-checked access to one fluid's tables (no CoolProp here)."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import InputError
from .kernels import (B_DX, B_NSEG, B_X0, FluidTable, _curve3, _hweights, _locate, props_rho_u, ps_all_called,
                      psat_of_T, sat_of_p)


@njit(cache=True, fastmath=False)
def _props_vec(tab, rho, u):
    n = rho.shape[0]
    out = np.empty((6, n))
    stat = np.zeros(n, dtype=np.int64)
    for k in range(n):
        p, T, x, h, s, a, st = props_rho_u(tab, rho[k], u[k])
        out[0, k] = p
        out[1, k] = T
        out[2, k] = x
        out[3, k] = h
        out[4, k] = s
        out[5, k] = a
        stat[k] = st
    return out, stat


@njit(cache=True, fastmath=False)
def _ps_vec(tab, p, s):
    n = p.shape[0]
    out = np.empty((4, n))
    stat = np.zeros(n, dtype=np.int64)
    for k in range(n):
        rho, h, T, x, rs, st = ps_all_called(tab, p[k], s[k])
        out[0, k] = rho
        out[1, k] = h
        out[2, k] = T
        out[3, k] = x
        stat[k] = st
    return out, stat


@njit(cache=True, fastmath=False)
def _s_bounds(tab, lp, whole):
    """Entropy range [J/kg/K] at ln p (lp inside) of the (p, s) table's single-phase segment, or with
    ``whole`` of the whole table (from its first boundary: the liquid line where it has a wet segment)."""
    n = tab.ps_F.shape[2]
    blk = tab.ps_blk
    nb = blk.shape[0]
    b = 0
    while b < nb - 1 and lp >= blk[b + 1, B_X0]:
        b += 1
    i, tx = _locate(lp, blk[b, B_X0], blk[b, B_DX], n)
    w0, w1, d0, d1 = _hweights(tx, blk[b, B_DX])
    ns = int(blk[b, B_NSEG])
    return (_curve3(tab.ps_bnd, b, 0 if whole else ns - 1, i, w0, w1, d0, d1),
            _curve3(tab.ps_bnd, b, ns, i, w0, w1, d0, d1))


@njit(cache=True, fastmath=False)
def _state_pT_vec(tab, p, T):
    """Single-phase states from (p, T) (:func:`_state_pT_one` for each)."""
    n = p.shape[0]
    out = np.empty((4, n))
    stat = np.zeros(n, dtype=np.int64)
    for k in range(n):
        out[0, k], out[1, k], out[2, k], out[3, k], stat[k] = _state_pT_one(tab, p[k], T[k])
    return out, stat


@njit(cache=True, fastmath=False)
def _bisect_s(tab, p, a, b, target, by_h):
    """The entropy in [a, b] [J/kg/K] at which the (p, s) table's temperature (``by_h`` False) or enthalpy (True)
    reaches ``target``, both rising with s at fixed p [Pa], by bisection to 1e-13 of s."""
    for _ in range(200):
        m = 0.5 * (a + b)
        r = ps_all_called(tab, p, m)
        if (r[1] if by_h else r[2]) > target:
            b = m
        else:
            a = m
        if b - a <= 1e-13 * abs(b) + 1e-14:
            break
    return 0.5 * (a + b)


@njit(cache=True, fastmath=False)
def _state_pT_one(tab, p, T):
    """One single-phase state from (p, T) by bisection in s on the (p, s) table (T(p, s) is monotone):
    (rho [kg/m3], u [J/kg], h [J/kg], s [J/kg/K], status 0, or 1 outside the table)."""
    st = 0
    if not (p >= tab.p_lo and p <= tab.p_hi):
        st = 1
    pk = min(max(p, tab.p_lo), tab.p_hi) if st == 0 else tab.p_lo
    lp = np.log(pk)
    s_lo, s_hi = _s_bounds(tab, lp, False)
    T_lo = ps_all_called(tab, pk, s_lo)[2]
    T_hi = ps_all_called(tab, pk, s_hi)[2]
    Tk = T
    # tolerate round-off at the saturation line / T_max
    if not (Tk >= T_lo - 1e-9 * T_lo and Tk <= T_hi + 1e-9 * T_hi):
        st = 1
        Tk = T_lo
    s = _bisect_s(tab, pk, s_lo, s_hi, Tk, False)
    rho, h, TT, x, rs, st2 = ps_all_called(tab, pk, s)
    return rho, h - pk / rho, h, s, st


@njit(cache=True, fastmath=False)
def _T_ph_one(tab, p, h):
    """Single-phase (vapour or gas) temperature [K] from (p [Pa], h [J/kg]) by bisection in s on the (p, s) table
    (h(p, s) is monotone in s at fixed p): (T, status 0, or 1 when h lies outside the table's single-phase
    enthalpies at p or p outside its pressures)."""
    if not (p >= tab.p_lo and p <= tab.p_hi):
        return np.nan, 1
    s_lo, s_hi = _s_bounds(tab, np.log(p), False)
    if not (h >= ps_all_called(tab, p, s_lo)[1] and h <= ps_all_called(tab, p, s_hi)[1]):
        return np.nan, 1
    return ps_all_called(tab, p, _bisect_s(tab, p, s_lo, s_hi, h, True))[2], 0


@njit(cache=True, fastmath=False)
def _sat_p_vec(tab, p):
    n = p.shape[0]
    out = np.empty((7, n))
    for k in range(n):
        T, vl, vv, hl, hv, sl, sv, st = sat_of_p(tab, p[k])
        out[0, k] = T
        out[1, k] = vl
        out[2, k] = vv
        out[3, k] = hl
        out[4, k] = hv
        out[5, k] = sl
        out[6, k] = sv
    return out


@njit(cache=True, fastmath=False)
def _h_sat_T(tab, T, x):
    """(p_sat(T) [Pa], h [J/kg] at quality x on the dome at that pressure): :meth:`Fluid.h_saturated`'s numbers."""
    p = psat_of_T(tab, T)[0]
    Ts, vl, vv, hl, hv, sl, sv, st = sat_of_p(tab, p)
    return p, hl + x * (hv - hl)


@njit(cache=True, fastmath=False)
def _psat_vec(tab, T):
    n = T.shape[0]
    out = np.empty(n)
    for k in range(n):
        out[k] = psat_of_T(tab, T[k])[0]
    return out


def _arrays(names: tuple[str, ...], *args):
    """Broadcast inputs to float64 arrays; returns the flat contiguous arrays and the common shape. ``names``
    name the arguments in the InputError for anything but real numbers (True/False, text, complex, objects)
    and for shapes that do not broadcast."""
    conv = []
    for name, a in zip(names, args):
        arr = np.asarray(a)
        if arr.dtype.kind not in "iuf":
            shown = a if arr.ndim == 0 else f"an array of {arr.dtype}"
            raise InputError(name, shown, "a real number or an array of real numbers")
        conv.append(arr.astype(float, copy=False))
    try:
        arrs = np.broadcast_arrays(*conv)
    except ValueError:
        raise InputError(", ".join(names), " and ".join(f"shape {c.shape}" for c in conv),
                         "arrays of one shape, or scalars (numpy broadcasting)") from None
    shape = arrs[0].shape
    return [np.ascontiguousarray(a).ravel() for a in arrs], shape


def _scalar(name: str, v) -> float:
    """One finite real number (a 0-d array or numpy scalar too) as a float, else the InputError naming it."""
    (a,), shape = _arrays((name,), v)
    if shape != () or not np.isfinite(a[0]):
        raise InputError(name, v if shape == () else f"an array of shape {shape}", "one finite real number")
    return float(a[0])


class Fluid:
    """Real-fluid properties of one fluid from its tables (CoolProp HEOS reference, Bell et al. 2014,
    DOI 10.1021/ie4033999; IAPWS-95 for water). Build with :func:`expander_sim.fluids.get_fluid`.

    Attributes: name (CoolProp name), ranges (requested p_min, p_max [Pa], T_max [K], n_grid), limits
    (what the table covers), table (FluidTable for the Numba kernels).
    """

    def __init__(self, name: str, ranges: dict, table: FluidTable):
        self.name = name
        self.ranges = dict(ranges)
        self.table = table
        t = table
        self.limits = {
            "rho_min": float(np.exp(t.ru_blk[0, 0])), "rho_max": float(np.exp(t.ru_lrmax)),
            "p_lo": t.p_lo, "p_hi": t.p_hi, "p_sat_max": t.p_dome, "T_sat_min": t.T_lo,
            "T_sat_max": t.T_dome, "T_max": t.T_max, "has_dome": bool(t.has_dome),
        }

    def __repr__(self) -> str:
        return f"Fluid({self.name!r}, {self.ranges})"

    # ---- errors -------------------------------------------------------------------------------
    def _table_desc(self) -> str:
        L = self.limits
        return (f"a state inside the {self.name} table (rho {L['rho_min']:.4g}..{L['rho_max']:.4g} kg/m3, "
                f"p {L['p_lo']:.4g}..{L['p_hi']:.4g} Pa, T <= {L['T_max']:.5g} K, saturated/wet only "
                f"for {L['T_sat_min']:.5g}..{L['T_sat_max']:.5g} K)")

    def _check(self, stat, field: str, names, values) -> None:
        bad = np.flatnonzero(stat)
        if bad.size:
            k = bad[0]
            val = ", ".join(f"{n}={v[k]:.6g}" for n, v in zip(names, values))
            raise InputError(field, val, self._table_desc())

    # ---- (rho, u) -----------------------------------------------------------------------------
    def props(self, rho, u) -> dict:
        """All properties from density rho [kg/m3] and internal energy u [J/kg] (arrays).

        Returns dict p [Pa], T [K], x [-] (NaN single phase), h [J/kg], s [J/kg/K], a [m/s] (HEM sound
        speed when wet). Raises InputError outside the table.
        """
        (r, uu), shape = _arrays(("rho", "u"), rho, u)
        out, stat = _props_vec(self.table, r, uu)
        self._check(stat, "state (rho, u)", ("rho", "u"), (r, uu))
        d = {k: out[q].reshape(shape) for q, k in enumerate(("p", "T", "x", "h", "s", "a"))}
        d["x"] = np.where(d["x"] < 0.0, np.nan, d["x"])
        return d

    def pTx(self, rho, u):
        """Pressure [Pa], temperature [K] and quality [-] (NaN outside the wet region) from density
        [kg/m3] and specific internal energy [J/kg] arrays. Raises InputError outside the table."""
        d = self.props(rho, u)
        return d["p"], d["T"], d["x"]

    # ---- (p, s) -------------------------------------------------------------------------------
    def _ps(self, p, s):
        (pp, ss), shape = _arrays(("p", "s"), p, s)
        out, stat = _ps_vec(self.table, pp, ss)
        self._check(stat, "state (p, s)", ("p", "s"), (pp, ss))
        return out, shape

    def h_ps(self, p, s):
        """Enthalpy [J/kg] from pressure [Pa] and entropy [J/kg/K] (isentropic expansions; HEM if wet)."""
        out, shape = self._ps(p, s)
        return out[1].reshape(shape)

    def rho_ps(self, p, s):
        """Density [kg/m3] from pressure [Pa] and entropy [J/kg/K]."""
        out, shape = self._ps(p, s)
        return out[0].reshape(shape)

    def state_ps(self, p, s) -> dict:
        """rho [kg/m3], h [J/kg], u [J/kg], T [K], x [-] (NaN single phase) from p [Pa], s [J/kg/K]."""
        out, shape = self._ps(p, s)
        (pp, _), _ = _arrays(("p", "s"), p, s)
        x = out[3].reshape(shape)
        return {"rho": out[0].reshape(shape), "h": out[1].reshape(shape),
                "u": (out[1] - pp / out[0]).reshape(shape), "T": out[2].reshape(shape),
                "x": np.where(x < 0.0, np.nan, x)}

    # ---- (p, T), saturation --------------------------------------------------------------------
    def state_pT(self, p, T) -> dict:
        """Single-phase state from pressure [Pa] and temperature [K], from the tables (no CoolProp).

        Returns dict rho [kg/m3], u [J/kg], h [J/kg], s [J/kg/K]. Raises InputError for wet/liquid
        states or states outside the table.
        """
        (pp, TT), shape = _arrays(("p", "T"), p, T)
        out, stat = _state_pT_vec(self.table, pp, TT)
        self._check(stat, "state (p, T)", ("p", "T"), (pp, TT))
        return {k: out[q].reshape(shape) for q, k in enumerate(("rho", "u", "h", "s"))}

    def h_pT(self, p: float, T: float) -> float:
        """Enthalpy [J/kg] of one single-phase state (p [Pa], T [K]): :meth:`state_pT`'s, without its array
        handling (for a caller that needs one number, many times). Raises InputError as state_pT does. The inverse,
        T from (p, h), is :meth:`T_ph`."""
        if type(p) is float and type(T) is float:  # noqa: E721 - the common call: no conversions (20 us of 25)
            h, st = _state_pT_one(self.table, p, T)[2::2]
            if not st:
                return float(h)
        if np.ndim(p) or np.ndim(T):
            raise InputError("p, T", f"shape {np.shape(p)} and {np.shape(T)}", "two scalars (state_pT takes arrays)")
        (pp, TT), _ = _arrays(("p", "T"), p, T)
        out, stat = _state_pT_vec(self.table, pp, TT)
        if stat[0]:
            self._check(stat, "state (p, T)", ("p", "T"), (pp, TT))
        return float(out[2, 0])

    def T_ph(self, p: float, h: float) -> float | None:
        """Temperature [K] of the single-phase (vapour or gas) state at pressure p [Pa] and enthalpy h [J/kg],
        from the tables; None when no single-phase state of the table has them (wet, or beyond T_max)."""
        T, st = _T_ph_one(self.table, _scalar("p", p), _scalar("h", h))
        return None if st else float(T)

    def T_single_phase_min(self, p: float) -> float:
        """Lowest single-phase (vapour or gas) temperature [K] of the table at pressure p [Pa] (the dew
        line, or in gas-mode tables above the tabulated dome the isentrope through its top): the bound
        state_pT checks. InputError if p is outside the table."""
        t = self.table
        p = _scalar("p", p)
        if not (t.p_lo <= p <= t.p_hi):
            raise InputError("p", p, f"in [{t.p_lo:.6g}, {t.p_hi:.6g}] Pa")
        s_lo, _ = _s_bounds(t, float(np.log(p)), False)
        return float(ps_all_called(t, float(p), s_lo)[2])

    def s_range(self, p: float) -> tuple[float, float]:
        """Entropy range [J/kg/K] the (p, s) table covers at pressure p [Pa], clamped into the table's
        pressures: from the liquid line where the wet region is tabulated (a blend tabulated as vapour
        only, like R404A, from its dew line) to T_max."""
        t = self.table
        p = _scalar("p", p)
        if not p > 0.0:
            raise InputError("p", p, "a pressure > 0 Pa")
        lo, hi = _s_bounds(t, float(np.log(min(max(p, t.p_lo), t.p_hi))), True)
        return float(lo), float(hi)

    def _check_dome_p(self, pp) -> None:
        t = self.table
        bad = ~((pp >= t.p_lo * (1 - 1e-12)) & (pp <= t.p_dome * (1 + 1e-12)))
        if np.any(bad) or not t.has_dome:
            v = float(pp[bad][0]) if np.any(bad) else (float(pp[0]) if pp.size else "an empty array")
            raise InputError("p", v, f"a saturation pressure of {self.name} in "
                             f"[{t.p_lo:.6g}, {t.p_dome:.6g}] Pa" + ("" if t.has_dome else " (no dome tabulated)"))

    def state_px(self, p, x) -> dict:
        """Saturated/wet state from pressure [Pa] and quality x [-] in [0, 1].

        Returns dict rho [kg/m3], u, h [J/kg], s [J/kg/K], T [K] (homogeneous equilibrium mixture).
        """
        (pp, xx), shape = _arrays(("p", "x"), p, x)
        self._check_dome_p(pp)
        if not np.all((xx >= 0.0) & (xx <= 1.0)):
            raise InputError("x", float(xx[~((xx >= 0.0) & (xx <= 1.0))][0]), "a quality in [0, 1]")
        T, vl, vv, hl, hv, sl, sv = _sat_p_vec(self.table, pp)
        v = vl + xx * (vv - vl)
        h = hl + xx * (hv - hl)
        return {"rho": (1.0 / v).reshape(shape), "u": (h - pp * v).reshape(shape), "h": h.reshape(shape),
                "s": (sl + xx * (sv - sl)).reshape(shape), "T": T.reshape(shape)}

    def h_saturated(self, T: float, x: float) -> float:
        """Enthalpy [J/kg] at quality x [-] on the saturation line at temperature T [K], one scalar:
        ``state_px(p_sat(T), x)["h"]``, the same number without their array handling (a wall heat balance asks
        for it at every wall temperature it tries). Raises InputError as they do."""
        t = self.table
        if (type(T) is float and type(x) is float and t.has_dome and 0.0 <= x <= 1.0  # noqa: E721
                and t.T_lo * (1 - 1e-12) <= T <= t.T_dome * (1 + 1e-12)):
            p, h = _h_sat_T(t, T, x)
            if t.p_lo * (1 - 1e-12) <= p <= t.p_dome * (1 + 1e-12):
                return float(h)
        return float(np.asarray(self.state_px(float(np.asarray(self.p_sat(T))), x)["h"]))

    def T_sat(self, p):
        """Saturation (dew, for pseudo-pure fluids) temperature [K] at pressure p [Pa]."""
        (pp,), shape = _arrays(("p",), p)
        t = self.table
        bad = ~((pp >= t.p_lo * (1 - 1e-12)) & (pp <= t.p_dome * (1 + 1e-12)))
        if np.any(bad):
            raise InputError("p", float(pp[bad][0]), f"in [{t.p_lo:.6g}, {t.p_dome:.6g}] Pa")
        return _sat_p_vec(t, pp)[0].reshape(shape)

    def p_sat(self, T):
        """Saturation (dew, for pseudo-pure fluids) pressure [Pa] at temperature T [K]."""
        (TT,), shape = _arrays(("T",), T)
        t = self.table
        bad = ~((TT >= t.T_lo * (1 - 1e-12)) & (TT <= t.T_dome * (1 + 1e-12)))
        if np.any(bad):
            raise InputError("T", float(TT[bad][0]), f"in [{t.T_lo:.6g}, {t.T_dome:.6g}] K")
        return _psat_vec(t, TT).reshape(shape)
