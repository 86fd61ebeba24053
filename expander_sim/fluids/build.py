"""Build a fluid's property tables from CoolProp (the only module that imports CoolProp).

Reference EOS: CoolProp HEOS backend, Bell, Wronski, Quoilin, Lemort 2014, Ind. Eng. Chem. Res. 53(6)
2498-2508, DOI 10.1021/ie4033999 (water: IAPWS-95, Wagner & Pruss 2002). Saturation states come from
CoolProp's saturation solver (superancillaries in CoolProp >= 7).

Domain (see ``FluidTable`` in kernels.py for the layout). With p_lo = 0.8 p_min, p_hi = 1.1 p_max and
T_lo = T_sat(p_lo):

(rho, u) blocks, ln rho increasing
  0  rho(p_lo, T_max) .. rho_v(T_lo):    vapour, u(rho, T_lo) .. u(rho, T_max)
  A  rho_v(T_lo) .. rho_v(T_dome):       wet u(rho, T_lo) .. u_v(rho)  |  vapour u_v(rho) .. u(rho, T_max)
  dome mode (p_dome = p_hi, e.g. steam):
  Bw rho_v(T_dome) .. rho_l(T_dome):     wet u(rho, T_lo) .. u(rho, T_dome)
  Cw rho_l(T_dome) .. rho_l(T_lo):       wet u(rho, T_lo) .. u_l(rho)
  gas mode (p_dome < p_hi because p_max is high relative to p_crit, e.g. nitrogen):
  B  rho_v(T_dome) .. rho(p_hi, s_A):    vapour, isentrope s_A = s_v(T_dome) .. u(rho, T_max)
     (the isentrope through the top saturated-vapour point stays superheated when compressed, so the
     table never touches the critical region)
(p, s) blocks, ln p increasing
  A  p_lo .. p_dome:  wet s_l(p) .. s_v(p) | vapour s_v(p) .. s(p, T_max)
  B  p_dome .. p_hi:  vapour s_A .. s(p, T_max)              (gas mode only)
Pseudo-pure fluids (Air) have no single-temperature dome: the wet segments are dropped and the dew line
is the lower boundary.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from ..errors import InputError
from .choking import fill_rstar
from .kernels import (B_DX, B_NCOL, B_NSEG, B_PATCH, B_WET, B_X0, FluidTable, PS_H, PS_LNRHO, PS_NQ, PS_T, RU_A, RU_LNP, RU_NQ, RU_S, RU_T,
                      RU_X, SP_NQ, ST_NQ)

#: incremented on every table build; tests use it to prove that a cached load never builds
BUILD_COUNT = 0

N_SAT = 800          # nodes of the 1-D saturation curves
DOME_P_FRACTION = 0.3  # gas mode keeps the dome below this fraction of p_crit (far from the critical point)


def node_t(n: int, wet: int) -> np.ndarray:
    """Normalised segment coordinate t of the n grid nodes across a segment.

    Single-phase segments use t = tau^2 with tau uniform (the kernels interpolate in tau = sqrt(t)):
    the properties curve most just above the saturation line (t -> 0), where this halves the node
    spacing's square. Wet segments are uniform in t (there t is the quality in the (p, s) table).
    """
    tau = np.linspace(0.0, 1.0, n)
    return tau if wet else tau * tau


def _hermite_1d(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(value, derivative) at the nodes of a not-a-knot cubic spline; shape (..., n, 2)."""
    sp = CubicSpline(x, y, axis=-1)
    return np.stack([y, sp(x, 1)], axis=-1)


