import numpy as np
import pytest

from footnav.data import native
from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory
from footnav.data.readers import detect_format, load_recording
from footnav.errors import DataError, OutputExistsError


def _recording():
    rng = np.random.default_rng(1)
    n = 50
    t = np.arange(n) / 200.0
    a = ImuStream("left", t, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), mag=rng.normal(size=(n, 3)),
                  mag_unit="gauss", placement="left_foot", nominal_rate_hz=200.0)
    b = ImuStream("right", t + 0.001, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), placement="right_foot",
                  mounting=[0.0, 1.0, 0.0, 0.0], lever_arm=[0.01, 0.02, 0.03])
    truth = GroundTruth(position_t=t, position=rng.normal(size=(n, 3)), footprint_indices=[3, 9],
                        footprints=[[0, 0], [1, 1]], closed_loop=True, path_length_m=12.5,
                        zero_velocity={"vicon": rng.random(n) > 0.5}, step_events=[[1, 4], [8, 12]], frame="vicon")
    return Recording((a, b), truth=truth, source=SourceInfo("x.mat", "pyshoe-mat", "MIT", "someone"),
                     metadata={"trial_error": [0.1, 0.2], "note": "é"})


def test_recording_round_trip(tmp_path):
    rec = _recording()
    path = native.write_recording(rec, tmp_path / "r.h5")
    back = native.read_recording(path, validate=False)  # random numbers: not a plausible IMU
    assert detect_format(path) == "native"
    assert [s.name for s in back.streams] == ["left", "right"]
    for s, o in zip(rec.streams, back.streams):
        for key in ("t", "gyro", "accel", "mounting", "lever_arm"):
            np.testing.assert_array_equal(getattr(s, key), getattr(o, key))
        assert (s.mag is None) == (o.mag is None)
        assert (s.placement, s.mag_unit, s.nominal_rate_hz) == (o.placement, o.mag_unit, o.nominal_rate_hz)
    for key in ("position_t", "position", "footprint_indices", "footprints", "step_events"):
        np.testing.assert_array_equal(getattr(rec.truth, key), getattr(back.truth, key))
    np.testing.assert_array_equal(rec.truth.zero_velocity["vicon"], back.truth.zero_velocity["vicon"])
    assert back.truth.closed_loop and back.truth.path_length_m == 12.5 and back.truth.frame == "vicon"
    assert back.metadata == {**rec.metadata, "converted_from": {"path": "x.mat", "format": "pyshoe-mat"}}
    assert back.source == SourceInfo(str(path), "native", "MIT", "someone")


def test_native_files_are_validated_like_any_input(tmp_path):
    """The random numbers above are no IMU: reading them through the reader (what
    ``run`` does) fails the unit checks, naming the .h5 file (not the source)."""
    path = native.write_recording(_recording(), tmp_path / "r.h5")
    with pytest.raises(DataError, match=r"r\.h5: stream 'left': accelerometer magnitude at rest"):
        load_recording(path)


def test_trajectory_round_trip(tmp_path):
    n = 20
    traj = Trajectory(t=np.arange(n) * 0.01, position=np.random.rand(n, 3), velocity=np.random.rand(n, 3),
                      attitude=np.tile([1.0, 0, 0, 0], (n, 1)), stance=np.arange(n) % 3 == 0,
                      position_cov=np.tile(np.eye(3), (n, 1, 1)), estimator="ekf", settings={"a": 1},
                      extras={"gyro_bias/imu0": np.ones((n, 3))})
    p = native.write_trajectory(traj, tmp_path / "t.h5")
    back = native.read_trajectory(p)
    np.testing.assert_array_equal(back.position, traj.position)
    np.testing.assert_array_equal(back.stance, traj.stance)
    assert back.settings == {"a": 1} and back.estimator == "ekf"
    np.testing.assert_array_equal(back.extras["gyro_bias/imu0"], np.ones((n, 3)))


def test_no_overwrite_without_force(tmp_path):
    p = tmp_path / "r.h5"
    p.write_bytes(b"precious")
    with pytest.raises(OutputExistsError):
        native.write_recording(_recording(), p)
    assert p.read_bytes() == b"precious"
    native.write_recording(_recording(), p, force=True)
    assert native.is_native(p)
    assert not list(tmp_path.glob(".*tmp*"))


def test_foreign_hdf5_is_rejected(tmp_path):
    import h5py

    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(DataError, match="not a footnav recording"):
        native.read_recording(p)


def test_truth_extras_round_trip(tmp_path):
    """A semi-real array's per-unit true biases (GroundTruth.extras, keys with '/')
    survive the native file: the report overlays them on the estimated biases."""
    from footnav.data.simulate.semireal import semireal_array

    n = 400
    t = np.arange(n) / 200.0
    w = np.stack([np.sin(t * 7), np.cos(t * 5), 0.3 * np.sin(t * 3)], axis=1)
    f = np.stack([0.5 * np.cos(t * 4), 0.2 * np.sin(t * 6), -9.81 + 0.1 * np.sin(t)], axis=1)
    src = Recording((ImuStream("foot", t, w, f, placement="right_foot", nominal_rate_hz=200.0),),
                    truth=GroundTruth(position_t=t, position=np.zeros((n, 3)), frame="vicon"))
    arr = semireal_array(src, 3, seed=4)
    keys = sorted(arr.truth.extras)
    assert keys == sorted(f"true_{k}_bias/imu{i}" for k in ("accel", "gyro") for i in range(3))
    back = native.read_recording(native.write_recording(arr, tmp_path / "a.h5"), validate=False)
    assert sorted(back.truth.extras) == keys
    for k in keys:
        assert np.any(arr.truth.extras[k] != 0)
        np.testing.assert_array_equal(back.truth.extras[k], arr.truth.extras[k])
    # a truth without extras writes no extras group and reads back empty
    plain = native.read_recording(native.write_recording(_recording(), tmp_path / "p.h5"), validate=False)
    assert plain.truth.extras == {}
