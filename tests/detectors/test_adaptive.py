"""Adaptive SHOE: the walking threshold for brisk motion, a lower one for gentle
motion, the exact formula in between, and the real recordings it was made for."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data import load_recording
from footnav.data.model import ImuStream
from footnav.detectors import make_detector
from footnav.detectors.adaptive import AdaptiveSHOE
from footnav.detectors.inertial import SHOE
from footnav.errors import ConfigError
from tests.conftest import require_dataset


def _gait(scale: float, n_steps: int = 20, fs: float = 200.0, seed: int = 0) -> ImuStream:
    """1 Hz steps: 0.4 s at rest, a 0.6 s swing whose rate and acceleration are
    ``scale`` × 5 rad/s and 20 m/s² peaks."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(n_steps * fs)) / fs
    phase = t % 1.0
    swing = phase >= 0.4
    s = np.sin(np.pi * (phase - 0.4) / 0.6) * swing
    gyro = rng.normal(0, 0.002, (t.size, 3))
    gyro[:, 1] += scale * 5.0 * s
    acc = np.tile([0.0, 0.0, -9.81], (t.size, 1)) + rng.normal(0, 0.01, (t.size, 3))
    acc[:, 0] += scale * 20.0 * np.sin(2 * np.pi * (phase - 0.4) / 0.6) * swing
    return ImuStream("imu0", t, gyro, acc, nominal_rate_hz=fs)


def test_brisk_motion_keeps_the_walking_threshold():
    walk = _gait(2.0)  # 10 rad/s and 40 m/s² swing peaks, a brisk walk
    det = AdaptiveSHOE(threshold=1e8)
    assert det.applied_threshold(walk) == 1e8
    assert np.array_equal(det.detect(walk), SHOE(threshold=1e8).detect(walk))


def test_gentle_motion_lowers_the_threshold_by_the_formula():
    crawl = _gait(0.08)
    det = AdaptiveSHOE(threshold=1e8)
    stat = det.statistic(crawl)
    expected = 10 ** (np.percentile(np.log10(np.maximum(stat, 1.0)), 90) - 2.2)
    assert expected < 0.3e8
    assert det.applied_threshold(crawl) == pytest.approx(expected)
    assert np.array_equal(det.detect(crawl), stat < expected)
    # the walking threshold calls far more of the gentle swing a stance
    assert SHOE(threshold=1e8).detect(crawl).mean() > det.detect(crawl).mean() + 0.2
    det.run(crawl)
    assert det.threshold_ == pytest.approx(expected)
    # a computed value just under the cap snaps to it
    near = AdaptiveSHOE(threshold=0.9 * 10 ** (np.percentile(np.log10(np.maximum(stat, 1.0)), 90) - 2.2))
    assert near.applied_threshold(crawl) == near.threshold


def test_a_recording_at_rest_stays_in_stance(static_recording):
    det = AdaptiveSHOE()
    assert det.applied_threshold(static_recording.primary) == det.floor
    assert det.detect(static_recording.primary).all()


def test_registry_and_bad_settings():
    assert isinstance(make_detector("shoe-adaptive"), AdaptiveSHOE)
    for kw in ({"margin": 0.0}, {"percentile": 100.0}, {"snap": 1.5}, {"threshold": -1.0}, {"floor": 2e8}):
        with pytest.raises(ConfigError):
            AdaptiveSHOE(**kw)


def test_pyshoe_slow_trials_get_low_thresholds_and_llio_walks_keep_theirs():
    root = require_dataset("pyshoe-vicon")
    det = AdaptiveSHOE()
    # the slow 2018-02-09 trials (authors' optimal SHOE thresholds 7e5-4e6)
    for trial in ("2018-02-09-11-18-04", "2018-02-09-11-19-39"):
        g = det.applied_threshold(load_recording(root / f"{trial}.mat").primary)
        assert 1e5 < g < 1e7, (trial, g)
    # brisk walks and runs keep 1e8
    for trial in ("2017-11-22-11-36-45", "2017-11-27-11-13-41"):
        assert det.applied_threshold(load_recording(root / f"{trial}.mat").primary) == 1e8
    llio = require_dataset("llio-own")
    for w in (31, 35, 38):
        assert det.applied_threshold(load_recording(llio / f"SensorConnectData_{w}.csv").primary) == 1e8


def test_fixed_sensors_keep_the_walking_threshold():
    import numpy as np

    from footnav.data.model import ImuStream, Recording
    from footnav.detectors.adaptive import AdaptiveSHOE
    from footnav.errors import ConfigError

    rng = np.random.default_rng(0)
    n = 2000
    t = np.arange(n) / 200.0
    moving = (np.arange(n) // 100) % 2 == 1  # 0.5 s still, 0.5 s gentle motion
    gyro = rng.normal(0, 1e-3, (n, 3)) + moving[:, None] * 0.3 * np.sin(2 * np.pi * 2 * t)[:, None]
    accel = np.tile([0.0, 0.0, -9.8029], (n, 1)) + rng.normal(0, 1e-3, (n, 3))
    stream = ImuStream("imu0", t, gyro, accel)
    det = AdaptiveSHOE(threshold=3e8, fixed_sensors=["3dm-gx5-25"])
    assert det.fixed_sensors == ("3dm-gx5-25",)
    plain = det.prepare(Recording((stream,), metadata={"sensor_model": "3dm-gx3-25"}))
    fixed = det.prepare(Recording((stream,), metadata={"sensor_model": "3dm-gx5-25"}))
    assert plain.applied_threshold(stream) < 3e8 / 10  # gentle motion: lowered
    assert fixed.applied_threshold(stream) == 3e8
    assert fixed.detect(stream).sum() > plain.detect(stream).sum()
    assert not det._fixed  # prepare returns copies
    for bad in ("3dm-gx5-25", [1]):
        try:
            AdaptiveSHOE(fixed_sensors=bad)
        except ConfigError:
            continue
        raise AssertionError(f"fixed_sensors={bad!r} accepted")