def _hermite_2d(vals: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """(f, f_x, f_y, f_xy) at the nodes of the tensor-product cubic spline of vals[n_x, n_y].

    Bicubic Hermite evaluation with these derivatives reproduces the tensor spline exactly.
    """
    nx, ny = vals.shape
    x = np.arange(nx) * dx
    y = np.arange(ny) * dy
    fx = CubicSpline(x, vals, axis=0)(x, 1)
    fy = CubicSpline(y, vals, axis=1)(y, 1)
    fxy = CubicSpline(y, fx, axis=1)(y, 1)
    return np.stack([vals, fx, fy, fxy], axis=-1)


class _EOS:
    """Thin wrapper over one CoolProp AbstractState: single-phase evaluations with the phase imposed
    (so that states on or near the saturation line are evaluated by the Helmholtz EOS directly)."""

    def __init__(self, CP, name: str):
        self.CP = CP
        self.AS = CP.AbstractState("HEOS", name)
        self.AS1 = CP.AbstractState("HEOS", name)
        self.AS1.specify_phase(CP.iphase_gas)

    def sat_T(self, T: float, Q: float):
        """(p, v, u, h, s) of the saturated state at T [K], quality Q."""
        A = self.AS
        A.update(self.CP.QT_INPUTS, Q, T)
        return A.p(), 1.0 / A.rhomass(), A.umass(), A.hmass(), A.smass()

    def sat_p(self, p: float, Q: float):
        """(T, v, u, h, s) of the saturated state at p [Pa], quality Q."""
        A = self.AS
        A.update(self.CP.PQ_INPUTS, p, Q)
        return A.T(), 1.0 / A.rhomass(), A.umass(), A.hmass(), A.smass()

    def DT(self, rho: float, T: float):
        """Single-phase (p, u, s, a, cv) at rho [kg/m3], T [K]."""
        A = self.AS1
        A.update(self.CP.DmassT_INPUTS, rho, T)
        return A.p(), A.umass(), A.smass(), A.speed_sound(), A.cvmass()

    def PT(self, p: float, T: float):
        """Single-phase (rho, h, s, cp) at p [Pa], T [K]."""
        A = self.AS1
        A.update(self.CP.PT_INPUTS, p, T)
        return A.rhomass(), A.hmass(), A.smass(), A.cpmass()

    def T_of_rho_u(self, rho: float, u: float, T: float) -> float:
        """Newton on T for u(rho, T) = u (single phase), starting at T."""
        def step(T):
            p, uu, s, a, cv = self.DT(rho, T)
            return (uu - u) / cv
        return _newton_T(step, T)

    def T_of_rho_s(self, rho: float, s: float, T: float) -> float:
        """Newton on T for s(rho, T) = s (single phase)."""
        def step(T):
            p, uu, ss, a, cv = self.DT(rho, T)
            return (ss - s) * T / cv
        return _newton_T(step, T)

    def T_of_p_s(self, p: float, s: float, T: float) -> float:
        """Newton on T for s(p, T) = s (single phase)."""
        def step(T):
            rho, h, ss, cp = self.PT(p, T)
            return (ss - s) * T / cp
        return _newton_T(step, T)


def _newton_T(step, T: float) -> float:
    """T - step(T) repeated until the step is below 1e-12 T (at most 50 times)."""
    for _ in range(50):
        dT = step(T)
        T -= dT
        if abs(dT) < 1e-12 * T:
            break
    return T


class _Sat:
    """Accurate cubic-spline saturation curves vs T (used to place wet-region nodes)."""

    def __init__(self, eos: _EOS, T0: float, T1: float, dome: bool):
        T = np.linspace(T0, T1, N_SAT)
        ql = 0.0 if dome else 1.0
        L = np.array([eos.sat_T(t, ql) for t in T])
        V = np.array([eos.sat_T(t, 1.0) for t in T])
        self.T = T
        # columns: ln p, v_l, v_v, u_l, u_v, s_l, s_v (order of the ST_* indices)
        self.Y = np.array([np.log(V[:, 0]), L[:, 1], V[:, 1], L[:, 2], V[:, 2], L[:, 4], V[:, 4]])
        self.sp = CubicSpline(T, self.Y, axis=1)

    def __call__(self, T, nu: int = 0):
        return self.sp(T, nu)

    def T_of_rho(self, rho: float, side: int) -> float:
        """Saturation temperature where rho_l (side 1) or rho_v (side 2) equals rho."""
        f = lambda t: 1.0 / self.sp(t)[side] - rho
        return brentq(f, self.T[0], self.T[-1], xtol=1e-13, rtol=1e-15)

    def wet_state(self, rho: float, u: np.ndarray, Ta: np.ndarray, Tb: np.ndarray):
        """Wet states at density rho and internal energies u, bracketed by Ta <= T <= Tb.

        Returns (ln p, T, s, a, x); a is the homogeneous-equilibrium sound speed
        a^2 = -v^2 (dp/dT)_sat / (dv/dT)_s along the saturation line.
        """
        v = 1.0 / rho
        lo = np.array(Ta, dtype=float) * np.ones_like(u)
        hi = np.array(Tb, dtype=float) * np.ones_like(u)
        for _ in range(64):  # bisection: robust, and 64 halvings reach machine precision in T
            T = 0.5 * (lo + hi)
            Y = self.sp(T)
            x = (v - Y[1]) / (Y[2] - Y[1])
            f = Y[3] + x * (Y[4] - Y[3]) - u
            up = f > 0.0
            hi = np.where(up, T, hi)
            lo = np.where(up, lo, T)
        T = 0.5 * (lo + hi)
        Y = self.sp(T)
        D = self.sp(T, 1)
        x = (v - Y[1]) / (Y[2] - Y[1])
        s = Y[5] + x * (Y[6] - Y[5])
        p = np.exp(Y[0])
        dpdT = p * D[0]
        dxdT = -(D[5] + x * (D[6] - D[5])) / (Y[6] - Y[5])
        dvdT = D[1] + x * (D[2] - D[1]) + dxdT * (Y[2] - Y[1])
        a = v * np.sqrt(np.maximum(-dpdT / dvdT, 0.0))
        return Y[0], T, s, a, x


def build_table(name: str, ranges: dict, n_grid: int) -> FluidTable:
    """Build the tables of CoolProp fluid ``name`` over ``ranges`` with n_grid x n_grid nodes per patch.

    Args: name: CoolProp name; ranges: p_min, p_max [Pa], T_max [K] (and optionally p_dome_max [Pa]);
    n_grid: nodes per patch side. Returns a FluidTable (r* of the nozzle included). Raises InputError
    for ranges the table layout cannot cover.
    """
    global BUILD_COUNT
    import CoolProp.CoolProp as CP  # only here: importing CoolProp costs seconds

    BUILD_COUNT += 1
    eos = _EOS(CP, name)
    AS = eos.AS
    Tc, pc = AS.T_critical(), AS.p_critical()
    Ttr = AS.Ttriple()
    dome = CP.get_fluid_param_string(name, "pure") == "true"
    p_min, p_max, T_max = float(ranges["p_min"]), float(ranges["p_max"]), float(ranges["T_max"])
    if not (0.0 < p_min < p_max):
        raise InputError("p_min", p_min, f"0 < p_min < p_max = {p_max} Pa")
    p_lo, p_hi = 0.8 * p_min, 1.1 * p_max
    # beyond its equation of state's range CoolProp still returns numbers (extrapolated), not an error
    p_eos, T_eos = AS.pmax(), AS.Tmax()
    if p_hi > p_eos:
        raise InputError("p_max", p_max, f"<= {p_eos / 1.1:.4g} Pa (the table ends at 1.1 p_max, within the range of "
                         f"{name}'s equation of state, {p_eos:.4g} Pa)")
    if T_max > T_eos:
        raise InputError("T_max", T_max, f"<= {T_eos:.6g} K (the range of {name}'s equation of state)")
    try:
        p_tr = eos.sat_T(Ttr, 1.0)[0]
    except ValueError:
        p_tr = 0.0
    allowed = f">= {p_tr / 0.8:.4g} Pa (the table starts at 0.8 p_min, above the triple point of {name})"
    if p_lo <= p_tr:
        raise InputError("p_min", p_min, allowed)
    try:
        T_lo = eos.sat_p(p_lo, 1.0)[0]
    except ValueError:
        raise InputError("p_min", p_min, allowed) from None
    p_dome = min(p_hi, float(ranges.get("p_dome_max", DOME_P_FRACTION * pc)), 0.9 * pc)
    gas_mode = p_dome < p_hi
    if not gas_mode and not dome:
        gas_mode = True  # pseudo-pure: never tabulate "wet" states at all
    T_dome = eos.sat_p(p_dome, 1.0)[0]
    if T_max < T_dome + 5.0:
        raise InputError("T_max", T_max, f"> {T_dome + 5.0:.1f} K (saturation temperature at the top of the "
                         f"dome p = {p_dome:.4g} Pa, plus 5 K)")
    n = int(n_grid)
    sat = _Sat(eos, max(T_lo - 1.0, Ttr), min(T_dome + 1.0, 0.99 * Tc), dome)

    # ---------------- (rho, u) table ----------------
    rho_lo_v = 1.0 / eos.sat_T(T_lo, 1.0)[1]
    rho_min = eos.PT(p_lo, T_max)[0]
    rho_dome_v = 1.0 / eos.sat_T(T_dome, 1.0)[1]
    s_A = eos.sat_T(T_dome, 1.0)[4]
    blocks = []  # (lr0, lr1, [boundary functions of rho], [wet flags of segments])

    def u_T(T):
        return lambda rho, Tg: (eos.DT(rho, T)[1], T)

    def u_wet_T(T):
        _, vl, ul, _, _ = eos.sat_T(T, 0.0)
        _, vv, uv, _, _ = eos.sat_T(T, 1.0)
        return lambda rho, Tg: (ul + (1.0 / rho - vl) / (vv - vl) * (uv - ul), T)

    def u_sat(side):
        def f(rho, Tg):
            T = sat.T_of_rho(rho, side)
            return eos.DT(rho, T)[1] if side == 2 else float(sat(T)[3]), T
        return f

    def u_s(s):
        def f(rho, Tg):
            T = eos.T_of_rho_s(rho, s, Tg)
            return eos.DT(rho, T)[1], T
        return f

    blocks.append((np.log(rho_min), np.log(rho_lo_v), [u_T(T_lo), u_T(T_max)], [0]))
    if dome:
        blocks.append((np.log(rho_lo_v), np.log(rho_dome_v), [u_wet_T(T_lo), u_sat(2), u_T(T_max)], [1, 0]))
    else:
        blocks.append((np.log(rho_lo_v), np.log(rho_dome_v), [u_sat(2), u_T(T_max)], [0]))
    if gas_mode:
        rho_hi = eos.PT(p_hi, eos.T_of_p_s(p_hi, s_A, T_dome * (p_hi / p_dome) ** 0.25))[0]
        blocks.append((np.log(rho_dome_v), np.log(rho_hi), [u_s(s_A), u_T(T_max)], [0]))
    else:
        rho_dome_l = 1.0 / eos.sat_T(T_dome, 0.0)[1]
        rho_lo_l = 1.0 / eos.sat_T(T_lo, 0.0)[1]
        blocks.append((np.log(rho_dome_v), np.log(rho_dome_l), [u_wet_T(T_lo), u_wet_T(T_dome)], [1]))
        blocks.append((np.log(rho_dome_l), np.log(rho_lo_l) - 1e-9, [u_wet_T(T_lo), u_sat(1)], [1]))

    nb = len(blocks)
    ru_blk = np.zeros((nb, B_NCOL))
    ru_blk[:, B_X0] = [b[0] for b in blocks]
    ru_blk[:, B_DX] = [(b[1] - b[0]) / (n - 1) for b in blocks]
    ru_blk[:, B_NSEG] = [len(b[3]) for b in blocks]
    ru_dlr = ru_blk[:, B_DX]
    ru_bnd = np.zeros((nb, 3, n, 2))
    F_list = []
    ts = np.linspace(0.0, 1.0, n)
    for ib, (l0, l1, bfun, wets) in enumerate(blocks):
        lr = np.linspace(l0, l1, n)
        U = np.zeros((len(bfun), n))
        TB = np.zeros((len(bfun), n))
        Tg = T_dome
        for k, f in enumerate(bfun):
            for i in range(n):
                U[k, i], TB[k, i] = f(np.exp(lr[i]), Tg)
                Tg = TB[k, i]
        for k in range(len(bfun)):
            ru_bnd[ib, k] = _hermite_1d(lr, U[k])
        if len(bfun) == 2:  # keep the unused third boundary equal to the top one
            ru_bnd[ib, 2] = ru_bnd[ib, 1]
        for sg, wet in enumerate(wets):
            vals = np.zeros((RU_NQ, n, n))
            for i in range(n):
                rho = np.exp(lr[i])
                ucol = U[sg, i] + node_t(n, wet) * (U[sg + 1, i] - U[sg, i])
                if wet:
                    lnp, T, s, a, x = sat.wet_state(rho, ucol, TB[sg, i] - 1e-6, TB[sg + 1, i] + 1e-6)
                    vals[:, i, :] = [lnp, T, s, a, x]
                else:
                    T = TB[sg, i]
                    for j in range(n):
                        T = eos.T_of_rho_u(rho, ucol[j], T)
                        p, uu, s, a, cv = eos.DT(rho, T)
                        vals[:, i, j] = [np.log(p), T, s, a, -1.0]
            ru_blk[ib, B_PATCH + sg] = len(F_list)
            ru_blk[ib, B_WET + sg] = wet
            F_list.append(np.stack([_hermite_2d(vals[q], ru_dlr[ib], 1.0 / (n - 1)) for q in range(RU_NQ)]))
    ru_F = np.ascontiguousarray(np.stack(F_list))

    # ---------------- (p, s) table ----------------
    pblocks = []
    lpA = np.log(p_dome)
    if dome:
        pblocks.append((np.log(p_lo), lpA, ["sl", "sv", "sT"], [1, 0]))
    else:
        pblocks.append((np.log(p_lo), lpA, ["sv", "sT"], [0]))
    if gas_mode and p_dome < p_hi:
        pblocks.append((lpA, np.log(p_hi), ["sA", "sT"], [0]))
    nbp = len(pblocks)
    ps_blk = np.zeros((nbp, B_NCOL))
    ps_blk[:, B_X0] = [b[0] for b in pblocks]
    ps_blk[:, B_DX] = [(b[1] - b[0]) / (n - 1) for b in pblocks]
    ps_blk[:, B_NSEG] = [len(b[3]) for b in pblocks]
    ps_dlp = ps_blk[:, B_DX]
    ps_bnd = np.zeros((nbp, 3, n, 2))
    PF_list = []
    for ib, (l0, l1, bnames, wets) in enumerate(pblocks):
        lp = np.linspace(l0, l1, n)
        S = np.zeros((len(bnames), n))
        TB = np.zeros((len(bnames), n))
        satrow = []
        for i in range(n):
            p = np.exp(lp[i])
            if ib == 0:
                L = eos.sat_p(p, 0.0) if dome else None
                V = eos.sat_p(p, 1.0)
                satrow.append((L, V))
            for k, nm in enumerate(bnames):
                if nm == "sl":
                    S[k, i], TB[k, i] = L[4], L[0]
                elif nm == "sv":
                    S[k, i], TB[k, i] = V[4], V[0]
                elif nm == "sT":
                    S[k, i], TB[k, i] = eos.PT(p, T_max)[2], T_max
                else:
                    TB[k, i] = eos.T_of_p_s(p, s_A, TB[k, i - 1] if i else T_dome)
                    S[k, i] = s_A
        for k in range(len(bnames)):
            ps_bnd[ib, k] = _hermite_1d(lp, S[k])
        if len(bnames) == 2:
            ps_bnd[ib, 2] = ps_bnd[ib, 1]
        for sg, wet in enumerate(wets):
            vals = np.zeros((PS_NQ, n, n))
            for i in range(n):
                p = np.exp(lp[i])
                scol = S[sg, i] + node_t(n, wet) * (S[sg + 1, i] - S[sg, i])
                if wet:
                    L, V = satrow[i]
                    v = L[1] + ts * (V[1] - L[1])
                    vals[PS_LNRHO, i] = -np.log(v)
                    vals[PS_H, i] = L[3] + ts * (V[3] - L[3])
                    vals[PS_T, i] = V[0]
                else:
                    T = TB[sg, i]
                    for j in range(n):
                        T = eos.T_of_p_s(p, scol[j], T)
                        rho, h, s, cp = eos.PT(p, T)
                        vals[:3, i, j] = [np.log(rho), h, T]
            ps_blk[ib, B_PATCH + sg] = len(PF_list)
            ps_blk[ib, B_WET + sg] = wet
            PF_list.append(np.stack([_hermite_2d(vals[q], ps_dlp[ib], 1.0 / (n - 1)) for q in range(PS_NQ)]))
    ps_F = np.ascontiguousarray(np.stack(PF_list))

    # ---------------- 1-D saturation curves ----------------
    lp_s = np.linspace(np.log(p_lo) - 0.02, min(np.log(p_dome) + 0.02, np.log(0.95 * pc)), N_SAT)
    L = np.array([eos.sat_p(np.exp(q), 0.0 if dome else 1.0) for q in lp_s])
    V = np.array([eos.sat_p(np.exp(q), 1.0) for q in lp_s])
    # SP order: T, v_l, v_v, h_l, h_v, s_l, s_v
    sp_F = _hermite_1d(lp_s, np.array([V[:, 0], L[:, 1], V[:, 1], L[:, 3], V[:, 3], L[:, 4], V[:, 4]]))
    st_F = _hermite_1d(sat.T, sat.Y)
    assert sp_F.shape[0] == SP_NQ and st_F.shape[0] == ST_NQ

    tab = FluidTable(
        ru_blk=ru_blk, ru_bnd=ru_bnd, ru_F=ru_F, ru_lrmax=float(blocks[-1][1]),
        ps_blk=ps_blk, ps_bnd=ps_bnd, ps_F=ps_F, ps_lpmax=float(pblocks[-1][1]),
        sp_x0=float(lp_s[0]), sp_dx=float(lp_s[1] - lp_s[0]), sp_F=np.ascontiguousarray(sp_F),
        st_x0=float(sat.T[0]), st_dx=float(sat.T[1] - sat.T[0]), st_F=np.ascontiguousarray(st_F),
        has_dome=int(dome), p_lo=float(p_lo), p_hi=float(p_hi), p_dome=float(p_dome), T_lo=float(T_lo),
        T_dome=float(T_dome), T_max=float(T_max), s_A=float(s_A), T_crit=float(Tc), p_crit=float(pc))
    fill_rstar(tab, node_t, _hermite_2d)
    return tab
