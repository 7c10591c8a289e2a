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
