"""The stiff integrator's Rosenbrock method (Kaps-Rentrop 4(3) with Shampine's parameters, in the transformed
form of solver.stiff) against analytic solutions: order 4 with the Jacobian of the step's start, an embedded
estimate of order 3, stability on a very stiff mode, a linear invariant kept to round-off with a matrix formed
at another state; and why the kernel forms the Jacobian at every step: with an outdated one the order drops
(it is not a W-method)."""
from __future__ import annotations

import numpy as np

from expander_sim.solver import stiff as S


def _step(f, ft, W, t, y, h):
    """One step as integrate_cycle_stiff takes it (same coefficient names and stage order; its fourth stage
    reuses the third's right-hand side); ``W`` is the matrix the stages solve with, ``ft`` the time
    derivative."""
    M = np.eye(len(y)) / (S._KR_GAM * h) - W
    k1 = np.linalg.solve(M, f(t, y) + h * S._KR_C1X * ft)
    k2 = np.linalg.solve(M, f(t + S._KR_A2X * h, y + S._KR_A21 * k1) + h * S._KR_C2X * ft + S._KR_C21 * k1 / h)
    f3 = f(t + S._KR_A3X * h, y + S._KR_A31 * k1 + S._KR_A32 * k2)
    k3 = np.linalg.solve(M, f3 + h * S._KR_C3X * ft + (S._KR_C31 * k1 + S._KR_C32 * k2) / h)
    k4 = np.linalg.solve(M, f3 + h * S._KR_C4X * ft + (S._KR_C41 * k1 + S._KR_C42 * k2 + S._KR_C43 * k3) / h)
    y_new = y + S._KR_B1 * k1 + S._KR_B2 * k2 + S._KR_B3 * k3 + S._KR_B4 * k4
    err = S._KR_E1 * k1 + S._KR_E2 * k2 + S._KR_E3 * k3 + S._KR_E4 * k4
    return y_new, err


# y' = A y + g(t), A with eigenvalues -1 and -lam, g chosen so that y(t) = (cos t, sin t + e^-t)
def _matrix(lam):
    return np.array([[-1.0, 0.0], [0.3, -lam]])


def _exact(t):
    return np.array([np.cos(t), np.sin(t) + np.exp(-t)])


def _problem(A):
    def g(t):
        y, dy = _exact(t), np.array([-np.sin(t), np.cos(t) - np.exp(-t)])
        return dy - A @ y

    def f(t, y):
        return A @ y + g(t)

    def ft(t, dt=1e-6):
        return (g(t + dt) - g(t - dt)) / (2 * dt)
    return f, ft


def _global_error(A, h, W, ft_scale=1.0, t_end=1.0):
    f, ft = _problem(A)
    t, y = 0.0, _exact(0.0)
    while t < t_end - 1e-12:
        y, _ = _step(f, ft_scale * ft(t), W, t, y, h)
        t += h
    return np.max(np.abs(y - _exact(t_end)))


def _orders(A, W, ft_scale=1.0, hs=(0.1, 0.05, 0.025, 0.0125)):
    e = [_global_error(A, h, W, ft_scale) for h in hs]
    return [np.log2(e[i] / e[i + 1]) for i in range(len(e) - 1)]


def test_order_four_with_the_jacobian():
    A = _matrix(10.0)
    orders = _orders(A, A)
    assert orders[-1] > 3.6, orders


def test_converges_on_a_very_stiff_mode():
    """h lam from 1e2 to 1e3: the known order reduction of a Rosenbrock method that is not stiffly accurate
    (its error is then that of a second-order method on the forced stiff mode), but it converges."""
    A = _matrix(1e4)
    orders = _orders(A, A)
    assert min(orders) > 1.7, orders


def test_order_drops_with_an_outdated_jacobian():
    """Not a W-method: with a matrix off by 30 % (an outdated Jacobian) the order falls well below 4, which
    is why integrate_cycle_stiff forms the Jacobian at every step's start."""
    A = _matrix(10.0)
    W = A * 1.3 + np.array([[0.0, 0.1], [0.2, 0.0]])
    orders = _orders(A, W)
    assert orders[-1] < 3.0, orders


def test_embedded_estimate_is_third_order():
    """Local error of the embedded solution ~ h^4 on a non-stiff problem (y' = -y + sin t)."""
    def f(t, y):
        return -y + np.sin(t)
    est = []
    for h in (0.1, 0.05, 0.025):
        _, err = _step(f, np.array([np.cos(0.3)]), np.array([[-1.0]]), 0.3, np.array([1.0]), h)
        est.append(abs(err[0]))
    slopes = [np.log2(est[i] / est[i + 1]) for i in range(2)]
    assert all(3.6 < s < 4.4 for s in slopes), slopes


def test_stable_far_beyond_the_explicit_limit():
    """h lam = 1e3: the stiff mode is damped (A-stability), the result within its O(h^4) error of the
    analytic solution; an explicit method would blow up at h lam > ~3."""
    A = _matrix(1e4)
    err = _global_error(A, 0.1, A)
    assert err < 1e-3


def test_linear_invariant_kept_with_an_outdated_matrix():
    """Two chambers exchanging mass through a stiff path: m1 + m2 is conserved to round-off with a matrix
    formed at another state, because its columns sum to zero (as every finite-difference Jacobian of a
    conservative right-hand side does)."""
    def f(t, y):
        d = 5e3 * np.sign(y[0] - y[1]) * np.sqrt(abs(y[0] - y[1])) + np.sin(t)
        return np.array([-d, d])

    def fd_jac(y, eps=1e-7):
        f0 = f(0.0, y)
        return np.column_stack([(f(0.0, y + eps * e) - f0) / eps for e in np.eye(2)])

    y = np.array([2.0, 1.0])
    W = fd_jac(np.array([1.5, 1.2]))  # formed at another state
    total = y.sum()
    t, h = 0.0, 1e-3
    for _ in range(200):
        y, _ = _step(f, np.zeros(2), W, t, y, h)
        t += h
    assert abs(y.sum() - total) < 1e-13 * total
