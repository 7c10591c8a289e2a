"""The FQA against an independent implementation (ahrs) and pinned conventions.

Mapping between ahrs's FQA and footnav: ahrs implements Yun's equations for an
accelerometer that reads ``(0, 0, -1)·g`` level and at rest (its tests build that
vector as the negated NWU gravity reading); footnav's specific force is exactly
that vector, so it is passed unchanged, as is the body-frame field. ``mag_ref`` is
the NED-frame field (only its horizontal part matters) and must be given: ahrs's
default is Munich's field. ahrs normalises the magnetometer array in place in
``estimate``, so copies are passed. Its result is then the body → NED quaternion,
compared up to sign.
"""

from __future__ import annotations

import numpy as np
import pytest

from footnav.estimators.pns.fqa import fqa, level_field_direction
from footnav.rotations import euler_to_quat, quat_normalize, quat_to_matrix

ahrs_filters = pytest.importorskip("ahrs.filters")

FIELD = np.array([0.21, -0.04, 0.43])  # NED, arbitrary unit (inclination ~64°)


def _static(q, field=FIELD, g=9.81):
    R = quat_to_matrix(q)
    accel = np.einsum("nji,j->ni", R, [0.0, 0.0, -g])  # R^T (0, 0, -g)
    mag = np.einsum("nji,j->ni", R, field)
    return accel, mag


def _same_up_to_sign(a, b):
    return np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))


def test_agrees_with_ahrs_on_random_orientations():
    rng = np.random.default_rng(42)
    q = quat_normalize(rng.normal(size=(1500, 4)))
    accel, mag = _static(q)
    ref = ahrs_filters.FQA(acc=accel.copy(), mag=mag.copy(), mag_ref=FIELD.copy()).Q
    ours = fqa(accel, mag, FIELD)
    assert np.max(_same_up_to_sign(ours, ref)) < 1e-6
    # and both recover the true attitude
    assert np.max(_same_up_to_sign(ours, q)) < 1e-6


def test_agrees_with_ahrs_per_sample_call_that_mutates_its_input():
    rng = np.random.default_rng(7)
    q = quat_normalize(rng.normal(size=(50, 4)))
    accel, mag = _static(q, g=1.0)
    est = ahrs_filters.FQA(mag_ref=FIELD.copy())
    for k in range(len(q)):
        m = mag[k].copy()
        ref = est.estimate(accel[k].copy(), m)
        assert not np.allclose(m, mag[k])  # ahrs normalised our copy in place
        assert _same_up_to_sign(fqa(accel[k], mag[k], FIELD)[0], ref) < 1e-6


def test_level_at_rest_is_identity():
    accel = np.array([[0.0, 0.0, -9.81]])
    # magnetometer of a level sensor pointing at the reference direction
    assert np.allclose(fqa(accel, FIELD[None], FIELD)[0], [1, 0, 0, 0], atol=1e-12)
    assert np.allclose(fqa(accel)[0], [1, 0, 0, 0], atol=1e-12)


def test_known_90_degree_yaw():
    # body x points east: R = Rz(90°); the field seen in the body frame is R^T m
    q_true = euler_to_quat(0.0, 0.0, np.pi / 2)
    accel, mag = _static(q_true[None])
    q = fqa(accel, mag, FIELD)[0]
    expected = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    assert _same_up_to_sign(q, expected) < 1e-12
    # the NED field north component appears on the body -y axis
    assert mag[0, 1] == pytest.approx(-FIELD[0])


def test_pitch_and_roll_signs():
    # nose up 30°: the accelerometer x reads +g sin 30°; q is a rotation about +y
    q = fqa(np.array([[9.81 * 0.5, 0.0, -9.81 * np.sqrt(0.75)]]))[0]
    assert _same_up_to_sign(q, [np.cos(np.pi / 12), 0, np.sin(np.pi / 12), 0]) < 1e-12
    # right side down 30°: y reads -g sin 30°; rotation about +x
    q = fqa(np.array([[0.0, -9.81 * 0.5, -9.81 * np.sqrt(0.75)]]))[0]
    assert _same_up_to_sign(q, [np.cos(np.pi / 12), np.sin(np.pi / 12), 0, 0]) < 1e-12


def test_singular_pitch_is_handled():
    # x axis vertical (nose up 90°): roll unobservable, set to 0; finite unit output
    accel = np.array([[9.81, 0.0, 0.0]])
    q = fqa(accel, np.array([[0.4, 0.0, -0.2]]), FIELD)
    assert np.all(np.isfinite(q)) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    R = quat_to_matrix(q[0])
    assert np.allclose(R @ [1.0, 0, 0], [0, 0, -1.0], atol=1e-9)  # body x points up
    # and it still reproduces gravity
    assert np.allclose(R @ accel[0], [0, 0, -9.81], atol=1e-9)


def test_heading_180_degrees_is_a_unit_quaternion():
    q_true = euler_to_quat(0.0, 0.0, np.pi)
    accel, mag = _static(q_true[None])
    q = fqa(accel, mag, FIELD)[0]
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert _same_up_to_sign(q, q_true) < 1e-9


def test_start_reference_gives_zero_heading():
    q_true = euler_to_quat(0.1, -0.2, 1.3)
    accel, mag = _static(q_true[None])
    nx, ny = level_field_direction(*accel[0], *mag[0])
    q = fqa(accel, mag, (nx, ny))[0]
    assert _same_up_to_sign(q, euler_to_quat(0.1, -0.2, 0.0)) < 1e-9


def test_printed_order_composes_roll_pitch_yaw():
    from footnav.rotations import quat_multiply

    rng = np.random.default_rng(5)
    r, p, y = rng.uniform(-1.4, 1.4, (3, 200))
    accel, mag = _static(euler_to_quat(r, p, y))
    zero = np.zeros_like(r)
    expected = quat_multiply(euler_to_quat(r, zero, zero),
                             quat_multiply(euler_to_quat(zero, p, zero), euler_to_quat(zero, zero, y)))
    assert np.max(_same_up_to_sign(fqa(accel, mag, FIELD, order="printed"), expected)) < 1e-9
    # which is not the attitude the angles describe
    assert np.max(_same_up_to_sign(fqa(accel, mag, FIELD, order="printed"), euler_to_quat(r, p, y))) > 0.1
