"""Semi-real arrays: a real recording seen through per-unit error models."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.simulate.semireal import SemiRealErrors, semireal_array
from footnav.errors import ConfigError
from tests.conftest import require_dataset


@pytest.fixture(scope="module")
def trial():
    from footnav.data import load_recording

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(d / "2017-11-22-11-30-14.mat")
    return rec.with_streams([rec.primary.slice(0, 3000)])  # 15 s


def test_error_free_units_reproduce_the_recording_shifted(trial):
    zero = SemiRealErrors(**{k: 0.0 for k in ("gyro_scale_sigma", "accel_scale_sigma", "misalignment_sigma",
                                              "gyro_bias_sigma", "accel_bias_sigma", "gyro_bias_instability",
                                              "accel_bias_instability", "gyro_noise", "accel_noise")})
    arr = semireal_array(trial, 3, seed=0, errors=zero, offsets_samples=(0, 37, -52), drift_ppm=(0, 0, 0))
    src = trial.primary
    np.testing.assert_array_equal(arr.streams[0].gyro, src.gyro)
    # +37 samples: the unit's sample k is the recording's sample k - 37, stamped t_k
    s1 = arr.streams[1]
    np.testing.assert_array_equal(s1.t, src.t[37:])
    np.testing.assert_array_equal(s1.gyro, src.gyro[:-37])
    s2 = arr.streams[2]
    np.testing.assert_array_equal(s2.t, src.t[:-52])
    np.testing.assert_array_equal(s2.accel, src.accel[52:])


def test_units_carry_their_errors_and_the_truth_keeps_them(trial):
    arr = semireal_array(trial, 4, seed=3, drift_ppm=(0, 0, 0, 0))
    src = trial.primary
    units = arr.metadata["units"]
    assert [u["degraded"] for u in units] == [False, False, False, True]
    # unit 0 (offset 0): y = K x + b(t) + w, clipped at the recording's own peak
    K = np.array(units[0]["gyro"]["matrix"])
    b = arr.truth.extras["true_gyro_bias/imu0"]
    assert b.shape == (src.n_samples, 3)
    resid = arr.streams[0].gyro - (src.gyro @ K.T + b)
    unclipped = np.all(np.abs(arr.streams[0].gyro) < np.max(np.abs(src.gyro)), axis=1)
    assert np.std(resid[unclipped]) == pytest.approx(0.01, rel=0.1)  # white noise per 200-Hz sample
    assert np.max(np.abs(arr.streams[0].gyro)) <= np.max(np.abs(src.gyro)) + 1e-12  # re-clipped
    assert np.max(np.abs(K - np.eye(3))) > 1e-3  # scale factor / misalignment present
    # the degraded unit's constant bias and noise are 5x larger (in distribution)
    acc_bias = [np.linalg.norm(u["accel"]["turn_on_bias"]) for u in units]
    assert np.mean(arr.truth.extras["true_accel_bias/imu3"], axis=0) == pytest.approx(
        units[3]["accel"]["turn_on_bias"], abs=0.15)
    assert acc_bias[3] > 0.05
    # same arguments, same array
    again = semireal_array(trial, 4, seed=3, drift_ppm=(0, 0, 0, 0))
    np.testing.assert_array_equal(again.streams[2].accel, arr.streams[2].accel)


def test_drift_resamples_the_real_signal_at_the_unit_instants(trial):
    zero = SemiRealErrors(gyro_scale_sigma=0, accel_scale_sigma=0, misalignment_sigma=0, gyro_bias_sigma=0,
                          accel_bias_sigma=0, gyro_bias_instability=0, accel_bias_instability=0, gyro_noise=0,
                          accel_noise=0)
    arr = semireal_array(trial, 2, seed=0, errors=zero, offsets_samples=(0, 10), drift_ppm=(0, 2000.0))
    s = arr.streams[1]
    k = np.searchsorted(trial.primary.t, s.t)
    u = (k - 10) / (1 + 2e-3)
    tau = np.interp(u, np.arange(trial.primary.n_samples), trial.primary.t)
    # at the true instants the unit reads the recording (cubic spline, exact at the samples)
    ref = np.interp(tau, trial.primary.t, np.linalg.norm(trial.primary.gyro, axis=1))
    err = np.linalg.norm(s.gyro, axis=1) - ref
    assert np.median(np.abs(err)) < 0.02 * np.median(np.abs(ref))


def test_bad_settings_are_refused(trial):
    with pytest.raises(ConfigError, match="unit 0"):
        semireal_array(trial, 2, offsets_samples=(5, 0), drift_ppm=(0, 0))
    with pytest.raises(ConfigError, match="need 4 clock offsets"):
        semireal_array(trial, 4, offsets_samples=(0, 1))
    with pytest.raises(ConfigError, match="gyro_noise"):
        SemiRealErrors(gyro_noise=-1.0)


def test_simulated_arrays_carry_each_units_true_bias_in_the_truth():
    from footnav.data.simulate import simulate

    rec = simulate("corridor", 2, seed=4, synchronous=True)
    for k, unit in enumerate(rec.metadata["units"]):
        b = rec.truth.extras[f"true_gyro_bias/imu{k}"]
        assert b.shape == (rec.primary.n_samples, 3)
        np.testing.assert_allclose(b.mean(axis=0), unit["gyro"]["bias_mean"], atol=1e-9)
        assert rec.truth.extras[f"true_accel_bias/imu{k}"].shape == (rec.primary.n_samples, 3)
