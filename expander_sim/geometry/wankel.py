"""Wankel (rotary) kernels: epitrochoid housing, the three chamber volumes, ports and flank torque.

Conventions (shaft angle ``theta`` [rad] of the eccentric shaft; the rotor turns at theta/3):

* Housing (fixed frame): the epitrochoid P(beta) = e (cos 3 beta, sin 3 beta) + R (cos beta, sin beta),
  major axis along x, minor axis along y; e eccentricity [m], R generating radius [m], K = R/e, B rotor
  (axial) width [m]. Apex j of the rotor sits at P(beta_j) with beta_j = theta/3 + 2 pi j/3.
* theta = 0 is the thesis's reference position (Figure 4-2: tip a at 0 deg, b at 120 deg, c at 240 deg).
  The rotor turns anti-clockwise; chamber 1 leads chamber 2, which leads chamber 3 (thesis 3.2.1).
  Chamber k = 0, 1, 2 (thesis chambers 1, 2, 3) lies between its trailing apex at
  beta = theta/3 - 2 pi k/3 and its leading apex 2 pi/3 further on.
* Chamber volume (thesis Eq. 4.2, constants restored, alpha = shaft angle):
      V_k = V_min + (V_d/2) (1 - sin(2 theta/3 + pi/6 - 4 pi k/3)),   V_d = 3 sqrt(3) e R B.
  The volume oscillates with 2/3 of the shaft angle: period 540 shaft deg = half a rotor turn, so each
  chamber expands twice per rotor turn (hence two inlet and two exhaust ports) and the chambers are
  360 shaft deg (1/3 rotor turn) apart. Chamber k is at TDC (minimum volume, centred on the minor axis)
  at theta = 90 + 360 k (mod 540) shaft deg.
* V_min (thesis Eq. 4.1, constants restored) is the clearance of the theoretical inner-envelope rotor
  flank, no recess:
      V_min = B e^2 [pi/3 + 2 sqrt(K^2 - 9) + (2 K^2/9 + 4) asin(3/K) - (3 sqrt(3)/2) K].
  Checked in tests against a numerical envelope of the housing (agreement to 1e-5 relative).

References: K. Yamamoto, *Rotary Engine*, Toyo Kogyo 1981, ch. 2 (epitrochoid, inner envelope,
chamber volume); R. F. Ansdale, *The Wankel RC Engine*, Iliffe 1968; thesis Eqs. 3.2, 4.1, 4.2.
The chamber area formula used here (derived with Green's theorem on the housing arc and the apex chord):
    A_chord(beta_t) = pi e^2 + pi R^2/3 - sqrt(3) R^2/4 + (3 sqrt(3)/2) e R cos(2 beta_t + 2 pi/3),
minus the constant area between chord and flank.
"""
from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np

SQRT3 = np.sqrt(3.0)


def generating_radius(V_d: float, e: float, B: float) -> float:
    """R [m] from the chamber displacement V_d = 3 sqrt(3) e R B [m3], e [m], B [m] (Yamamoto 1981)."""
    return V_d / (3.0 * SQRT3 * e * B)


def displacement(e: float, R: float, B: float) -> float:
    """Swept volume of one chamber V_max - V_min = 3 sqrt(3) e R B [m3]."""
    return 3.0 * SQRT3 * e * R * B


def v_min(e: float, R: float, B: float) -> float:
    """Minimum chamber volume [m3] of the theoretical (inner-envelope) rotor, thesis Eq. 4.1 restored."""
    K = R / e
    if K <= 3.0:
        raise ValueError("K = R/e must exceed 3 for an epitrochoid with an inner envelope")
    br = (np.pi / 3.0 + 2.0 * np.sqrt(K * K - 9.0) + (2.0 * K * K / 9.0 + 4.0) * np.arcsin(3.0 / K)
          - 1.5 * SQRT3 * K)
    return B * e * e * br


def flank_segment_area(e: float, R: float) -> float:
    """Area [m2] between an envelope rotor flank and the chord of its two apexes (constant)."""
    K = R / e
    a_chord_min = e * e * (np.pi + np.pi * K * K / 3.0 - SQRT3 * K * K / 4.0 - 1.5 * SQRT3 * K)
    return a_chord_min - v_min(e, R, 1.0)


