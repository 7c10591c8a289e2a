import numpy as np
import pytest

from footnav import rotations as rot


def _random_quats(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_matrix_round_trip():
    q = _random_quats(500)
    back = rot.matrix_to_quat(rot.quat_to_matrix(q))
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)


def test_multiply_matches_matrix_product():
    p, q = _random_quats(100, 1), _random_quats(100, 2)
    np.testing.assert_allclose(rot.quat_to_matrix(rot.quat_multiply(p, q)),
                               rot.quat_to_matrix(p) @ rot.quat_to_matrix(q), atol=1e-12)


def test_euler_known_answers():
    q = rot.euler_to_quat(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    # body x axis points east after a 90° yaw in NED
    np.testing.assert_allclose(rot.rotate(q, [1.0, 0, 0]), [0, 1, 0], atol=1e-12)
    r, p, y = 0.3, -0.4, 2.0
    np.testing.assert_allclose(rot.quat_to_euler(rot.euler_to_quat(r, p, y)), (r, p, y), atol=1e-12)


def test_rotvec_round_trip_and_small_angles():
    rv = np.random.default_rng(3).uniform(-1.5, 1.5, size=(200, 3))  # |rv| < π: no wrap
    np.testing.assert_allclose(rot.quat_to_rotvec(rot.quat_from_rotvec(rv)), rv, atol=1e-10)
    tiny = np.array([1e-12, 0, 0])
    np.testing.assert_allclose(rot.quat_from_rotvec(tiny), [1, 5e-13, 0, 0], atol=1e-15)


def test_level_attitude_maps_gravity_down():
    q = rot.euler_to_quat(0.2, -0.3, 0.0)
    f_b = rot.rotate(rot.quat_conjugate(q), [0, 0, -9.81])
    lev = rot.level_attitude(f_b)
    np.testing.assert_allclose(rot.rotate(lev, f_b), [0, 0, -9.81], atol=1e-9)
    np.testing.assert_allclose(lev, q, atol=1e-12)


def test_skew_is_cross_product():
    a, b = np.random.default_rng(4).normal(size=(2, 3))
    assert rot.skew(a) @ b == pytest.approx(np.cross(a, b))


def test_scalar_kernels_match_the_vectorised_functions():
    """footnav.rotations.kernels (numba, one quaternion at a time) computes what the
    vectorised functions of the same name compute."""
    from footnav.rotations import kernels

    rng = np.random.default_rng(7)
    for _ in range(50):
        p, q = rng.normal(size=4), rng.normal(size=4)
        rv = rng.normal(size=3) * rng.choice([1e-14, 1e-3, 1.0, 3.0])
        np.testing.assert_allclose(kernels.quat_multiply(p, q), rot.quat_multiply(p[None], q[None])[0], atol=1e-14)
        np.testing.assert_allclose(kernels.quat_normalize(p), rot.quat_normalize(p[None])[0], atol=1e-15)
        np.testing.assert_allclose(kernels.quat_from_rotvec(rv), rot.quat_from_rotvec(rv[None])[0], atol=1e-14)
        u = kernels.quat_normalize(p)
        np.testing.assert_allclose(kernels.quat_to_matrix(u), rot.quat_to_matrix(u[None])[0], atol=1e-14)
