"""Validation checks on synthetic streams with known defects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.data.model import GroundTruth, ImuStream, Recording
from footnav.data.validation import (
    check_timestamps,
    check_units,
    find_static_periods,
    merge_duplicate_times,
    resample_recording,
    resample_uniform,
    saturation_warnings,
    timing_report,
    timing_warnings,
    validate_stream,
)
from footnav.errors import DataError


def _walk(n=2000, fs=100.0, seed=0):
    """Rest 0-3 s, then 1 Hz 'steps' (0.6 s swing, 0.4 s stance), z down."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    phase = t % 1.0
    swing = (t > 3.0) & (phase < 0.6)
    gyro = rng.normal(0, 0.002, (n, 3))
    gyro[:, 1] += swing * 5.0 * np.sin(np.pi * phase / 0.6)
    acc = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    acc[:, 0] += swing * 6.0 * np.sin(2 * np.pi * phase / 0.6)
    return ImuStream("imu0", t, gyro, acc, nominal_rate_hz=fs)


def test_static_periods_are_the_rest_and_the_stances():
    s = _walk()
    iv = find_static_periods(s, min_duration_s=0.1)
    t = s.t
    assert iv[0, 0] == 0 and t[iv[0, 1] - 1] == pytest.approx(3.0, abs=0.15)
    # one stance (0.4 s, minus the window edges) per step after the rest
    later = iv[1:]
    assert 14 <= len(later) <= 17
    assert np.all((t[later[:, 0]] % 1.0 > 0.55) & (t[later[:, 0]] % 1.0 < 0.75))


def test_units_g_and_degs_are_named():
    s = _walk()
    with pytest.raises(DataError, match="looks like g"):
        check_units(dataclasses.replace(s, accel=s.accel / 9.81))
    with pytest.raises(DataError, match="deg/s"):
        check_units(dataclasses.replace(s, gyro=np.rad2deg(s.gyro)))
    check_units(s)


def test_timestamps_duplicates_decreasing_and_gaps():
    t = np.arange(10) * 0.01
    with pytest.raises(DataError, match="duplicate") as e:
        check_timestamps(np.r_[t[:5], t[4], t[5:]])
    assert e.value.sample == 5
    with pytest.raises(DataError, match="decreasing"):
        check_timestamps(np.r_[t[:5], 0.02, t[6:]])
    with pytest.raises(DataError, match="timestamp"):
        check_timestamps(np.r_[t[:3], np.nan, t[4:]])
    gappy = np.r_[t, 0.2 + t]  # one 0.11 s gap
    rep = timing_report(gappy, 100.0)
    assert len(rep["gaps"]) == 1 and rep["gaps"][0]["sample"] == 10
    assert rep["rate_hz"]["median"] == pytest.approx(100.0)
    assert rep["rate_hz"]["min"] == pytest.approx(1 / 0.11)


def test_rate_drop_is_reported():
    dt = np.full(400, 0.01)
    dt[200:240] = 0.0133  # 75 Hz for 0.5 s
    t = np.r_[0.0, np.cumsum(dt)]
    s = dataclasses.replace(_walk(401), t=t)
    w = timing_warnings(s)
    assert any("rate drop" in x and "75.2 Hz" in x for x in w)


def test_saturation_flat_top_is_reported():
    s = _walk()
    g = s.gyro.copy()
    g[:, 1] = np.minimum(g[:, 1], 4.363)  # a 250 °/s range clips the swing peaks
    w = saturation_warnings(dataclasses.replace(s, gyro=g))
    assert any("gyro axis y is flat at 4.363" in x for x in w)
    assert saturation_warnings(s) == []


def test_nan_sample_named():
    s = _walk()
    a = s.accel.copy()
    a[777, 2] = np.inf
    with pytest.raises(DataError) as e:
        validate_stream(dataclasses.replace(s, accel=a))
    assert e.value.sample == 777 and e.value.column == "accel_z"