def housing_xy(beta, e: float, R: float):
    """Epitrochoid point(s) (x, y) [m] at parameter beta [rad]."""
    b = np.asarray(beta, dtype=float)
    return e * np.cos(3 * b) + R * np.cos(b), e * np.sin(3 * b) + R * np.sin(b)


def _arc_integrand(beta, e, R):
    return np.sqrt(9 * e * e + R * R + 6 * e * R * np.cos(2 * beta))


@lru_cache(maxsize=32)
def _arc_table(e: float, R: float, n: int = 8192):
    b = np.linspace(0.0, 2 * np.pi, n + 1)
    f = _arc_integrand(b, e, R)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(b))])
    return b, s


def housing_arc(beta, e: float, R: float):
    """Unwrapped arc length [m] of the housing from beta = 0 to ``beta`` (monotonic, any real beta)."""
    b, s = _arc_table(float(e), float(R))
    per = s[-1]
    bb = np.asarray(beta, dtype=float)
    n = np.floor(bb / (2 * np.pi))
    return n * per + np.interp(bb - n * 2 * np.pi, b, s)


def housing_perimeter(e: float, R: float) -> float:
    """Perimeter of the epitrochoid [m]."""
    return float(_arc_table(float(e), float(R))[1][-1])


def beta_of_polar(psi: float, e: float, R: float) -> float:
    """Housing parameter beta [rad] of the housing point seen at polar angle ``psi`` [rad] from the
    housing centre (used to place ports given by their angle to the minor axis)."""
    return _beta_of_polar(float(psi), float(e), float(R))


@lru_cache(maxsize=64)
def _beta_of_polar(psi: float, e: float, R: float) -> float:
    # a 40001-point search of the housing (~2 ms), asked for each port and chamber of every sampled
    # operating point with the same three numbers: cached
    b = np.linspace(-np.pi, 3 * np.pi, 40001)
    x, y = housing_xy(b, e, R)
    ang = np.unwrap(np.arctan2(y, x))
    target = np.mod(psi - ang[0], 2 * np.pi) + ang[0]
    return float(np.interp(target, ang, b))


#: bump when :func:`_envelope` changes: flank profiles cached on disk by an older one are then ignored
FLANK_FORMAT = 1


@lru_cache(maxsize=32)
def flank_profile(e: float, R: float, n_phi: int = 1201, n_theta: int = 241):
    """Numerical inner envelope of the housing in the rotor frame over one flank (rotor-frame polar
    angle 0..120 deg between two apexes): returns (phi [rad], r [m]). Used for the flank arc length
    (side-seal length, wall area) and to check Eq. 4.1.

    About 0.25 s of numpy per machine size, on the way of every command's first Wankel sample: kept in the
    cache directory (next to the property tables), the very arrays computed, keyed on the exact inputs."""
    from ..fluids.cache import cache_dir, load_arrays, save_arrays

    key = f"{FLANK_FORMAT}:{float(e).hex()}:{float(R).hex()}:{int(n_phi)}:{int(n_theta)}"
    path = cache_dir() / f"wankel-flank-{hashlib.sha256(key.encode()).hexdigest()[:20]}.npz"
    z = load_arrays(path, ("key", "phi", "r"))
    if z is not None and str(z["key"]) == key:
        return z["phi"], z["r"]
    phis, rmin = _envelope(e, R, n_phi, n_theta)
    try:
        save_arrays(path, key=np.array(key), phi=phis, r=rmin)
    except OSError:
        pass  # an unwritable cache directory: computed again next time
    return phis, rmin


