"""Every real recording loads with SI units, the right duration and rate, and its
truth attached. Each file's expected figures are derived independently of footnav
(numpy/pandas/scipy on the raw file).

Rest-gravity tolerance is 2 % except where the sensor itself is off (checked on
every static period of those files, so not a unit or reading error):
x-IMU 0.974 g (-2.6 %); the gaitmap stair/ic-stride NilsPods down to -3.4 %; the
voisard left-foot MTw +2.4..+6.7 % (growing with the trial number). Those files
also carry the scale-factor warning.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import scipy.io

from footnav.data.datasets import shared_datasets_dir
from footnav.data.readers import detect_format, load_recording
from footnav.data.validation import GRAVITY, gyro_accel_agreement, rest_gravity, validate_recording

ROOT = shared_datasets_dir()
pytestmark = pytest.mark.skipif(ROOT is None, reason="shared datasets folder not found")

SIDE = ("mocap_sample", "stride_", "orientation_sample", "position_sample", "_strideIndex_")


def _recording_files() -> list[str]:
    if ROOT is None:
        return []
    out = []
    for p in sorted(ROOT.rglob("*")):
        if p.suffix.lower() not in (".csv", ".txt", ".mat") or p.name.startswith(("LICENSE", "README")):
            continue
        if any(s in p.name for s in SIDE) or (p.parent.name == "llio-own" and p.suffix == ".mat"):
            continue
        out.append(str(p.relative_to(ROOT)))
    return out


FILES = _recording_files()
SUBSET = [
    "xio-gait-tracking/short_walk.csv",
    "xio-ximu/straightLine_CalInertialAndMag.csv",
    "gaitmap-example/imu_sample.csv",
    "gaitmap-example/imu_sample_ms_left.csv",
    "openshoe/OpenShoeDataSet.txt",
    "zupt-aided-ins/square2.mat",
    "voisard-gait/3-3_rf.txt",
    "llio-own/SensorConnectData_43.csv",
    "pyshoe-vicon/2018-02-09-11-29-43.mat",
]


def _tolerance(rel: str, stream_name: str) -> float:
    if rel.startswith("xio-ximu/"):
        return 0.03
    if rel.startswith("gaitmap-example/") and ("stair" in rel or "ic_stride" in rel):
        return 0.04
    if rel.startswith("voisard-gait/") and rel.endswith("_lf.txt"):
        return 0.07
    return 0.02


def _expected(rel: str) -> dict:
    """n_samples, duration, rate of the primary stream from the raw file."""
    p = ROOT / rel
    folder = rel.split("/")[0]
    if folder == "pyshoe-vicon":
        ts = scipy.io.loadmat(p)["ts"].ravel()
        return {"n": len(ts), "duration": ts[-1] - ts[0], "rate": 200.0}
    if folder == "llio-own":
        t = pd.read_csv(p, usecols=["Time"])["Time"].to_numpy()
        with open(p, encoding="utf-8") as fh:
            scaled = "scaledAccel" in fh.readline()
        return {"n": len(t), "duration": t[-1] - t[0], "rate": 200.0 if scaled else 250.0}
    if folder == "xio-gait-tracking":
        t = np.unique(pd.read_csv(p)["Time (s)"].to_numpy())
        return {"n": len(t), "duration": t[-1] - t[0], "rate": 1 / np.median(np.diff(t))}
    if folder == "xio-ximu":
        df = pd.read_csv(p)
        n = len(df) - (1 if (df.iloc[0, 1:] == df.iloc[1, 1:]).all() else 0)
        return {"n": n, "duration": (n - 1) / 256.0, "rate": 256.0}
    if folder == "gaitmap-example":
        n = len(pd.read_csv(p, header=None, skiprows=1 if "_ms_" in rel else 2))
        return {"n": n, "duration": (n - 1) / 204.8, "rate": 204.8}
    if folder == "openshoe":
        n = len(np.loadtxt(p, delimiter=","))
        return {"n": n, "duration": (n - 1) / 820.0, "rate": 820.0}
    if folder == "zupt-aided-ins":
        n = scipy.io.loadmat(p)["u"].shape[1]
        return {"n": n, "duration": (n - 1) / 100.0, "rate": 100.0}
    if folder == "voisard-gait":
        pk = np.loadtxt(p, skiprows=2)[:, 0]
        return {"n": len(pk), "duration": (pk[-1] - pk[0]) / 100.0, "rate": 100.0}
    raise AssertionError(f"no expectation for {rel}")


def _truth_expected(rel: str) -> set[str]:
    p = ROOT / rel
    folder = rel.split("/")[0]
    if folder == "pyshoe-vicon":
        kinds = {"position", "zero_velocity"}
        if p.with_name(p.stem + "_strideIndex_timestamp_gcpX_gcpY.csv").exists():
            kinds.add("footprints")
        return kinds
    if folder == "llio-own":
        if p.stem.endswith("_15"):
            return {"footprints", "closed_loop", "path_length"}
        return {"footprints", "path_length"}
    if rel in ("gaitmap-example/imu_sample.csv", "gaitmap-example/imu_sample_not_rotated.csv"):
        return {"position", "step_events"}
    if rel == "gaitmap-example/imu_sample_ic_stride.csv":
        return {"step_events"}
    if folder == "voisard-gait" and not rel.endswith("_lb.txt"):
        return {"step_events"}
    if rel == "xio-gait-tracking/short_walk.csv":
        return {"closed_loop"}
    return set()


def check_file(rel: str) -> None:
    rec = load_recording(ROOT / rel)
    exp = _expected(rel)
    s = rec.primary
    assert s.n_samples == exp["n"]
    assert s.duration_s == pytest.approx(exp["duration"], abs=1e-6)
    assert s.measured_rate_hz == pytest.approx(exp["rate"], rel=0.01)
    assert np.all(np.diff(s.t) > 0)
    for st in rec.streams:
        g = rest_gravity(st)
        if g is None:
            # running data without a 0.3 s rest: use the quietest samples (stance)
            quiet = np.linalg.norm(st.gyro, axis=1) < 0.35
            assert quiet.sum() > 20
            g = float(np.median(np.linalg.norm(st.accel[quiet], axis=1)))
            tol = 0.03
        else:
            tol = _tolerance(rel, st.name)
        assert abs(g / GRAVITY - 1.0) < tol, f"{rel} {st.name}: rest magnitude {g:.3f}"
        if tol > 0.02 and rest_gravity(st) is not None and abs(g / GRAVITY - 1) > 0.02:
            assert any("scale-factor" in w for w in validate_recording(rec))
        assert not any("wrong way" in w for w in validate_recording(rec))
        # gyro in rad/s: a foot turns at a few rad/s, never hundreds
        assert 0.3 < np.percentile(np.linalg.norm(st.gyro, axis=1), 99) < 40.0
    kinds = set(rec.truth.kinds) if rec.truth is not None else set()
    assert kinds == _truth_expected(rel)


def test_every_dataset_file_is_found_and_detected():
    assert len(FILES) >= 150
    for rel in FILES:
        assert detect_format(ROOT / rel) != "generic-csv", rel


@pytest.mark.parametrize("rel", SUBSET)
def test_recording_subset(rel):
    check_file(rel)


@pytest.mark.slow
@pytest.mark.parametrize("rel", FILES)
def test_every_recording(rel):
    check_file(rel)


def test_gaitmap_two_feet_mocap_and_stride_borders():
    rec = load_recording(ROOT / "gaitmap-example/imu_sample.csv")
    assert [s.name for s in rec.streams] == ["left", "right"]
    assert [s.placement for s in rec.streams] == ["left_foot", "right_foot"]
    raw = pd.read_csv(ROOT / "gaitmap-example/imu_sample.csv", header=[0, 1], index_col=0)
    np.testing.assert_allclose(rec.stream("right").gyro[:, 2], np.deg2rad(raw[("right_sensor", "gyr_z")].to_numpy()))
    tr = rec.truth
    mocap = pd.read_csv(ROOT / "gaitmap-example/mocap_sample.csv", header=[0, 1], index_col=0)
    heel_z = -mocap[("L_FCC", "z")].to_numpy() / 1000.0
    assert tr.position_t[-1] == pytest.approx((len(mocap) - 1) / 100.0)
    # z-down: markers above the floor have negative z; the foot rises (more negative) in swing
    assert np.all(tr.position[:, 2] < 0) and np.all(heel_z < 0)
    borders = pd.read_csv(ROOT / "gaitmap-example/stride_borders_sample.csv")
    left = borders[borders.foot == "left"][["start", "end"]].to_numpy()
    np.testing.assert_array_equal(tr.step_events, left)
    assert len(rec.metadata["step_events_right"]) == int((borders.foot == "right").sum())


def test_gaitmap_side_file_says_what_it_is():
    from footnav.errors import DataError

    with pytest.raises(DataError, match="not an IMU recording"):
        load_recording(ROOT / "gaitmap-example/mocap_sample.csv")


def test_ngimu_duplicates_merged_and_reported():
    rec = load_recording(ROOT / "xio-gait-tracking/short_walk.csv")
    raw = pd.read_csv(ROOT / "xio-gait-tracking/short_walk.csv")
    assert rec.metadata["duplicate_rows_merged"] == len(raw) - raw["Time (s)"].nunique() == 205
    assert any("merged" in w for w in rec.metadata["warnings"])
    warnings = validate_recording(rec)
    assert any("gap" in w for w in warnings)
    assert rec.truth is not None and rec.truth.closed_loop  # published as a closed loop


def test_voisard_step_events_follow_packet_counter():
    rel = "voisard-gait/3-3_rf.txt"
    rec = load_recording(ROOT / rel)
    pk = np.loadtxt(ROOT / rel, skiprows=2)[:, 0]
    events = np.array(json.loads((ROOT / "voisard-gait/3-3.json").read_text())["RightFootEvents"])
    # 15 % of the packets were lost: the json counts on the packet grid
    assert events.max() > len(pk)
    se = rec.truth.step_events
    assert se.shape == events.shape
    np.testing.assert_allclose(pk[se] - pk[0], events, atol=13)
    # footsteps (swing) spin the foot: gyro inside events far above outside
    g = np.linalg.norm(rec.primary.gyro, axis=1)
    inside = np.zeros(len(g), bool)
    for a, b in se:
        inside[a:b] = True
    assert g[inside].mean() > 3 * g[~inside].mean()
    assert rec.source.licence.startswith("AGPL")


FRAME_FILES = {
    "pyshoe-vicon": ["2017-11-22-11-22-03.mat", "2017-11-27-11-24-07.mat", "2018-02-09-11-29-43.mat"],
    "llio-own": ["SensorConnectData_31.csv", "SensorConnectData_42.csv", "SensorConnectData_33.csv"],
    "xio-gait-tracking": ["short_walk.csv"],
    "xio-ximu": ["straightLine_CalInertialAndMag.csv", "spiralStairs_CalInertialAndMag.csv"],
    "gaitmap-example": ["imu_sample.csv", "imu_sample_healthy_stair_up.csv"],
    "openshoe": ["OpenShoeDataSet.txt"],
    "zupt-aided-ins": ["square2.mat"],
    "voisard-gait": ["1-1_lf.txt", "1-1_rf.txt", "4-2_rf.txt", "7-2_lf.txt"],
}


@pytest.mark.parametrize("folder", sorted(FRAME_FILES))
def test_gyro_and_accel_share_a_frame(folder):
    """Per source: integrating the gyro between rests turns gravity the way the
    accelerometer sees it (sign/axis-order check; the negated gyro does worse)."""
    as_read, negated = [], []
    for name in FRAME_FILES[folder]:
        for st in load_recording(ROOT / folder / name).streams:
            d = gyro_accel_agreement(st)
            if d["pairs"]:
                as_read.append(d["as_read"])
                negated.append(d["negated"])
    assert as_read
    assert np.median(as_read) < 8.0
    assert np.median(as_read) < 0.8 * np.median(negated)
