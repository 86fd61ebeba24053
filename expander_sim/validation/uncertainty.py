"""Prediction intervals: parameter covariance from a least-squares Jacobian and linear propagation.

Pure functions (no simulation, no I/O but :func:`load_settings`); the runs they need are made by
``intervals.py``. Notation: x the n fitted parameters (physical units), r the m weighted, scaled fit
residuals r_i = w_i (sim_i - meas_i) / scale_i of the calibration (calibrate.py), J = dr/dx (m x n), g = dy/dx
the sensitivity of one prediction y.
"""
from __future__ import annotations

import math
from statistics import NormalDist
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..parameter import check_range, is_number
from . import data


#: the numbers of uncertainty.toml: (section, key) -> (lo, hi, lo_open) of its ``value``
_SETTINGS = {
    ("supply_pressure", "sensor_full_scale_bar"): (0.0, 1000.0, True),
    ("supply_pressure", "sensor_accuracy_fraction_of_full_scale"): (0.0, 0.5, False),
    ("gauge_reading", "p_atm_bar"): (0.5, 1.2, False),
    ("parameters", "fd_step_fraction_of_range"): (0.0, 0.5, True),
    ("parameters", "bound_warning_fraction"): (0.0, 0.5, False),
}


#: the keys of each section of uncertainty.toml
_KEYS = {"confidence": ("value", "z", "source"),
         "supply_pressure": ("drift_source", "distribution", "sensor_full_scale_bar", "sensor_distribution",
                             "sensor_accuracy_fraction_of_full_scale"),
         "gauge_reading": ("p_atm_bar",),
         "parameters": ("fd_step_fraction_of_range", "bound_warning_fraction")}


def load_settings() -> dict:
    """``validation_data/uncertainty.toml`` (the numbers and their sources), checked: a missing or
    out-of-range number, an unknown section or a z that is not its confidence's is one line naming it."""
    path = data.data_dir() / "uncertainty.toml"
    d = data.read_toml_file(path, "uncertainty.toml")
    for sec in d:
        if sec not in _KEYS:
            raise InputError(f"uncertainty.toml: {sec}", "an unknown key", "one of " + ", ".join(sorted(_KEYS)))
        for key in d[sec] if isinstance(d[sec], dict) else ():
            if key not in _KEYS[sec]:
                raise InputError(f"uncertainty.toml: {sec}.{key}", "an unknown key", "one of " + ", ".join(_KEYS[sec]))
    for key in ("distribution", "sensor_distribution"):
        v = (d.get("supply_pressure") or {}).get(key)
        if v not in INPUT_DISTRIBUTIONS:
            raise InputError(f"uncertainty.toml: supply_pressure.{key}", "missing" if v is None else v,
                             "one of " + ", ".join(INPUT_DISTRIBUTIONS))
    for (sec, key), (lo, hi, lo_open) in _SETTINGS.items():
        check_range(f"uncertainty.toml: {sec}.{key}.value", _entry(d, sec, key, "value"), lo, hi, lo_open=lo_open)
    conf = d.get("confidence")
    if not isinstance(conf, dict):
        raise InputError("uncertainty.toml: confidence", "missing", "a table with value and z")
    c = check_range("uncertainty.toml: confidence.value", conf.get("value"), 0.5, 0.9999)
    z = NormalDist().inv_cdf(0.5 + c / 2.0)  # two-sided
    zv = conf.get("z")
    if not (is_number(zv) and abs(float(zv) - z) <= 1e-4 * z):
        raise InputError("uncertainty.toml: confidence.z", zv, f"{z:.6f}, the two-sided normal quantile of "
                         f"confidence.value {c:g}")
    return d


def _entry(d: dict, sec: str, key: str, field: str):
    v = (d.get(sec) or {}).get(key)
    if not isinstance(v, dict) or field not in v:
        raise InputError(f"uncertainty.toml: {sec}.{key}", "missing", f"a table with {field} and source")
    return v[field]


def fd_step(x: float, lo: float, hi: float, fraction: float) -> float:
    """Signed one-sided finite-difference step h = fraction (hi - lo), taken downwards where x + h > hi."""
    h = fraction * (hi - lo)
    return -h if x + h > hi else h


def fd_gradient(y0: float, y_step: Sequence[float], steps: Sequence[float]) -> np.ndarray:
    """Forward differences g_j = (y(x + h_j e_j) - y(x)) / h_j."""
    return np.array([(ys - y0) / h for ys, h in zip(y_step, steps)])


