import dataclasses

import numpy as np
import pytest

from footnav.data.model import GroundTruth, ImuStream, Recording, Trajectory, intervals
from footnav.errors import DataError


def _traj(n=10, stance=None):
    pos = np.column_stack([np.arange(n), np.zeros(n), np.zeros(n)]).astype(float)
    return Trajectory(
        t=np.arange(n) / 10.0,
        position=pos,
        velocity=np.zeros((n, 3)),
        attitude=np.tile([1.0, 0, 0, 0], (n, 1)),
        stance=np.zeros(n, bool) if stance is None else stance,
        estimator="test",
    )


def test_stream_arrays_are_read_only(static_recording):
    s = static_recording.primary
    with pytest.raises(ValueError):
        s.gyro[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "x"


def test_stream_rejects_wrong_shapes():
    with pytest.raises(DataError, match="gyro has shape"):
        ImuStream("a", np.arange(5.0), np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(DataError, match="placement"):
        ImuStream("a", np.arange(5.0), np.zeros((5, 3)), np.zeros((5, 3)), placement="ear")


def test_recording_needs_unique_streams(static_recording):
    s = static_recording.primary
    with pytest.raises(DataError, match="unique"):
        Recording((s, s))
    with pytest.raises(DataError, match="at least one"):
        Recording(())


def test_measured_rate(static_recording):
    assert static_recording.primary.measured_rate_hz == pytest.approx(100.0)
    assert static_recording.primary.duration_s == pytest.approx(9.99)


def test_intervals_known_answer():
    flags = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    assert intervals(flags).tolist() == [[0, 2], [4, 5], [6, 9]]
    assert intervals(np.zeros(4, bool)).shape == (0, 2)


def test_step_positions_are_stance_means():
    stance = np.array([1, 1, 0, 0, 1, 1, 1, 0, 0, 1], bool)
    traj = _traj(10, stance)
    np.testing.assert_allclose(traj.step_positions()[:, 0], [0.5, 5.0, 9.0])
    assert traj.path_length() == pytest.approx(8.5)


def test_truth_validation():
    with pytest.raises(DataError, match="together"):
        GroundTruth(position=np.zeros((3, 3)))
    with pytest.raises(DataError, match="footprints"):
        GroundTruth(footprint_indices=np.arange(3), footprints=np.zeros((4, 2)))
    gt = GroundTruth(footprint_indices=np.arange(3), footprints=np.zeros((3, 2)), closed_loop=True)
    assert gt.kinds == ["footprints", "closed_loop"]


@pytest.mark.parametrize("kw, needle", [
    ({"mounting": [2.0, 0, 0, 0]}, "is not a unit quaternion"),
    ({"mounting": [0.0, 0, 0, 0]}, "is not a unit quaternion"),
    ({"mounting": [np.nan, 0, 0, 0]}, "is not a unit quaternion"),
    ({"lever_arm": [np.nan, 0, 0]}, "is not a finite offset within ±5 m"),
    ({"lever_arm": [1e308, 0, 0]}, "is not a finite offset within ±5 m"),
])
def test_stream_refuses_a_mounting_or_lever_arm_no_unit_can_have(kw, needle):
    """Before: a zero mounting surfaced as a non-finite gyro, a NaN lever arm as an SVD failure."""
    with pytest.raises(DataError, match=needle):
        ImuStream("a", np.arange(5.0), np.zeros((5, 3)), np.zeros((5, 3)), **kw)


def test_stream_makes_a_rounded_mounting_exactly_unit():
    q = np.array([0.70710, 0.0, 0.70710, 0.0])  # five digits in a file
    s = ImuStream("a", np.arange(5.0), np.zeros((5, 3)), np.zeros((5, 3)), mounting=q)
    assert np.linalg.norm(s.mounting) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(s.mounting, q / np.linalg.norm(q))
