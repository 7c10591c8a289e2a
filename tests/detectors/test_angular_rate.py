"""The thesis's angular-rate gait-phase detector (3.13/3.14 with hysteresis)."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.model import ImuStream
from footnav.detectors import make_detector
from footnav.detectors.angular_rate import AngularRateDetector, angular_rate_metric, hysteresis
from footnav.errors import ConfigError, DataError


def _stream(gyro):
    gyro = np.asarray(gyro, float)
    n = len(gyro)
    return ImuStream("imu0", np.arange(n) * 0.01, gyro, np.tile([0, 0, -9.81], (n, 1)))


def test_metrics_match_equations():
    g = np.array([[0.3, 0.4, 1.2], [1.0, 2.0, 2.0]])
    assert np.allclose(angular_rate_metric(g, "xy"), [0.5, np.sqrt(5.0)])  # (3.13)
    assert np.allclose(angular_rate_metric(g, "xyz"), [0.25 + 1.44, 9.0])  # (3.14)


def test_hysteresis_needs_n_consecutive_samples():
    below = np.array([1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0, 1, 1], bool)
    out = hysteresis(below, 3)
    # swing declared on the 3rd consecutive "above" sample (index 7), stance back
    # on the 3rd consecutive "below" (index 10); shorter excursions are ignored
    expected = np.array([1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 1], bool)
    assert np.array_equal(out, expected)
    assert np.array_equal(hysteresis(below, 1), below)


def test_detector_on_a_step_profile_and_its_intervals():
    n = 200
    gyro = np.zeros((n, 3))
    gyro[50:120, 1] = 3.0  # swing
    gyro[80, 1] = 0.0  # a one-sample dip mid-swing is not a stance
    det = AngularRateDetector(threshold=0.35, n_consecutive=5).run(_stream(gyro))
    assert np.array_equal(det.swing_intervals_, [[54, 124]])
    assert np.array_equal(det.stance_intervals_, [[0, 54], [124, 200]])
    assert det.metric_[60] == pytest.approx(9.0)


def test_xy_metric_ignores_z_rotation():
    gyro = np.zeros((100, 3))
    gyro[20:60, 2] = 5.0  # pure yaw rate
    assert AngularRateDetector(metric="xy").detect(_stream(gyro)).all()
    assert not AngularRateDetector(metric="xyz").detect(_stream(gyro)).all()


def test_registered_and_configurable():
    det = make_detector("angular-rate", threshold=0.5, n_consecutive=3, metric="xy")
    assert isinstance(det, AngularRateDetector)
    assert det.get_params() == {"threshold": 0.5, "n_consecutive": 3, "metric": "xy"}


@pytest.mark.parametrize("params", [{"metric": "xz"}, {"threshold": -1.0}, {"n_consecutive": 0},
                                    {"n_consecutive": 2.5}, {"threshold": "abc"}])
def test_bad_settings_raise_config_error(params):
    with pytest.raises(ConfigError):
        AngularRateDetector(**params)


def test_non_finite_gyro_names_the_sample():
    gyro = np.zeros((10, 3))
    gyro[6, 0] = np.nan
    with pytest.raises(DataError, match="sample 6"):
        AngularRateDetector().detect(_stream(gyro))


@pytest.mark.parametrize("trial", ["2017-11-22-11-22-03", "2017-11-27-11-14-03", "2017-12-15-18-00-13"])
def test_agrees_with_vicon_stance_labels(trial):
    """Per-sample agreement with the pyshoe authors' VICON zero-velocity labels
    (measured 0.85 / 0.94 / 0.90 at threshold 1.0 (rad/s)², N = 10, 200 Hz)."""
    from footnav.data import load_recording
    from tests.conftest import require_dataset

    rec = load_recording(require_dataset("pyshoe-vicon") / f"{trial}.mat")
    det = AngularRateDetector(threshold=1.0, n_consecutive=10).run(rec.primary)
    labels = rec.truth.zero_velocity["vicon_opt"]
    assert np.mean(det.stance_ == labels) > 0.8
    # and it is not trivially all-stance or all-swing
    assert 0.2 < det.stance_.mean() < 0.8