def covariance(J: np.ndarray, r: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Parameter covariance C = (J^T J / s^2 + P0)^-1 of a least-squares fit.

    s^2 = r^T r / (m - n) is the residual variance (the scatter the fit left, so the points' scales need not
    be right; s = 0.05, the fit's robust scale, when m <= n); P0 = diag(12 / (hi - lo)^2) is the precision of
    a uniform prior over each parameter's calibration range (a parameter the points do not constrain keeps
    the variance of its range). Without P0 this is the textbook Gauss-Newton covariance s^2 (J^T J)^-1."""
    J = np.atleast_2d(np.asarray(J, float))
    r = np.asarray(r, float)
    m, n = J.shape
    s2 = float(r @ r) / (m - n) if m > n else 0.05 ** 2
    s2 = max(s2, 1e-12)
    P0 = np.diag(12.0 / (np.asarray(hi, float) - np.asarray(lo, float)) ** 2)
    return np.linalg.inv(J.T @ J / s2 + P0)


def discrepancy_variance(errors: Sequence[float], m: int, n: int) -> float:
    """Relative variance of the model's own misfit for one quantity of one machine-and-valve pair [-]:
    s_k^2 = (sum of e_i^2 / m_k) m / (m - n), the mean square of its m_k relative fit errors e_i = (sim_i -
    meas_i) / scale_i, with the degrees of freedom the fit's n parameters used among all its m points shared
    in proportion (s^2 = r^T r / (m - n) for a single quantity). The variance a new measurement has about
    the model's prediction beyond the parameters' own, g^T C g: the textbook prediction interval of a
    regression, var(y_new - y_hat) = sigma^2 + g^T C g (Seber & Wild, Nonlinear Regression, Wiley 1989,
    section 5.1, eq. 5.8; Draper & Smith, Applied Regression Analysis, 3rd ed. 1998, section 3.1). No
    errors: 0 (nothing to estimate it from)."""
    e = np.asarray(errors, float)
    if e.size == 0:
        return 0.0
    dof = m / (m - n) if m > n else 1.0
    return float(np.mean(e * e)) * dof


def linear_variance(g: np.ndarray, C: np.ndarray) -> float:
    """Variance of a prediction from the parameters, linearised: var = g^T C g."""
    g = np.asarray(g, float)
    return float(g @ C @ g)


#: the variance of a distribution over [a, b] as (b - a)^2 / divisor (JCGM 100:2008, the GUM, 4.3.7 and 4.3.9):
#: uniform when every value in the range is as likely; the symmetric triangular when values near the middle are
#: more likely than near the ends
INPUT_DISTRIBUTIONS = {"uniform": 12.0, "triangular": 24.0}


def input_variance(y_at_lo: float, y_at_hi: float, distribution: str = "uniform") -> float:
    """Variance of y when an input follows ``distribution`` (:data:`INPUT_DISTRIBUTIONS`) over [a, b] and y is
    linear between y(a) and y(b): var = (y(b) - y(a))^2 / 12 (uniform) or / 24 (symmetric triangular)."""
    if distribution not in INPUT_DISTRIBUTIONS:
        raise ValueError(f"distribution {distribution!r}: one of {', '.join(INPUT_DISTRIBUTIONS)}")
    return (y_at_hi - y_at_lo) ** 2 / INPUT_DISTRIBUTIONS[distribution]


def interval(y: float, variances: Sequence[float], z: float) -> tuple[float, float]:
    """The interval y -+ z sqrt(sum of independent variances)."""
    hw = z * math.sqrt(sum(variances))
    return y - hw, y + hw


def log_interval(y: float, log_variances: Sequence[float], z: float) -> tuple[float, float]:
    """The interval of a positive quantity whose errors are multiplicative (log-normal): ln y -+ z s with s^2
    the sum of independent variances of ln y, i.e. y exp(-z s) to y exp(z s). Never below zero, and asymmetric
    as relative errors of tens of per cent are: a prediction half the measurement (ln 0.5 = -0.69) and one
    twice it (+0.69) are misses of one size (Limpert, Stahel & Abbt, "Log-normal distributions across the
    sciences", BioScience 51 (2001) 341, doi:10.1641/0006-3568(2001)051[0341:LNDATS]2.0.CO;2)."""
    if not y > 0.0:
        raise ValueError(f"a log-normal interval needs a positive value (got {y})")
    s = math.sqrt(sum(log_variances))
    return y * math.exp(-z * s), y * math.exp(z * s)


def near_bound(x: float, lo: float, hi: float, fraction: float) -> str | None:
    """'min' or 'max' when x lies within ``fraction`` of the range from that bound, else None."""
    span = hi - lo
    if x - lo <= fraction * span:
        return "min"
    if hi - x <= fraction * span:
        return "max"
    return None
