"""Graph smoother on a synthetic 4-IMU array with known biases and mountings."""

from __future__ import annotations


import numpy as np
import pytest

from footnav.estimators.graph import GraphSmoother
from footnav.detectors.labels import LabelDetector
from footnav.detectors.stance_pipeline import StancePipeline
from footnav.rotations import euler_to_quat
from tests.estimators.graph_synthetic import array_recording




MOUNTINGS = [
    euler_to_quat(0.0, 0.0, 0.0),
    euler_to_quat(np.pi, 0.0, 0.0),
    euler_to_quat(0.0, 0.0, np.pi / 2),
    euler_to_quat(0.3, -0.2, -2.0),
]
GYRO_BIAS = np.array([[0.004, -0.003, 0.002], [-0.002, 0.005, -0.004], [0.003, 0.002, 0.005], [-0.005, -0.004, -0.002]])
ACCEL_BIAS = np.array([[0.05, -0.04, 0.03], [-0.03, 0.06, -0.05], [0.04, 0.03, 0.06], [-0.06, -0.05, -0.03]])

# per-sample white noise at 200 Hz: large enough that sensor errors, not the
# simulator's discretisation, dominate a single IMU's error
GYRO_NOISE = 5e-3
ACCEL_NOISE = 0.05


def _smoother(**kw):
    # generic-mems priors: gyro 0.5 °/s, accel 0.1 m/s² (1 σ), the simulated biases are
    # within them. Gravity is given (estimating it from the stance norm absorbs the
    # z accel bias); the standard backend matches the simulator's first-order
    # mechanisation (the Galilean one integrates differently and is biased here).
    return GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), sensor="generic-mems", bias_prior_scale=1.0, accel_noise=0.01,
                         gyro_noise=GYRO_NOISE / np.sqrt(200.0), gravity=9.80665, backend="standard", **kw)


@pytest.fixture(scope="module")
def array_run():
    rec, truth = array_recording(MOUNTINGS, GYRO_BIAS, ACCEL_BIAS, seed=1, n_steps=24, gyro_noise=GYRO_NOISE, accel_noise=ACCEL_NOISE)
    est = _smoother(array_mode="units")  # one bias chain per unit: each unit's bias is a state
    traj = est.estimate(rec)
    return rec, truth, traj


@pytest.fixture(scope="module")
def fused_run():
    rec, truth = array_recording(MOUNTINGS, GYRO_BIAS, ACCEL_BIAS, seed=1, n_steps=24, gyro_noise=GYRO_NOISE, accel_noise=ACCEL_NOISE)
    return rec, _smoother(array_mode="fused").estimate(rec)


def _pos_rmse(traj, rec):
    e = traj.position - (rec.truth.position - rec.truth.position[0])
    return float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))))


def test_each_sensor_bias_recovered_within_3_sigma(array_run):
    rec, _, traj = array_run
    for i, s in enumerate(rec.streams):
        for kind, true in (("gyro", GYRO_BIAS[i]), ("accel", ACCEL_BIAS[i])):
            est = traj.extras[f"{kind}_bias/{s.name}"][-1]
            sig = traj.extras[f"{kind}_bias_sigma/{s.name}"][-1]
            z = np.abs(est - true) / sig
            assert np.all(z < 3.0), f"{s.name} {kind} bias {est} vs true {true}, sigma {sig}"
            # and the estimate is informative: sigma well below the prior
            prior = 0.5 * np.pi / 180 if kind == "gyro" else 10e-3 * 9.80665
            assert np.all(sig < prior)


def test_array_beats_every_single_imu(array_run):
    rec, _, traj = array_run
    err_array = _pos_rmse(traj, rec)
    singles = []
    for s in rec.streams:
        single = rec.with_streams([s])
        singles.append(_pos_rmse(_smoother().estimate(single), single))
    assert err_array < min(singles), (err_array, singles)


def test_array_output_attitude_is_the_body_frame(array_run):
    rec, truth, traj = array_run
    # quaternion distance to the true body attitude
    dot = np.abs(np.sum(traj.attitude * truth["q"], axis=1))
    ang = 2 * np.arccos(np.clip(dot, 0, 1))
    assert np.percentile(ang, 95) < 0.02


def test_streams_on_another_time_grid_are_resampled_or_refused():
    import dataclasses

    from footnav.errors import DataError

    rec, _ = array_recording(MOUNTINGS[:2], GYRO_BIAS[:2], ACCEL_BIAS[:2], seed=2, n_steps=6)
    a, b = rec.streams
    # the second unit sampled 1 ms later: interpolated onto the primary's instants
    shifted = dataclasses.replace(b, t=b.t + 0.001)
    est = _smoother()
    same = est.estimate(rec)
    moved = _smoother().estimate(rec.with_streams([a, shifted]))
    assert np.max(np.abs(moved.position - same.position)) < 0.02
    # a unit that stops early cannot be aligned by interpolation
    short = b.slice(0, b.n_samples // 2)
    with pytest.raises(DataError, match="align the array first"):
        _smoother().estimate(rec.with_streams([a, short]))


def test_array_run_reports_each_units_weight_noise_scale_and_calibration(array_run):
    rec, _, traj = array_run
    names = [s.name for s in rec.streams]
    w = np.array([traj.extras[f"unit_weight/{n}"] for n in names])
    assert w.shape == (4, 1) and np.sum(w) == pytest.approx(1.0)
    # four units of the same quality: equal shares, unit noise scales
    np.testing.assert_allclose(w[:, 0], 0.25, atol=0.02)
    for n in names:
        assert traj.extras[f"noise_scale/{n}"].shape == (2,)
        A = traj.extras[f"gyro_calibration/{n}"]
        assert A.shape == (3, 3) and np.max(np.abs(A - np.eye(3))) < 0.02  # the simulation has no scale error


def test_fused_array_beats_every_single_imu_and_recovers_each_units_bias(fused_run):
    rec, traj = fused_run
    singles = [_pos_rmse(_smoother().estimate(rec.with_streams([s])), rec) for s in rec.streams]
    assert _pos_rmse(traj, rec) < min(singles)
    for i, s in enumerate(rec.streams):
        # per-unit bias = the virtual IMU's minus the unit's relative offset (in its own frame)
        np.testing.assert_allclose(traj.extras[f"gyro_bias/{s.name}"][-1], GYRO_BIAS[i], atol=1.5e-3)
        np.testing.assert_allclose(traj.extras[f"accel_bias/{s.name}"][-1], ACCEL_BIAS[i], atol=0.03)
    w = [float(traj.extras[f"unit_weight/{s.name}"][0]) for s in rec.streams]
    assert sum(w) == pytest.approx(1.0) and min(w) > 0.15
