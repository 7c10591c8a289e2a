"""Relative orientation of array members from gyro vectors (Kabsch/Wahba)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.arrays.calibration import RelativeCalibration, kabsch
from footnav.arrays.fusion import body_array
from footnav.data.simulate import simulate
from footnav.errors import DataError
from footnav.rotations import (
    IDENTITY,
    quat_conjugate,
    quat_from_rotvec,
    quat_multiply,
    quat_to_matrix,
    quat_to_rotvec,
)
from footnav.sensors import DEG


def _angle(q1, q2):
    return float(np.linalg.norm(quat_to_rotvec(quat_multiply(quat_conjugate(q1), q2))))


def test_kabsch_recovers_a_known_rotation_against_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    a = rng.normal(size=(200, 3))
    R = Rotation.from_rotvec([0.3, -1.1, 2.0]).as_matrix()
    b = a @ R.T + rng.normal(0, 1e-3, a.shape)
    est = kabsch(a, b)
    np.testing.assert_allclose(est, R, atol=1e-3)
    ref, _ = Rotation.align_vectors(b, a)
    np.testing.assert_allclose(est, ref.as_matrix(), atol=1e-9)
    assert np.linalg.det(est) == pytest.approx(1.0)


@pytest.fixture(scope="module")
def array4():
    return simulate("track", 4, degraded=1, seed=9, synchronous=True)


def test_mountings_recovered_without_knowing_the_bracket(array4):
    """Members' true mountings (nominal 0°/180° plus ~1° bracket errors) recovered
    from data alone, starting from identity mountings."""
    units = array4.metadata["units"]
    unknown = array4.with_streams([dataclasses.replace(s, mounting=IDENTITY) for s in array4.streams])
    cal = RelativeCalibration().fit(unknown)
    q_ref_true = np.array(units[0]["mounting_true"])
    for q_rel, u in zip(cal.rotations_, units):
        # sensor i → reference sensor, truth: conj(q_ref) ⊗ q_i
        truth = quat_multiply(quat_conjugate(q_ref_true), np.array(u["mounting_true"]))
        # the units' own axis misalignment (0.2° 1-σ, × 5 when degraded) is not a
        # rotation and bounds what any rotation fit can do
        assert _angle(q_rel, truth) < (2.0 if u["degraded"] else 0.5) * DEG
    assert cal.residual_rad_s_[0] < 1e-9
    assert all(0 < c <= 1 for c in cal.condition_)  # mostly pitch: roll and yaw are weaker but present


def test_mountings_recovered_exactly_without_sensor_axis_errors():
    from footnav.data.simulate import UnitErrors

    rec = simulate("track", 3, seed=4, synchronous=True,
                   errors=UnitErrors(misalignment_sigma=0.0, gyro_scale_sigma=0.0, gyro_nonlinearity=0.0))
    cal = RelativeCalibration().fit(rec)
    units = rec.metadata["units"]
    q_ref = np.array(units[0]["mounting_true"])
    for q_rel, u in zip(cal.rotations_, units):
        truth = quat_multiply(quat_conjugate(q_ref), np.array(u["mounting_true"]))
        assert _angle(q_rel, truth) < 0.02 * DEG


def test_calibrated_mountings_make_members_agree(array4):
    # mountings perturbed by 5° each: fusion in the body frame would be off
    rng = np.random.default_rng(1)
    wrong = array4.with_streams([dataclasses.replace(s, mounting=quat_multiply(s.mounting, quat_from_rotvec(rng.normal(0, 5 * DEG, 3))))
                                 for s in array4.streams])
    before = body_array(wrong)
    after = body_array(RelativeCalibration().fit_transform(wrong))
    spread = lambda a: np.sqrt(np.mean((a.gyro[1:3] - a.gyro[0]) ** 2))  # noqa: E731
    assert spread(after) < 0.2 * spread(before)
    # the calibration is relative to the reference's frame: its mounting is kept
    np.testing.assert_allclose(RelativeCalibration().fit_transform(wrong).streams[0].mounting,
                               wrong.streams[0].mounting, atol=1e-9)


def test_calibration_needs_motion_and_one_time_base():
    still = simulate("static", 2, seed=0, synchronous=True, duration_s=20.0)
    with pytest.raises(DataError, match="turn faster"):
        RelativeCalibration().fit(still)
    with pytest.raises(DataError, match="align"):
        RelativeCalibration().fit(simulate("corridor", 2, seed=0))


def test_transform_records_the_estimate(array4):
    out = RelativeCalibration().fit_transform(array4)
    meta = out.metadata["relative_calibration"]
    assert len(meta["mountings"]) == 4 and len(meta["residual_rad_s"]) == 4
    R = quat_to_matrix(np.array(meta["mountings"][1]))
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)


def test_relative_scale_misalignment_maps_every_unit_onto_the_weighted_mean_unit():
    from footnav.arrays.calibration import relative_scale_misalignment

    rng = np.random.default_rng(5)
    N = 4000
    x = np.cumsum(rng.normal(0, 0.3, (N, 3)), axis=0) % 6 - 3 + np.array([0.0, 0.0, 9.8])
    K = [np.eye(3) + rng.normal(0, 0.01, (3, 3)) for _ in range(3)]
    K.append(np.eye(3) + rng.normal(0, 0.05, (3, 3)))  # the poor unit: 5x
    noise = [0.01, 0.01, 0.01, 0.05]
    b = rng.normal(0, 0.1, (4, 3))
    meas = np.stack([x @ k.T + bi + rng.normal(0, s, x.shape) for k, bi, s in zip(K, b, noise)])
    A, d, sigma = relative_scale_misalignment(meas)
    # σ per unit from the three-cornered hat: the poor one stands out
    assert sigma[3] / np.median(sigma[:3]) == pytest.approx(5.0, rel=0.2)
    w = 1 / sigma**2
    w /= w.sum()
    Kbar = np.einsum("m,mij->ij", w, np.array(K))
    for i in range(4):
        # each corrected unit reads the weighted-mean unit's scale and misalignment
        np.testing.assert_allclose(A[i] @ K[i], Kbar, atol=2e-3)
    # the mean unit is within the good units' own spread of the truth, the poor one barely counts
    assert np.max(np.abs(Kbar - np.eye(3))) < np.max(np.abs(np.array(K[:3]) - np.eye(3)))
    with pytest.raises(DataError, match="two or more members"):
        relative_scale_misalignment(meas[:1])