def test_merge_duplicates_policy():
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.2, 0.2, 0.3])
    v = np.arange(7.0)[:, None] * [1.0, 2.0]
    tu, vm, removed, differing = merge_duplicate_times(t, v)
    np.testing.assert_array_equal(tu, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(vm[:, 0], [0.0, 1.5, 4.0, 6.0])
    assert removed == 3 and differing == 2


def test_resample_uniform_and_truth_indices():
    s = _walk(1000)
    jitter = s.t + np.r_[0, np.random.default_rng(1).uniform(-0.002, 0.002, 998), 0]
    s = dataclasses.replace(s, t=jitter)
    r = resample_uniform(s, 50.0)
    np.testing.assert_allclose(np.diff(r.t), 0.02)
    assert r.n_samples == int((s.t[-1] - s.t[0]) * 50) + 1
    # linear data pass the anti-aliasing filter and the interpolation (the filter's
    # edge transient aside: its first and last few samples; on uniform stamps, since
    # the filter takes the samples as uniform)
    u = _walk(1000)
    lin = dataclasses.replace(u, accel=np.column_stack([u.t, 2 * u.t, -9.81 + 0 * u.t]))
    ru = resample_uniform(lin, 50.0)
    np.testing.assert_allclose(ru.accel[10:-10, 1], 2 * ru.t[10:-10], atol=1e-9)
    np.testing.assert_allclose(ru.accel[:, 1], 2 * ru.t, atol=1e-4)
    rec = Recording((s,), truth=GroundTruth(footprint_indices=[100, 500], footprints=[[0, 0], [1, 0]],
                                          zero_velocity={"x": s.t < 3.0}))
    rr = resample_recording(rec, 50.0)
    np.testing.assert_array_equal(rr.truth.footprint_indices, [50, 250])
    assert rr.truth.zero_velocity["x"].sum() == pytest.approx(150, abs=1)
    with pytest.raises(DataError):
        resample_uniform(s, 0)
    # before: a 5 s gap was filled with 5 s of interpolated motion, silently
    gap = dataclasses.replace(s, t=np.where(np.arange(s.n_samples) >= 600, s.t + 5.0, s.t))
    with pytest.raises(DataError, match=r"has a 5.\d+ s gap after t = 5.9\d+ s; resampling would invent the motion"):
        resample_uniform(gap, 50.0)


def test_resampling_to_a_lower_rate_filters_what_would_alias():
    """Before: point samples at the lower rate folded a 40 Hz tone into 10 Hz at full
    amplitude. A 2 Hz tone (a stride's band) passes; 40 Hz, above the new 25 Hz
    Nyquist frequency, is cut; a higher rate is not filtered."""
    t = np.arange(2000) / 200.0
    tone = lambda f: np.column_stack([np.sin(2 * np.pi * f * t)] * 3)
    s = ImuStream("imu0", t, tone(2.0) + tone(40.0), tone(2.0), nominal_rate_hz=200.0)
    r = resample_uniform(s, 50.0)
    inner = slice(50, -50)
    np.testing.assert_allclose(r.accel[inner, 0], np.sin(2 * np.pi * 2.0 * r.t[inner]), atol=0.01)
    assert np.abs(r.gyro[inner, 0] - np.sin(2 * np.pi * 2.0 * r.t[inner])).max() < 0.01  # 40 Hz gone
    up = resample_uniform(s, 400.0)  # upsampling: interpolation only
    np.testing.assert_allclose(up.gyro[::2], s.gyro, atol=1e-12)


def test_gyro_accel_agreement_detects_a_mirrored_gyro():
    from footnav.data.readers import load_recording
    from footnav.data.validation import frame_warnings, gyro_accel_agreement
    from tests.conftest import require_dataset

    d = require_dataset("pyshoe-vicon")
    s = load_recording(d / "2017-11-22-11-22-03.mat").primary
    ok = gyro_accel_agreement(s)
    assert ok["pairs"] >= 10 and ok["as_read"] < 10.0 and ok["as_read"] < 0.3 * ok["negated"]
    assert frame_warnings(s) == []
    # swap gyro x and y (a left-handed gyro frame): the check flags it
    bad = dataclasses.replace(s, gyro=s.gyro[:, [1, 0, 2]])
    b = gyro_accel_agreement(bad)
    assert b["as_read"] > 3 * ok["as_read"]
    flipped = dataclasses.replace(s, gyro=-s.gyro)
    assert any("wrong way" in w for w in frame_warnings(flipped))