def _envelope(e: float, R: float, n_phi: int, n_theta: int):
    beta = np.linspace(0, 2 * np.pi, 4001)
    hx, hy = housing_xy(beta, e, R)
    phis = np.linspace(0.0, 2 * np.pi / 3, n_phi)
    rmin = np.full(n_phi, np.inf)
    for th in np.linspace(0.0, 2 * np.pi, n_theta):  # the flank sees every housing point within 1 shaft turn x 3
        for j in range(3):
            t = th + 2 * np.pi * j
            x = hx - e * np.cos(t)
            y = hy - e * np.sin(t)
            rot = t / 3.0
            c, s = np.cos(rot), np.sin(rot)
            xr, yr = c * x + s * y, -s * x + c * y
            ph = np.mod(np.arctan2(yr, xr), 2 * np.pi)
            o = np.argsort(ph)
            rmin = np.minimum(rmin, np.interp(phis, ph[o], np.hypot(xr, yr)[o]))
    return phis, rmin


def flank_arc_length(e: float, R: float) -> float:
    """Arc length [m] of one envelope rotor flank (apex to apex)."""
    return _flank_arc_length(float(e), float(R))


@lru_cache(maxsize=64)  # a pure function of two floats, asked for at every assembly
def _flank_arc_length(e: float, R: float) -> float:
    phi, r = flank_profile(e, R)
    dr = np.gradient(r, phi)
    f = np.sqrt(r * r + dr * dr)
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(phi)))


def _psi(theta, k: int):
    """Phase psi_k = 2 theta/3 + 2 pi/3 - 4 pi k/3 [rad]; V_k = mean + (V_d/2) cos psi_k."""
    return 2.0 * np.asarray(theta, dtype=float) / 3.0 + 2 * np.pi / 3 - 4 * np.pi * k / 3


def trailing_apex_beta(theta, k: int):
    """Housing parameter [rad] of chamber k's trailing apex at shaft angle theta."""
    return np.asarray(theta, dtype=float) / 3.0 - 2 * np.pi * k / 3


def chamber_volume(theta, k: int, e: float, R: float, B: float, V_extra: float = 0.0):
    """Volume [m3] of chamber k (0, 1, 2 = thesis chambers 1, 2, 3) at shaft angle theta [rad].

    V_k = V_min + V_extra + (V_d/2)(1 + cos psi_k) = V_min + V_extra + (V_d/2)(1 - sin(2 theta/3 + pi/6
    - 4 pi k/3)) (thesis Eq. 4.2). ``V_extra`` [m3]: rotor recess and port passages (assumption).
    """
    Vd = displacement(e, R, B)
    return v_min(e, R, B) + V_extra + 0.5 * Vd * (1.0 + np.cos(_psi(theta, k)))


def chamber_dvolume(theta, k: int, e: float, R: float, B: float):
    """dV_k/dtheta [m3/rad] (exact): -(V_d/3) sin psi_k = -sqrt(3) e R B sin psi_k."""
    return -displacement(e, R, B) / 3.0 * np.sin(_psi(theta, k))


def tdc_shaft_angles(k: int) -> tuple[float, float]:
    """The two shaft angles [rad] in [0, 6 pi) at which chamber k is at minimum volume."""
    a = np.mod(np.pi / 2 + 2 * np.pi * k, 3 * np.pi)
    return float(a), float(a + 3 * np.pi)


def rotor_flank_area(e: float, R: float, B: float) -> float:
    """Area [m2] of one rotor flank, the rotor's part of a chamber's wall: the envelope flank's arc x B."""
    return B * flank_arc_length(e, R)


def chamber_wall_area(theta, k: int, e: float, R: float, B: float):
    """Gas-wetted area [m2] of chamber k: housing arc x B + rotor flank x B + 2 side faces.

    Side faces: 2 x the chamber's cross-section (geometric volume / B); the flank is the envelope flank.
    """
    bt = trailing_apex_beta(theta, k)
    arc = housing_arc(bt + 2 * np.pi / 3, e, R) - housing_arc(bt, e, R)
    V = chamber_volume(theta, k, e, R, B)
    return B * arc + rotor_flank_area(e, R, B) + 2.0 * V / B


