"""The exact yaw factor: Jacobian, behaviour in a graph, robust loss."""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest

from footnav.errors import ConfigError
from footnav.factors.yaw import make_yaw_factor, wrap_angle, yaw_of_pose
from footnav.rotations import euler_to_quat, quat_to_euler, quat_to_matrix

X0 = gtsam.symbol("x", 0)


def _pose(roll, pitch, yaw, t=(0.0, 0.0, 0.0)) -> gtsam.Pose3:
    return gtsam.Pose3(gtsam.Rot3(quat_to_matrix(euler_to_quat(roll, pitch, yaw))), np.asarray(t, float))


def _values(pose) -> gtsam.Values:
    v = gtsam.Values()
    v.insert(X0, pose)
    return v


def _rpy(pose):
    R = pose.rotation().matrix()
    q = np.array(gtsam.Rot3(R).toQuaternion().coeffs())  # x, y, z, w
    return quat_to_euler(np.array([q[3], q[0], q[1], q[2]]))


def test_yaw_of_pose_matches_euler_yaw_on_tilted_poses():
    rng = np.random.default_rng(1)
    for _ in range(50):
        r, p, y = rng.uniform(-0.7, 0.7), rng.uniform(-1.2, 1.2), rng.uniform(-math.pi, math.pi)
        assert yaw_of_pose(_pose(r, p, y)) == pytest.approx(y, abs=1e-12)


def test_pose3_rz_is_not_yaw_when_tilted():
    # the reason this factor exists: the body-frame rotation-vector z of a tilted pose differs from yaw
    pose = _pose(0.4, 0.6, 1.0)
    rz = gtsam.Rot3.Logmap(pose.rotation())[2]
    assert abs(rz - 1.0) > 0.05
    assert yaw_of_pose(pose) == pytest.approx(1.0, abs=1e-12)


def test_jacobian_matches_numerical_derivative_on_random_tilted_poses():
    rng = np.random.default_rng(2)
    eps = 1e-6
    for _ in range(30):
        pose = _pose(rng.uniform(-1, 1), rng.uniform(-1.3, 1.3), rng.uniform(-3, 3), rng.normal(0, 5, 3))
        meas = rng.uniform(-3, 3)
        f = make_yaw_factor(X0, meas, 1.0, robust=None)
        v = _values(pose)
        A, b = f.linearize(v).jacobian()
        e0 = f.unwhitenedError(v)[0]
        assert -b[0] == pytest.approx(e0, abs=1e-12)
        num = np.zeros(6)
        for i in range(6):
            d = np.zeros(6)
            d[i] = eps
            ep = f.unwhitenedError(_values(pose.retract(d)))[0]
            em = f.unwhitenedError(_values(pose.retract(-d)))[0]
            num[i] = wrap_angle(ep - em) / (2 * eps)
        np.testing.assert_allclose(A[0], num, atol=1e-6 * max(1.0, np.abs(num).max()))
        assert A[0, 0] == 0.0 and np.all(A[0, 3:] == 0.0)


def test_residual_is_wrapped():
    f = make_yaw_factor(X0, math.pi - 0.05, 1.0, robust=None)
    e = f.unwhitenedError(_values(_pose(0.1, 0.2, -math.pi + 0.05)))[0]
    assert e == pytest.approx(0.1, abs=1e-9)


def _tilt_graph(start):
    """Graph fixing the body-frame gravity direction (roll, pitch) and the position
    of ``start``, leaving its yaw free."""
    graph = gtsam.NonlinearFactorGraph()
    down_in_body = gtsam.Unit3(start.rotation().matrix()[2])
    graph.add(gtsam.AttitudeFactorPose3(X0, gtsam.Unit3(np.array([0.0, 0.0, 1.0])), gtsam.noiseModel.Isotropic.Sigma(2, 1e-4), down_in_body))
    graph.add(gtsam.PoseTranslationPrior3D(X0, start, gtsam.noiseModel.Isotropic.Sigma(3, 1e-4)))
    return graph


def test_drives_tilted_pose_yaw_and_leaves_roll_pitch():
    roll, pitch = 0.35, -0.55
    start = _pose(roll, pitch, 0.2, (1.0, 2.0, 0.5))
    graph = _tilt_graph(start)
    graph.add(make_yaw_factor(X0, 1.1, 1e-3, robust=None))
    out = gtsam.LevenbergMarquardtOptimizer(graph, _values(start)).optimize().atPose3(X0)
    r, p, y = _rpy(out)
    assert y == pytest.approx(1.1, abs=1e-6)
    assert r == pytest.approx(roll, abs=1e-5)
    assert p == pytest.approx(pitch, abs=1e-5)
    np.testing.assert_allclose(out.translation(), start.translation(), atol=1e-6)


def test_pose_prior_rz_as_yaw_measurement_gets_the_heading_wrong():
    # cross-check of the motivation: the same measurement as a Pose3 prior that is
    # tight only in body rz ends at a different yaw on the tilted pose
    roll, pitch = 0.35, -0.55
    start = _pose(roll, pitch, 0.2, (1.0, 2.0, 0.5))
    graph = _tilt_graph(start)
    target = _pose(0.0, 0.0, 1.1, (1.0, 2.0, 0.5))
    graph.add(gtsam.PriorFactorPose3(X0, target, gtsam.noiseModel.Diagonal.Sigmas(np.array([1e3, 1e3, 1e-3, 1e3, 1e3, 1e3]))))
    out = gtsam.LevenbergMarquardtOptimizer(graph, _values(start)).optimize().atPose3(X0)
    assert abs(_rpy(out)[2] - 1.1) > 0.02


