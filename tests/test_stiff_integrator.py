"""The stiff integrator's W-method (ROS34PW2 in the transformed form of solver.stiff) against analytic
solutions: order 3 with the exact Jacobian and with a wrong one (what lets the kernel keep a Jacobian over
several steps), an embedded estimate of order 2, stability on a very stiff mode, and a linear invariant kept
to round-off whatever the matrix, as long as the invariant is in its left null space."""
from __future__ import annotations

import numpy as np

from expander_sim.solver import stiff as S


def _step(f, ft, W, t, y, h):
    """One step as integrate_cycle_stiff takes it (same coefficient names and stage order); ``W`` is the
    matrix the stages solve with (the Jacobian, exact or not), ``ft`` the time derivative used."""
    M = np.eye(len(y)) / (S._GAM * h) - W
    u1 = np.linalg.solve(M, f(t, y) + h * S._G1X * ft)
    u2 = np.linalg.solve(M, f(t + S._A2X * h, y + S._A21 * u1) + h * S._G2X * ft + S._C21 * u1 / h)
    u3 = np.linalg.solve(M, f(t + S._A3X * h, y + S._A31 * u1 + S._A32 * u2) + h * S._G3X * ft
                         + (S._C31 * u1 + S._C32 * u2) / h)
    u4 = np.linalg.solve(M, f(t + S._A4X * h, y + S._A41 * u1 + S._A42 * u2 + S._A43 * u3) + h * S._G4X * ft
                         + (S._C41 * u1 + S._C42 * u2 + S._C43 * u3) / h)
    y_new = y + S._M1 * u1 + S._M2 * u2 + S._M3 * u3 + S._M4 * u4
    err = S._E1 * u1 + S._E2 * u2 + S._E3 * u3 + S._E4 * u4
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


def test_order_three_with_the_exact_jacobian():
    for lam in (10.0, 1e4):
        A = _matrix(lam)
        orders = _orders(A, A)
        assert orders[-1] > 2.7, (lam, orders)


def test_order_three_with_a_wrong_jacobian():
    """The W-method property: a matrix off by 30 % (held for the whole run, as an outdated Jacobian is)
    keeps order 3 where h lam is moderate. With a stiff mode the matrix must be near the Jacobian there:
    the kernel refreshes it when a step fails."""
    A = _matrix(10.0)
    W = A * 1.3 + np.array([[0.0, 0.1], [0.2, 0.0]])
    orders = _orders(A, W)
    assert orders[-1] > 2.7, orders
    assert min(orders) > 2.4, orders


def test_order_three_with_a_wrong_time_derivative():
    """The time derivative, kept with the Jacobian, may be outdated too (the W-method applied to the
    autonomous form, whose matrix carries it as a column), even with a very stiff mode."""
    A = _matrix(1e4)
    orders = _orders(A, A, ft_scale=0.7)
    assert min(orders) > 2.7, orders


def test_embedded_estimate_is_second_order():
    """Local error of the embedded solution ~ h^3 on a non-stiff problem (y' = -y + sin t)."""
    def f(t, y):
        return -y + np.sin(t)
    est = []
    for h in (0.1, 0.05, 0.025):
        _, err = _step(f, np.array([np.cos(0.3)]), np.array([[-1.0]]), 0.3, np.array([1.0]), h)
        est.append(abs(err[0]))
    slopes = [np.log2(est[i] / est[i + 1]) for i in range(2)]
    assert all(2.7 < s < 3.3 for s in slopes), slopes


def test_stable_far_beyond_the_explicit_limit():
    """h lam = 1e3: the stiff mode is damped (L-stability), the result within its O(h^3) error of the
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
