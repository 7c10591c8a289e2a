"""Gyro clip detection and peak restoration: synthetic known answers, the
estimators' setting, and the clipping found in real recordings."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data import load_recording
from footnav.data.model import ImuStream, Recording
from footnav.errors import ConfigError
from footnav.estimators import make_estimator
from footnav.preprocessing import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.preprocessing.saturation import CHANNELS, clip_level
from tests.conftest import require_dataset

RATE = 200.0


def _swings(heights, axis=1, sign=1, seed=0, n_per=200, width=0.03):
    """A gyro with one Gaussian rate pulse per second on ``axis`` (rad/s peaks
    ``heights``), small pulses on the other axes and white noise."""
    rng = np.random.default_rng(seed)
    n = n_per * len(heights)
    t = np.arange(n) / RATE
    gyro = rng.normal(0.0, 0.01, (n, 3))
    for i, h in enumerate(heights):
        c = (i + 0.5) * n_per / RATE
        pulse = np.exp(-0.5 * ((t - c) / width) ** 2)
        gyro[:, axis] += sign * h * pulse
        gyro[:, (axis + 1) % 3] += 0.3 * h * pulse * rng.uniform(0.3, 1.0)
    accel = np.tile([0.0, 0.0, -9.81], (n, 1))
    return t, gyro, accel


def _clip(gyro, axis, level, sign=1, jitter=0.02, seed=1):
    """Clip one signed channel at ``level`` with a small calibration jitter on the
    plateau (a calibrated sensor's clip is not perfectly flat)."""
    rng = np.random.default_rng(seed)
    out = gyro.copy()
    x = sign * out[:, axis]
    over = x > level
    x[over] = level + rng.uniform(-jitter, jitter, over.sum())
    out[:, axis] = sign * x
    return out


def test_clip_level_finds_a_pile_up_and_ignores_a_smooth_tail():
    heights = np.random.default_rng(2).uniform(9.0, 12.0, 30)
    _, gyro, _ = _swings(heights)
    clipped = _clip(gyro, 1, 8.7)
    lv = clip_level(clipped[:, 1], band=0.3, min_peaks=3, pile_ratio=2.0, min_level=2.0)
    assert lv is not None and 8.4 <= lv <= 8.72
    assert clip_level(gyro[:, 1], band=0.3, min_peaks=3, pile_ratio=2.0, min_level=2.0) is None
    assert clip_level(-clipped[:, 1], band=0.3, min_peaks=3, pile_ratio=2.0, min_level=2.0) is None  # other sign
    assert clip_level(np.zeros(10), 0.3, 3, 2.0, 2.0) is None
    # peaks of one height pile up below the extreme too, but their flanks predict their tops
    _, same, _ = _swings(np.full(30, 10.0))
    assert clip_level(same[:, 1], band=0.3, min_peaks=3, pile_ratio=2.0, min_level=2.0) is None
    assert clip_level(_clip(same, 1, 9.0)[:, 1], band=0.3, min_peaks=3, pile_ratio=2.0, min_level=2.0) is not None


@pytest.mark.parametrize("axis,sign", [(1, 1), (1, -1), (0, -1)])
def test_restoration_recovers_most_of_the_lost_rotation(axis, sign):
    heights = np.random.default_rng(3).uniform(9.5, 11.5, 25)
    t, gyro, accel = _swings(heights, axis=axis, sign=sign)
    clipped = _clip(gyro, axis, 8.7, sign=sign)
    stream = ImuStream("imu", t, clipped, accel)
    d = GyroDesaturation().run(stream)
    ch = CHANNELS.index((axis, sign))
    assert np.isfinite(d.levels_[ch]) and np.sum(np.isfinite(d.levels_)) == 1
    lost = np.sum(np.abs(gyro[:, axis] - clipped[:, axis])) / RATE  # rad
    left = np.sum(np.abs(gyro[:, axis] - d.stream_.gyro[:, axis])) / RATE
    assert lost > 1.0  # the clip costs > 1 rad over the 25 swings
    assert left < 0.25 * lost
    assert np.max(np.abs(d.stream_.gyro[:, axis])) <= d.max_gain * d.levels_[ch] + 1e-12
    assert d.restored_ > 0 and d.saturated_[:, axis].sum() >= d.restored_ // 2
    # the other axes and the accelerometer pass through untouched
    others = [a for a in range(3) if a != axis]
    assert np.array_equal(d.stream_.gyro[:, others], clipped[:, others])
    assert np.array_equal(d.stream_.accel, accel)


def test_an_unclipped_stream_is_returned_unchanged():
    heights = np.random.default_rng(4).uniform(6.0, 11.0, 20)
    t, gyro, accel = _swings(heights)
    stream = ImuStream("imu", t, gyro, accel)
    d = GyroDesaturation()
    assert d.apply(stream) is stream
    assert np.all(np.isnan(d.levels_)) and d.restored_ == 0
    rec = Recording((stream,))
    assert desaturate_recording(rec, d) is rec
    assert desaturate_recording(rec, None) is rec


def test_explicit_levels_restore_only_the_named_channel():
    heights = np.random.default_rng(5).uniform(9.5, 11.5, 10)
    t, gyro, accel = _swings(heights)
    clipped = _clip(gyro, 1, 8.7)
    d = GyroDesaturation(levels=[None, None, 8.6, None, None, None])
    out = d.apply(ImuStream("imu", t, clipped, accel))
    assert np.isnan(d.levels_[[0, 1, 3, 4, 5]]).all() and d.levels_[2] == 8.6
    assert np.max(out.gyro[:, 1]) > 9.5


@pytest.mark.parametrize("kw", [{"levels": "some"}, {"levels": [1, 2, 3]}, {"levels": [None] * 5 + [-1.0]},
                                {"band": 0.0}, {"max_gain": 0.5}, {"neighbours": 0}, {"shape": "cubic"}])
def test_bad_settings_are_config_errors(kw):
    with pytest.raises(ConfigError, match="gyro-desaturation"):
        GyroDesaturation(**kw)


def test_estimators_take_the_setting_from_json_values():
    graph = make_estimator("graph")
    for name in ("pns", "ekf", "ekf-rts", "graph's stance pipeline"):
        est = make_estimator(name) if name != "graph's stance pipeline" else graph.stance
        assert est.desaturation is None
        est.set_params(desaturation=True)
        assert isinstance(est.desaturation, GyroDesaturation)
        est.set_params(desaturation__band=0.2)
        assert est.desaturation.band == 0.2
        assert est.get_params()["desaturation"]["name"] == "gyro-desaturation"
        est.set_params(desaturation={"name": "gyro-desaturation", "pile_ratio": 3.0})  # a get_params round trip
        assert est.desaturation.pile_ratio == 3.0
        est.set_params(desaturation=False)
        assert est.desaturation is None
    with pytest.raises(ConfigError, match="desaturation takes"):
        as_desaturation({"bandwidth": 1}, "graph")
    with pytest.raises(ConfigError, match="desaturation must be"):
        as_desaturation("yes", "graph")


# ----------------------------------------------------------------- real data


def test_pyshoe_gyro_clips_near_9_rad_s_and_restoration_helps_the_graph():
    """The 3DM-GX3-25 in pyshoe-vicon piles up near -8.9 rad/s on y in brisk
    trials; restoring the peaks cuts the smoother's pyshoe-style error on the
    stairs trial 2017-12-15-17-59-50 from 0.137 m to 0.072 m without the gyro trust
    limit (with it, the default for this sensor: 0.079 → 0.049 m)."""
    root = require_dataset("pyshoe-vicon")
    from footnav.eval.metrics import estimate_at_truth, pyshoe_error

    rec = load_recording(root / "2017-11-27-11-22-22.mat")
    d = GyroDesaturation()
    d.apply(rec.primary)
    assert 8.8 < d.levels_[CHANNELS.index((1, -1))] < 9.2
    assert np.isnan(d.levels_[CHANNELS.index((1, 1))])  # the positive side does not clip
    rec = load_recording(root / "2017-12-15-17-59-50.mat")
    errs = []
    for setting in (None, True):
        traj = make_estimator("graph", stance__desaturation=setting, compute_covariance=False, stance__trust_limit=None).estimate(rec)
        _, est, true = estimate_at_truth(traj, rec.truth)
        errs.append(pyshoe_error(est, true))
    assert errs[1] < 0.6 * errs[0], errs


def test_llio_gx5_clips_at_its_500_deg_s_range():
    root = require_dataset("llio-own")
    rec = load_recording(root / "SensorConnectData_35.csv")
    d = GyroDesaturation()
    d.apply(rec.primary)
    found = d.levels_[[CHANNELS.index((1, 1)), CHANNELS.index((1, -1))]]
    assert np.all((found > 8.3) & (found < np.radians(500.0) + 0.1)), found
