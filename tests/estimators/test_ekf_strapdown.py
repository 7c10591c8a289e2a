"""Strapdown mechanisation and the kernel's update arithmetic: known answers and
cross-checks against the textbook forms."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.estimators.ekf_kernel import fast_update, kalman_update, predict_cov, transition, _PHI_COLS
from footnav.estimators.strapdown import strapdown
from footnav.rotations import euler_to_quat, quat_to_rotvec, yaw_of

DEG = np.pi / 180


def test_rest_stays_put_and_constant_force_gives_parabola():
    n, dt, g = 201, 0.01, 9.81
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    rest = np.tile([0.0, 0.0, -g], (n, 1))
    p, v, q = strapdown(np.zeros((n, 3)), rest, dt, q0, gravity=g)
    assert np.abs(p).max() < 1e-12 and np.abs(v).max() < 1e-12
    push = rest + [0.5, 0.0, 0.0]
    p, v, _ = strapdown(np.zeros((n, 3)), push, dt, q0, gravity=g)
    t = np.arange(n) * dt
    np.testing.assert_allclose(p[:, 0], 0.25 * t**2, atol=1e-12)
    np.testing.assert_allclose(v[:, 0], 0.5 * t, atol=1e-12)


def test_pyshoe_position_order_adds_half_a_dt_squared_per_step():
    from footnav.estimators.strapdown import strapdown_step

    z = np.zeros(3)
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    f = np.array([0.5, 0.0, -9.81])
    p1, v1, *_ = strapdown_step(z, z, q0, z, f, z, z, 0.01, 9.81)
    p2, v2, *_ = strapdown_step(z, z, q0, z, f, z, z, 0.01, 9.81, True)
    assert np.array_equal(v1, v2)
    assert p1[0] == pytest.approx(0.5 * 0.5 * 0.01**2) and p2[0] == pytest.approx(1.5 * 0.5 * 0.01**2)


def test_constant_rate_turns_exactly_and_bias_is_removed():
    n, dt = 101, 0.01
    rate = np.tile([0.0, 0.0, 90 * DEG], (n, 1))  # 90 °/s for 1 s
    q0 = euler_to_quat(0.0, 0.0, 0.0)
    f = np.tile([0.0, 0.0, -9.81], (n, 1))
    _, _, q = strapdown(rate, f, dt, q0, gravity=9.81)
    assert yaw_of(q[-1]) == pytest.approx(np.pi / 2, abs=1e-12)
    bias = np.array([0.01, -0.02, 0.03])
    _, _, qb = strapdown(rate + bias, f, dt, q0, gravity=9.81, gyro_bias=bias)
    np.testing.assert_allclose(qb, q, atol=1e-12)
    # a tilted rotation axis: final rotation vector = rate * T
    w = np.array([0.3, -0.2, 0.5])
    _, _, q2 = strapdown(np.tile(w, (n, 1)), f, dt, q0, gravity=9.81)
    np.testing.assert_allclose(quat_to_rotvec(q2[-1]), w * 1.0, atol=1e-12)


def test_fast_update_equals_joseph_form_and_sparse_prediction_equals_dense():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(15, 15))
    P = A @ A.T + 0.1 * np.eye(15)
    for rows in ([3, 4, 5], [3, 4, 5, 12, 13, 14], None):
        if rows is None:
            H = rng.normal(size=(1, 15))
        else:
            H = np.zeros((len(rows), 15))
            H[np.arange(len(rows)), rows] = 1.0
        m = H.shape[0]
        Rm = np.diag(rng.uniform(0.1, 1.0, m))
        y = rng.normal(size=m)
        dx0 = rng.normal(size=15) * 0.1
        P1, dx1 = kalman_update(P, dx0, y, H, Rm)
        P2, dx2 = fast_update(P, dx0, y, H, Rm)
        np.testing.assert_allclose(P2, P1, atol=1e-10)
        np.testing.assert_allclose(dx2, dx1, atol=1e-12)
        assert np.array_equal(P2, P2.T)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    Phi, Q = transition(R, np.array([0.3, -0.2, -9.8]), 0.005, np.array([1e-3, 1e-5, 1e-8, 1e-10]))
    np.testing.assert_allclose(predict_cov(P, Phi, Q, _PHI_COLS), Phi @ P @ Phi.T + Q, atol=1e-12)
    # the sparsity table lists every non-zero of Φ
    mask = np.zeros((15, 15), bool)
    for i in range(15):
        mask[i, [c for c in _PHI_COLS[i] if c >= 0]] = True
    assert not np.any(Phi[~mask])


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def test_increment_step_reduces_to_savages_two_sample_terms_at_equal_intervals():
    """At equal intervals the slopes' coning and sculling terms are Savage's:
    ``Δθ_{k-1} × Δθ_k / 12`` and ``(Δθ_{k-1} × Δv_k + Δv_{k-1} × Δθ_k) / 12``."""
    from footnav.estimators.strapdown import strapdown_step_increment
    from scipy.linalg import expm

    h = 1 / 60
    w1, w0 = np.array([0.4, -2.0, 1.1]), np.array([1.3, -6.5, 0.2])
    f1, f0 = np.array([3.0, 1.0, -12.0]), np.array([-4.0, 2.5, -7.0])
    z = np.zeros(3)
    p, v, q, _, _ = strapdown_step_increment(z, z, np.array([1.0, 0, 0, 0]), w1, w0, f1, f0, z, z, h, h, 0.0)
    dth1, dth, dv1, dv = w1 * h, w0 * h, f1 * h, f0 * h
    np.testing.assert_allclose(quat_to_rotvec(q), dth + np.cross(dth1, dth) / 12, rtol=1e-12)
    # J(θ) = ∫₀¹ exp(sΘ) ds from the block exponential, independent of the closed form
    T = _skew(dth)
    E = expm(np.block([[T, np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), np.zeros((3, 3)), np.eye(3)],
                       [np.zeros((3, 9))]]))
    J, K = E[0:3, 3:6], E[0:3, 6:9]  # ∫₀¹ exp(sΘ) ds and ∫₀¹ (1 - s) exp(sΘ) ds
    np.testing.assert_allclose(v, J @ dv + (np.cross(dth1, dv) + np.cross(dv1, dth)) / 12, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(p, K @ dv * h - (dv - dv1) * h / 12, rtol=1e-12, atol=1e-15)
    # small angles take the series branch: the same arithmetic to rounding
    s = 1e-3
    p2, v2, q2, _, _ = strapdown_step_increment(z, z, np.array([1.0, 0, 0, 0]), w1 * s, w0 * s, f1, f0, z, z, h, h, 0.0)
    T = _skew(dth * s)
    E = expm(np.block([[T, np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), np.zeros((3, 3)), np.eye(3)],
                       [np.zeros((3, 9))]]))
    np.testing.assert_allclose(v2, E[0:3, 3:6] @ dv + s * (np.cross(dth1, dv) + np.cross(dv1, dth)) / 12, rtol=1e-12)


def _fine_truth(w_of, f_of, t0, t1, n=20000):
    """Nav-frame velocity and position change over ``[t0, t1]`` of a body with rate
    ``w_of(t)`` and specific force ``f_of(t)`` (no gravity), from identity attitude:
    midpoint rule on ``n`` steps (test only)."""
    from footnav.rotations import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix

    dt = (t1 - t0) / n
    q, v, p = np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3)
    for i in range(n):
        tm = t0 + (i + 0.5) * dt
        qm = quat_normalize(quat_multiply(q, quat_from_rotvec(w_of(tm) * dt / 2)))
        a = quat_to_matrix(qm) @ f_of(tm)
        p = p + v * dt + 0.5 * a * dt * dt
        v = v + a * dt
        q = quat_normalize(quat_multiply(q, quat_from_rotvec(w_of(tm) * dt)))
    return v, p, q


def test_increment_step_on_irregular_intervals_is_exact_to_third_order():
    """Rate and force linear in time across two unequal intervals (60 and 150 Hz):
    the step with the slopes reproduces the finely integrated motion far better
    than holding the mean (the coning and sculling a fast-turning foot needs)."""
    from footnav.estimators.strapdown import strapdown_step_increment

    h1, h = 1 / 60, 1 / 150
    a, b = np.array([1.0, -5.0, 0.5]), np.array([30.0, 80.0, -40.0])  # rad/s, rad/s²
    c, d = np.array([5.0, 0.0, -10.0]), np.array([-300.0, 150.0, 400.0])  # m/s², m/s³
    w_of = lambda t: a + b * t
    f_of = lambda t: c + d * t
    mean = lambda fn, lo, hi: (fn(lo) + fn(hi)) / 2  # exact for a line
    v_t, p_t, q_t = _fine_truth(w_of, f_of, 0.0, h)
    z = np.zeros(3)
    q0 = np.array([1.0, 0, 0, 0])
    args = (mean(w_of, -h1, 0.0), mean(w_of, 0.0, h), mean(f_of, -h1, 0.0), mean(f_of, 0.0, h), z, z)
    p, v, q, _, _ = strapdown_step_increment(z, z, q0, *args, h1, h, 0.0)
    ph, vh, qh, _, _ = strapdown_step_increment(z, z, q0, *args, 0.0, h, 0.0)  # no interval before: held
    err, err_hold = np.linalg.norm(v - v_t), np.linalg.norm(vh - v_t)
    # measured: velocity 7.0e-7 against 4.2e-5 m/s, position 6.4e-8 against 1.3e-5 m,
    # attitude 1.5e-9 against 7.1e-6 rad (the reference is good to 1e-13)
    assert err < 1.5e-6 and err_hold > 30 * err, (err, err_hold)
    e_p, e_ph = np.linalg.norm(p - p_t), np.linalg.norm(ph - p_t)
    assert e_p < 1.5e-7 and e_ph > 50 * e_p, (e_p, e_ph)
    e_q, e_qh = (np.linalg.norm(quat_to_rotvec(x) - quat_to_rotvec(q_t)) for x in (q, qh))
    assert e_q < 5e-9 and e_qh > 1000 * e_q, (e_q, e_qh)
