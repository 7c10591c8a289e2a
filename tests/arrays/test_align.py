"""Time alignment: simulated clocks with offsets and drift, a piecewise clock, and a
real recording shifted against itself."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.arrays.align import ClockModel, TimeAligner, align_recordings
from footnav.data.simulate import simulate
from footnav.errors import DataError
from footnav.rotations import quat_to_matrix
from tests.conftest import require_dataset


@pytest.fixture(scope="module")
def lap():
    # 5-minute lap; units 1..3 with offsets up to ±2 s and drift up to ±200 ppm
    return simulate("track", 4, degraded=1, seed=21)


def _true_unit_time(unit, t_ref):
    return (1 + unit["clock_drift_ppm"] * 1e-6) * t_ref + unit["clock_offset_s"]


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_offsets_and_drift_recovered_within_one_sample_over_a_lap(seed, lap):
    rec = lap if seed == 21 else simulate("track", 4, degraded=1, seed=seed)
    al = TimeAligner().fit(rec.streams)
    t = rec.primary.t
    assert t[-1] - t[0] > 290
    for clock, unit, rep in zip(al.clocks_[1:], rec.metadata["units"][1:], al.report_[1:]):
        err = clock.unit_time(t) - _true_unit_time(unit, t)
        rate = rec.primary.measured_rate_hz
        assert np.max(np.abs(err)) * rate <= 1.0  # the must-show: ≤ 1 sample over the lap
        assert np.max(np.abs(err)) * rate < 0.1  # and in fact far better
        assert rep["offset_s"] == pytest.approx(unit["clock_offset_s"], abs=1e-3)
        assert rep["drift_ppm"] == pytest.approx(unit["clock_drift_ppm"], abs=5.0)
        assert rep["residual_samples_max"] <= 1.0


def test_transform_puts_every_unit_on_the_reference_time_base(lap):
    out = TimeAligner().fit_transform(lap)
    ref = out.primary
    assert len(out.streams) == 4
    for s in out.streams[1:]:
        np.testing.assert_array_equal(s.t, ref.t)
    # in the body frame the resampled gyros agree with the reference one
    R0 = quat_to_matrix(ref.mounting)
    for s in out.streams[1:3]:
        R = quat_to_matrix(s.mounting)
        d = s.gyro @ R.T - ref.gyro @ R0.T
        assert np.sqrt(np.mean(d**2)) < 0.1 * np.sqrt(np.mean(ref.gyro**2))
    # truth follows the trimmed reference
    assert out.truth.position.shape[0] == ref.n_samples
    assert len(out.truth.zero_velocity["truth"]) == ref.n_samples
    assert out.metadata["alignment"]["reference"] == "imu0"


def test_piecewise_clock_follows_a_rate_change():
    rec = simulate("track", 2, seed=4, synchronous=True, timing=None, rate_hz=63.0)
    t = rec.primary.t
    mid = t[len(t) // 2]
    # a unit whose clock runs +300 ppm for the first half, −300 ppm after: a kink
    warped = 0.8 + t + np.where(t < mid, 300e-6 * t, 300e-6 * mid - 300e-6 * (t - mid))
    rec = rec.with_streams([rec.primary, dataclasses.replace(rec.streams[1], t=warped)])
    truth = lambda tt: 0.8 + np.where(tt < mid, 300e-6 * tt, 300e-6 * mid - 300e-6 * (tt - mid))  # noqa: E731
    line = TimeAligner().fit(rec.streams)
    piece = TimeAligner(segment_s=60.0).fit(rec.streams)
    err_line = np.max(np.abs(line.clocks_[1].delta_at(t) - truth(t))) * 63
    err_piece = np.max(np.abs(piece.clocks_[1].delta_at(t) - truth(t))) * 63
    assert err_line > 1.0
    assert err_piece < 0.3


def test_real_recording_shifted_against_itself_recovers_the_shift():
    from footnav.data import load_recording

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(d / "2017-11-22-11-22-03.mat")
    s = rec.primary
    fs = s.measured_rate_hz
    for shift in (1.2345, -0.75):
        a = s.slice(0, s.n_samples - 200)
        b = s.slice(300, s.n_samples)
        b = dataclasses.replace(b, name="shifted", t=b.t + shift)
        al = TimeAligner(window_s=10.0, step_s=5.0).fit([a, b])
        assert al.report_[1]["offset_s"] == pytest.approx(shift, abs=0.01 / fs)  # 1/100 sample
        assert abs(al.report_[1]["drift_ppm"]) < 1.0
        out = al.transform(rec.with_streams([a, b]))
        # the shifted copy, resampled, is the original signal again
        i0 = int(np.searchsorted(a.t, out.primary.t[0]))
        np.testing.assert_allclose(out.streams[1].gyro, a.gyro[i0:i0 + out.primary.n_samples], atol=0.02)


def test_align_recordings_merges_files_and_names_collisions():
    rec = simulate("corridor", 2, seed=2)
    one = rec.with_streams([rec.streams[0]])
    two = dataclasses.replace(rec.with_streams([dataclasses.replace(rec.streams[1], name="imu0")]), truth=None)
    out = align_recordings([one, two])
    assert [s.name for s in out.streams] == ["imu0", "imu1_0"]
    assert out.metadata["alignment"]["streams"][1]["offset_s"] == pytest.approx(
        rec.metadata["units"][1]["clock_offset_s"], abs=1e-3)


def test_clock_model_inverse_and_errors():
    c = ClockModel(np.array([0.0, 100.0]), np.array([1.0, 1.02]))
    t = np.linspace(-10, 200, 50)
    np.testing.assert_allclose(c.ref_time(c.unit_time(t)), t, atol=1e-12)
    assert c.drift == pytest.approx(2e-4)
    rec = simulate("static", 2, seed=0, duration_s=30.0)
    with pytest.raises(DataError, match="no rotation|align"):
        TimeAligner().fit(rec.streams)
    with pytest.raises(DataError, match="two streams"):
        TimeAligner().fit(rec.streams[:1])


def _short_array(duration_s, seed=1):
    from footnav.data import load_recording
    from footnav.data.simulate.semireal import semireal_array

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(d / "2017-11-22-11-30-14.mat")
    n = int(round(duration_s * rec.primary.measured_rate_hz))
    return semireal_array(rec.with_streams([rec.primary.slice(1000, 1000 + n)]), 4, seed=seed)


@pytest.mark.parametrize("duration_s", [5.0, 19.7])
def test_short_recordings_align_with_a_window_shrunk_to_them(duration_s):
    # issue 16: a 19.7-s trial failed with "no 20-s window"; 5 s must work too
    arr = _short_array(duration_s)
    al = TimeAligner().fit(arr.streams)
    assert al.window_s_ <= 0.4 * duration_s + 1e-9
    for rep, unit in zip(al.report_[1:], arr.metadata["units"][1:]):
        # whole-sample offsets 37, -52, 91 recovered to a fraction of a sample
        assert rep["offset_s"] * 200.0 == pytest.approx(unit["offset_samples"], abs=0.25)
        assert rep["windows"][0] >= 3
    out = al.transform(arr)
    assert out.metadata["alignment"]["window_s"] == al.window_s_
    assert out.primary.n_samples >= arr.primary.n_samples - (91 + 52) - 2


def test_alignment_errors_name_the_file(tmp_path):
    from footnav.data.model import SourceInfo

    rec = simulate("static", 2, seed=0, duration_s=30.0)
    a = dataclasses.replace(rec.with_streams(rec.streams[:1]), source=SourceInfo(path="/data/left.csv"))
    b = dataclasses.replace(rec.with_streams([dataclasses.replace(rec.streams[1], name="b")]),
                            source=SourceInfo(path="/data/right.csv"))
    with pytest.raises(DataError, match=r"^/data/right.csv: .*no .*window"):
        align_recordings([a, b])
    tiny = dataclasses.replace(b, streams=(b.primary.slice(0, 20),))
    with pytest.raises(DataError, match=r"^/data/right.csv: stream 'b' lasts .* at least 4 s"):
        align_recordings([a, tiny])


@pytest.mark.parametrize("key, value", [("segment_s", float("nan")), ("segment_s", -5.0), ("max_offset_s", -1.0),
                                        ("window_s", 0.0), ("grid_hz", float("inf")), ("min_correlation", -0.1)])
def test_settings_out_of_their_range_are_refused(key, value):
    from footnav.errors import ConfigError

    with pytest.raises(ConfigError, match=f"time alignment: {key} must be"):
        TimeAligner(**{key: value})