def test_jacobian_is_unit_along_rotation_about_nav_z():
    pose = _pose(0.5, 0.7, -2.0)
    f = make_yaw_factor(X0, 0.0, 1.0, robust=None)
    A, _ = f.linearize(_values(pose)).jacobian()
    R = pose.rotation().matrix()
    # rotating by α about the nav z axis is the body tangent α·Rᵀe_z: yaw moves by α
    assert A[0, :3] @ R[2] == pytest.approx(1.0, rel=1e-12)
    # rotating about the body x axis does not move the heading
    assert A[0, 0] == 0.0


def _solve_yaw(measurements, robust):
    start = _pose(0.2, 0.3, 0.0)
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X0, start, gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e-3, 100.0, 1e-3, 1e-3, 1e-3]))))
    for m in measurements:
        graph.add(make_yaw_factor(X0, m, 0.02, robust=robust))
    return yaw_of_pose(gtsam.LevenbergMarquardtOptimizer(graph, _values(start)).optimize().atPose3(X0))


@pytest.mark.parametrize("robust", ["huber", "cauchy"])
def test_robust_loss_downweights_an_outlier(robust):
    good = [0.50, 0.51, 0.49, 0.50, 0.52, 0.48]
    meas = good + [2.0]  # one disturbed stance, 1.5 rad off
    plain = _solve_yaw(meas, None)
    rob = _solve_yaw(meas, robust)
    assert abs(plain - 0.5) > 0.15  # least squares is dragged by the outlier
    assert abs(rob - 0.5) < abs(plain - 0.5) / 2
    assert abs(rob - 0.5) < (0.06 if robust == "huber" else 0.01)


def test_bad_settings_raise_config_error():
    with pytest.raises(ConfigError):
        make_yaw_factor(X0, 0.0, 0.0)
    with pytest.raises(ConfigError):
        make_yaw_factor(X0, 0.0, 0.1, robust="tukeyish")
    with pytest.raises(ConfigError):
        make_yaw_factor(X0, float("nan"), 0.1)


def test_builtin_yaw_prior_matches_exact_factor_near_reference_tilt():
    from footnav.factors.yaw import make_yaw_prior

    rng = np.random.default_rng(8)
    for _ in range(100):
        r, p = rng.uniform(-0.6, 0.6), rng.uniform(-0.8, 0.8)
        ref = quat_to_matrix(euler_to_quat(r, p, rng.uniform(-3, 3)))
        meas = rng.uniform(-3, 3)
        prior = make_yaw_prior(X0, meas, 0.1, ref, robust=None)
        exact = make_yaw_factor(X0, meas, 0.1, robust=None)
        # pose: tilt within 1° of the reference, yaw within 20° of the measurement
        dr, dp = np.radians(1.0) * rng.uniform(-1, 1, 2)
        pose = _pose(r + dr, p + dp, meas + rng.uniform(-1, 1) * math.radians(20), rng.normal(0, 3, 3))
        v = _values(pose)
        assert prior.error(v) == pytest.approx(exact.error(v), abs=0.02 * max(exact.error(v), 1.0))
        # same linearisation at the reference tilt with the measured yaw
        at_ref = _values(_pose(r, p, meas))
        Ap, _ = prior.linearize(at_ref).jacobian()
        Ae, _ = exact.linearize(at_ref).jacobian()
        # the prior's Jacobian is rank one: compare its information with the exact factor's
        np.testing.assert_allclose(Ap.T @ Ap, Ae.T @ Ae, atol=1e-6 * np.abs(Ae.T @ Ae).max())


def test_builtin_yaw_prior_drives_yaw_and_leaves_tilt():
    from footnav.factors.yaw import make_yaw_prior

    roll, pitch = 0.35, -0.55
    start = _pose(roll, pitch, 0.2, (1.0, 2.0, 0.5))
    graph = _tilt_graph(start)
    graph.add(make_yaw_prior(X0, 1.1, 1e-3, start, robust="huber"))
    out = gtsam.LevenbergMarquardtOptimizer(graph, _values(start)).optimize().atPose3(X0)
    r, p, y = _rpy(out)
    assert y == pytest.approx(1.1, abs=1e-4)
    assert r == pytest.approx(roll, abs=1e-4)
    assert p == pytest.approx(pitch, abs=1e-4)


def test_yaw_free_pose_prior_pins_tilt_and_position_not_heading():
    from footnav.factors.yaw import yaw_free_pose_prior_noise

    roll, pitch = 0.3, 0.6
    start = _pose(roll, pitch, -1.0, (1.0, -2.0, 0.3))
    noise = yaw_free_pose_prior_noise(start, 0.01, 0.01)
    prior = gtsam.PriorFactorPose3(X0, start, noise)
    turned = gtsam.Pose3(gtsam.Rot3.Rz(0.8).compose(start.rotation()), start.translation())
    tilted = _pose(roll + 0.05, pitch, -1.0, (1.0, -2.0, 0.3))
    assert prior.error(_values(turned)) < 1e-3  # a heading change costs (almost) nothing
    assert prior.error(_values(tilted)) > 5.0  # 0.05 rad of roll at σ 0.01 costs 12.5
    graph = gtsam.NonlinearFactorGraph()
    graph.add(prior)
    graph.add(make_yaw_factor(X0, 0.9, 0.01, robust=None))
    out = gtsam.LevenbergMarquardtOptimizer(graph, _values(start)).optimize().atPose3(X0)
    r, p, y = _rpy(out)
    assert (r, p, y) == (pytest.approx(roll, abs=1e-5), pytest.approx(pitch, abs=1e-5), pytest.approx(0.9, abs=1e-5))
    np.testing.assert_allclose(out.translation(), start.translation(), atol=1e-6)
