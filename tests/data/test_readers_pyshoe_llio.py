"""pyshoe-vicon and llio-own readers on the real files."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from footnav.data.readers import detect_format, load_recording
from footnav.data.readers.pyshoe import published_best_error
from footnav.errors import DataError
from footnav.data.validation import GRAVITY, find_static_periods, rest_gravity
from tests.conftest import require_dataset

TRIAL = "2017-11-22-11-22-03"


def test_pyshoe_trial_units_truth_and_metadata():
    d = require_dataset("pyshoe-vicon")
    path = d / f"{TRIAL}.mat"
    assert detect_format(path) == "pyshoe-mat"
    rec = load_recording(path)
    raw = scipy.io.loadmat(path)
    s = rec.primary
    assert s.n_samples == raw["imu"].shape[0] == 6490
    np.testing.assert_array_equal(s.accel, raw["imu"][:, :3])
    np.testing.assert_array_equal(s.gyro, raw["imu"][:, 3:])
    assert abs(s.measured_rate_hz - 200.0) < 1.0
    assert abs(s.duration_s - (raw["ts"][0, -1] - raw["ts"][0, 0])) < 1e-9
    assert abs(rest_gravity(s) - GRAVITY) < 0.02 * GRAVITY
    # at rest the sensor z axis points down: specific force z is negative
    a, b = find_static_periods(s)[0]
    assert s.accel[a:b, 2].mean() < -8.0
    tr = rec.truth
    assert set(tr.zero_velocity) == {"shoe_opt", "ared_opt", "amvd_opt", "mbgtd_opt", "vicon_opt"}
    np.testing.assert_array_equal(tr.zero_velocity["vicon_opt"], raw["zv_vicon_opt"].ravel() != 0)
    # VICON z-up → z-down: the foot is higher (more negative z) in swing than in stance
    st = tr.zero_velocity["vicon_opt"]
    assert tr.position[~st, 2].mean() < tr.position[st, 2].mean()
    np.testing.assert_allclose(tr.position[:, 0], raw["gt"][:, 0])
    np.testing.assert_allclose(tr.position[:, 2], -raw["gt"][:, 2])
    assert rec.metadata["trial_error"] == pytest.approx(list(raw["trial_error"].ravel()))
    assert published_best_error(path) == pytest.approx(min(rec.metadata["trial_error"])) == pytest.approx(0.032)
    assert rec.metadata["G_shoe_opt"] == pytest.approx(2.75e6)
    assert rec.metadata["best_detector"] == "shoe"
    assert rec.metadata["sensor_model"] == "3dm-gx3-25"
    assert s.placement == "right_foot"
    # footprints: the truth at the stride CSV's indices, all in labelled stance
    side = np.loadtxt(d / f"{TRIAL}_strideIndex_timestamp_gcpX_gcpY.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(tr.footprint_indices, side[:, 0].astype(int))
    assert st[tr.footprint_indices].mean() > 0.9
    np.testing.assert_allclose(tr.footprints, tr.position[tr.footprint_indices])


def test_published_best_error_names_a_missing_variable(tmp_path):
    path = tmp_path / "no_errors.mat"
    scipy.io.savemat(path, {"imu": np.zeros((3, 6))})
    with pytest.raises(DataError, match="'trial_error' missing"):
        published_best_error(path)


@pytest.mark.parametrize("exp", ["31", "42"])
def test_llio_own_units_and_footprints_in_stance(exp):
    d = require_dataset("llio-own")
    path = d / f"SensorConnectData_{exp}.csv"
    assert detect_format(path) == "sensorconnect-csv"
    rec = load_recording(path)
    s = rec.primary
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    assert s.n_samples == len(raw)
    np.testing.assert_array_equal(s.t, raw[:, 0])
    rate = 200.0 if exp == "31" else 250.0
    assert abs(s.measured_rate_hz - rate) < 1.0
    assert abs(rest_gravity(s) - GRAVITY) < 0.02 * GRAVITY
    if exp == "31":
        np.testing.assert_allclose(s.accel, raw[:, 1:4] * 9.80665)
        np.testing.assert_array_equal(s.gyro, raw[:, 4:7])
        assert s.mag is not None and s.mag_unit == "gauss"
        assert rec.metadata["accel_unit_in_file"] == "g"
    else:
        assert s.mag is None
        assert rec.metadata["accel_unit_in_file"] == "m/s^2"
    tr = rec.truth
    mat = scipy.io.loadmat(d / f"SensorConnectData_{exp}.mat")
    np.testing.assert_allclose(tr.footprints, mat["GCP_meters"] * [1, -1])
    # every footprint index lies at (the end of) a stance: the gyro norm falls
    # below 1 rad/s within the 0.2 s before it
    g = np.linalg.norm(s.gyro, axis=1)
    w = int(0.2 * rate)
    quiet = [g[max(0, i - w) : i + 2].min() < 1.0 for i in tr.footprint_indices]
    assert np.mean(quiet) >= 0.95
    if exp == "31":
        assert tr.path_length_m == pytest.approx(47.85, abs=0.1)  # the README's "48 m"
        assert not tr.closed_loop


def test_llio_own_exp15_closed_loop_and_detected_strides():
    d = require_dataset("llio-own")
    rec = load_recording(d / "SensorConnectData_15.csv")
    tr = rec.truth
    assert tr.closed_loop and tr.path_length_m == pytest.approx(88.8)
    assert len(rec.metadata["gcp_meters"]) == 7
    assert abs(rec.primary.duration_s - 95.0) < 0.1
    # the 7 grid corners are tied to detected stride ends: in stance, in order,
    # first and last at the standing start and end
    assert tr.footprints.shape == (7, 2) and np.all(np.diff(tr.footprint_indices) > 0)
    g = np.linalg.norm(rec.primary.gyro, axis=1)
    assert all(g[max(0, i - 40) : i + 1].min() < 1.0 for i in tr.footprint_indices)
    assert rec.primary.t[tr.footprint_indices[0]] < 5.0 and rec.primary.t[tr.footprint_indices[-1]] > 85.0


@pytest.mark.parametrize("exp", ["31", "32", "36", "42"])
def test_llio_stance_detector_reproduces_the_stride_csv(exp):
    """The exp-15 fallback, checked where the stride CSV is known."""
    from footnav.data.readers.sensorconnect import _stance_ends

    d = require_dataset("llio-own")
    rec = load_recording(d / f"SensorConnectData_{exp}.csv")
    ends = _stance_ends(rec.primary.t, rec.primary.gyro)
    st = np.loadtxt(d / f"SensorConnectData_{exp}_strideIndex_timestamp_gcpX_gcpY.csv", delimiter=",", skiprows=1)
    assert len(ends) == len(st)
    assert np.median(np.abs(rec.primary.t[ends] - st[:, 1])) < 0.05


def test_llio_stride_csv_with_a_repeated_or_swapped_row_is_refused(tmp_path):
    """Before: a repeated row shifted every later footprint by one stride (RMSE 0.38 → 1.36 m, exit 0)."""
    import shutil

    d = require_dataset("llio-own")
    stem = "SensorConnectData_31"
    side = f"{stem}_strideIndex_timestamp_gcpX_gcpY.csv"
    for name in (f"{stem}.csv", f"{stem}.mat"):
        shutil.copy(d / name, tmp_path / name)
    rows = (d / side).read_text().splitlines()
    for label, edited in (("repeated", rows[:5] + rows[4:]), ("swapped", rows[:4] + [rows[5], rows[4]] + rows[6:])):
        (tmp_path / side).write_text("\n".join(edited) + "\n")
        with pytest.raises(DataError, match=r"stride timestamp .* of data row 5 does not follow row 4's .*"
                                             r"\(repeated or out of order\)") as exc:
            load_recording(tmp_path / f"{stem}.csv")
        assert side in str(exc.value), label