def peripheral_port_area(theta, k: int, e: float, R: float, psi_centre: float, length: float,
                         width: float):
    """Area [m2] of a rectangular port in the housing periphery open to chamber k.

    The port is centred at the polar angle ``psi_centre`` [rad] (from the +x major axis), spans
    ``length`` [m] along the housing and ``width`` [m] axially. The apex seals uncover/cover it, so the
    open area is width x (the part of the port's arc that lies between chamber k's trailing and leading
    apex). Continuous, piecewise linear in the apex arc position, >= 0. The port is half open to a
    chamber when an apex crosses its centre, so it is exposed to each chamber for exactly 120 rotor deg
    between those crossings (thesis 3.2.1, Figure 3-5).
    """
    bc = beta_of_polar(psi_centre, e, R)
    per = housing_perimeter(e, R)
    sc = float(housing_arc(bc, e, R))
    p1, p2 = sc - 0.5 * length, sc + 0.5 * length
    bt = trailing_apex_beta(theta, k)
    a = housing_arc(bt, e, R)
    b = housing_arc(bt + 2 * np.pi / 3, e, R)
    n0 = np.floor((a - p1) / per)
    ov = np.zeros_like(np.asarray(a, dtype=float))
    for dn in (-1.0, 0.0, 1.0, 2.0):
        off = (n0 + dn) * per
        lo = np.maximum(a, p1 + off)
        hi = np.minimum(b, p2 + off)
        ov = ov + np.maximum(hi - lo, 0.0)
    return width * ov


def torque_pdv(p, dV):
    """Instantaneous shaft torque [N m] = sum_k p_k dV_k/dtheta; p [Pa], dV [m3/rad], shape (3, n)."""
    return np.sum(np.asarray(p) * np.asarray(dV), axis=0)


def torque_flank(theta, p1, p2, p3, e: float, R: float, B: float, A_flank: float | None = None):
    """Shaft torque [N m] from the pressures on the three rotor flanks, thesis Eq. 3.2:

        T = A e [p1 sin 2a + p2 sin(pi/3 - 2a) - p3 sin(pi/3 + 2a)],   a = theta/3 - pi/6,

    A = flank chord x rotor width = sqrt(3) R B [m2] (the apex-to-apex chord of the generating radius),
    e [m], pressures [Pa]. Each flank pressure force p A acts through the rotor centre offset e from
    the shaft; its moment arm is e sin(2a + phase). With A = sqrt(3) R B this equals sum p dV/dtheta
    exactly for any pressures (the rotor angle a here is the thesis's alpha, which is measured 30 rotor
    deg after the reference of Eq. 4.2). The thesis's A = 0.0377 m x 0.0145 m (3.5.1) uses the measured
    rotor-body flank (apexes truncated for the seals, 37.7 mm < sqrt(3) x 22.75 mm = 39.4 mm) and so gives
    a torque 4.3 % lower than the displacement of 4.97 cc implies; pass ``A_flank=5.4665e-4`` to reproduce it.
    """
    A = SQRT3 * R * B if A_flank is None else A_flank
    a = np.asarray(theta, dtype=float) / 3.0 - np.pi / 6.0
    return A * e * (np.asarray(p1) * np.sin(2 * a) + np.asarray(p2) * np.sin(np.pi / 3 - 2 * a)
                    - np.asarray(p3) * np.sin(np.pi / 3 + 2 * a))


def mean_apex_speed_per_omega(e: float, R: float) -> float:
    """Mean speed of a Wankel apex along the housing per shaft speed [m/rad].

    Apex at P(beta) = e (cos 3b, sin 3b) + R (cos b, sin b), beta = theta/3:
    |dP/dt| = (omega/3) sqrt(9 e^2 + R^2 + 6 e R cos 2b), averaged over beta (equal to the housing
    perimeter / 6 pi to round-off).
    """
    return _mean_apex_speed_per_omega(float(e), float(R))


@lru_cache(maxsize=64)  # a pure function of two floats, asked for at every wall packing
def _mean_apex_speed_per_omega(e: float, R: float) -> float:
    b = np.linspace(0.0, np.pi, 2001)
    return float(np.mean(np.sqrt(9 * e * e + R * R + 6 * e * R * np.cos(2 * b))[:-1]) / 3.0)
