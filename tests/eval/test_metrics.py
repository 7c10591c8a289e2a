"""Metrics against known answers and an independent re-implementation."""

import numpy as np
import pytest

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory
from footnav.errors import DataError
from footnav.eval import metrics as M
from footnav.eval.alignment import YawTransform, first_index_beyond


def _walk(n=600, seed=1):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0, 0.05, n))
    step = np.column_stack([np.cos(heading), np.sin(heading), rng.normal(0, 0.01, n)]) * 0.02
    return np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])


def _traj(position, stance=None, rate=100.0):
    n = len(position)
    stance = np.zeros(n, bool) if stance is None else stance
    att = np.tile([1.0, 0, 0, 0], (n, 1))
    return Trajectory(np.arange(n) / rate, position, np.zeros((n, 3)), att, stance, estimator="test")


def _recording(n, truth, rate=100.0):
    t = np.arange(n) / rate
    s = ImuStream("imu0", t, np.zeros((n, 3)), np.tile([0, 0, -9.81], (n, 1)))
    return Recording((s,), truth=truth, source=SourceInfo(path="synthetic.h5"))


def _pyshoe_reference(est, gt, dist=0.8):
    """Independent, loop-based reading of the issue's definition."""
    e = [list(p[:2]) for p in est]
    g = [list(p[:2]) for p in gt]
    e = [[x - e[0][0], y - e[0][1]] for x, y in e]
    g = [[x - g[0][0], y - g[0][1]] for x, y in g]
    # the authors' index: the sample just before the first one ``dist`` from the start
    idx = next(i for i, (x, y) in enumerate(e) if (x * x + y * y) ** 0.5 >= dist) - 1
    ang = np.arctan2(g[idx][1], g[idx][0]) - np.arctan2(e[idx][1], e[idx][0])
    c, s = np.cos(ang), np.sin(ang)
    total = 0.0
    for (x, y), (u, v) in zip(e, g):
        xr, yr = c * x - s * y, s * x + c * y
        total += (((xr - u) ** 2 + (yr - v) ** 2) / 2) ** 0.5
    return total / len(e)


# ------------------------------------------------------------------ pyshoe error
def test_pyshoe_error_of_a_moved_copy_is_zero():
    truth = _walk()
    est = YawTransform(2.1, np.array([4.0, -1.0, 0.3])).apply(truth)
    assert M.pyshoe_error(est, truth) == pytest.approx(0.0, abs=1e-9)
    assert M.pyshoe_error(est[:, :2], truth) == pytest.approx(0.0, abs=1e-9)


def test_pyshoe_error_of_a_lateral_offset_after_alignment_is_offset_over_root_two():
    x = np.linspace(0, 10, 1001)
    truth = np.column_stack([x, 0 * x, 0 * x])
    est = truth.copy()
    est[500:, 1] += 0.3  # a sideways jump well after the 0.8 m alignment sample
    expected = 0.3 / np.sqrt(2) * 501 / 1001
    assert M.pyshoe_error(est, truth) == pytest.approx(expected, rel=1e-12)


def test_pyshoe_yaw_offset_is_the_early_heading_error_and_ignores_rigid_motion():
    n = 1001
    true = np.column_stack([np.linspace(0, 10, n), np.zeros(n), np.zeros(n)])
    assert M.pyshoe_yaw_offset(YawTransform(1.1, np.array([3, -2, 0.0])).apply(true), true) == pytest.approx(0, abs=1e-12)
    est = true.copy()
    i = first_index_beyond(est, 0.8) - 1  # the alignment sample: the one before the first 0.8 m out
    est[i, 1] = est[i, 0] * np.tan(np.radians(2.0))  # only the alignment sample points 2° off
    off = np.degrees(M.pyshoe_yaw_offset(est, true))
    assert off == pytest.approx(-2.0, abs=0.02)  # the whole-path fit barely moves (1 of 1001 samples)
    moved = YawTransform(-0.4, np.array([1, 1, 0.0])).apply(est)
    assert np.degrees(M.pyshoe_yaw_offset(moved, true)) == pytest.approx(off, abs=1e-9)
    # the offset is what makes the pyshoe error exceed the rigid-fit error
    assert M.pyshoe_error(est, true) > 5 * np.mean(M.horizontal_errors(est, true))


def test_pyshoe_error_matches_an_independent_implementation():
    rng = np.random.default_rng(7)
    truth = _walk(800, seed=2)
    est = YawTransform(0.4, np.array([1, 2, 0.0])).apply(truth) + np.cumsum(rng.normal(0, 0.003, truth.shape), axis=0)
    assert M.pyshoe_error(est, truth) == pytest.approx(_pyshoe_reference(est, truth), rel=1e-10)


# ----------------------------------------------------------------------------- ATE
def test_ate_of_a_moved_copy_is_zero_and_of_a_scaled_copy_is_known():
    truth = _walk()
    assert M.ate_horizontal(YawTransform(-0.9, np.array([1, 1, 1.0])).apply(truth), truth) == pytest.approx(0, abs=1e-9)
    # a square scaled by 1.1 about its centre: no rotation helps, each corner is off by 0.1 × radius
    sq = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    assert M.ate_horizontal(1.1 * sq + 5, sq) == pytest.approx(0.1 * np.sqrt(2), rel=1e-12)


def test_horizontal_error_ignores_height():
    truth = _walk()
    est = truth + np.array([0, 0, 3.0])
    assert M.ate_horizontal(est, truth) == pytest.approx(0, abs=1e-9)


# ------------------------------------------------------------------ relative error
def test_relative_error_of_a_scaled_straight_line():
    x = np.arange(0, 2001) * 0.01  # 20 m in 1 cm steps
    truth = np.column_stack([x, 0 * x])
    assert M.relative_error(truth * 1.1, truth, 5.0) == pytest.approx(0.5, abs=2e-3)  # stretches of 5.00-5.01 m
    assert M.relative_error(YawTransform(1.0, np.ones(3)).apply(truth), truth, 5.0) == pytest.approx(0, abs=1e-9)
    assert M.relative_error(truth, truth, 50.0) is None
    with pytest.raises(DataError):
        M.relative_error(truth, truth, 0.0)


# ------------------------------------------------------------------- heading drift
def test_heading_drift_recovers_a_constant_turn_rate():
    t = np.arange(0, 120, 0.01)
    v = 1.2
    truth = np.column_stack([v * t, 0 * t])
    omega = np.radians(5.0) / 60.0  # 5 deg/min
    heading = 0.3 + omega * t
    est = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * v * 0.01, axis=0)
    assert M.heading_drift(est, truth, t) == pytest.approx(omega, rel=1e-3)
    assert M.heading_drift(truth, truth, t) == pytest.approx(0, abs=1e-12)
    assert M.heading_drift(truth[:50], truth[:50], t[:50]) is None


# ---------------------------------------------------------- path length, end error
def test_path_length_of_a_square_and_decimation():
    s = np.linspace(0, 1, 101)[:-1]
    sq = np.concatenate([np.column_stack([s, 0 * s]), np.column_stack([1 + 0 * s, s]),
                         np.column_stack([1 - s, 1 + 0 * s]), np.column_stack([0 * s, 1 - s]), [[0, 0]]])
    assert M.path_length(sq) == pytest.approx(4.0)
    rng = np.random.default_rng(0)
    noisy = sq + rng.normal(0, 0.002, sq.shape)
    assert abs(M.path_length(noisy, decimate=10) - 4.0) < abs(M.path_length(noisy) - 4.0)


def _stepping_traj(footprints, samples_per_phase=20):
    """Trajectory that stands at each footprint (stance) and moves linearly between."""
    pos, stance = [], []
    for k, p in enumerate(footprints):
        pos.append(np.tile(p, (samples_per_phase, 1)))
        stance.append(np.ones(samples_per_phase, bool))
        if k + 1 < len(footprints):
            w = np.linspace(0, 1, samples_per_phase + 2)[1:-1, None]
            pos.append(p + w * (footprints[k + 1] - p))
            stance.append(np.zeros(samples_per_phase, bool))
    return _traj(np.concatenate(pos), np.concatenate(stance))


def test_end_error_of_a_closed_loop_and_an_offset_end():
    fp = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], float)
    traj = _stepping_traj(fp)
    assert traj.path_length() == pytest.approx(4.0)
    m, pct = M.end_error(traj)
    assert m == pytest.approx(0.0, abs=1e-12)
    fp[-1] = [0.3, 0, 0]
    m, pct = M.end_error(_stepping_traj(fp), distance_m=10.0)
    assert m == pytest.approx(0.3)
    assert pct == pytest.approx(3.0)


# --------------------------------------------------------- footprints, step count
def test_footprint_rmse_uses_stance_means_and_alignment():
    fp = np.array([[0, 0, 0], [1.4, 0.1, 0], [2.8, 0, 0], [4.2, 0.3, 0], [5.0, 1.5, 0]], float)
    traj = _stepping_traj(fp)
    iv = traj.stance_intervals()
    idx = iv[:, 0] + 3  # somewhere inside each stance
    moved = YawTransform(0.8, np.array([10, 3, 0.0])).apply(fp)
    truth = GroundTruth(footprint_indices=idx, footprints=moved[:, :2])
    assert M.footprint_rmse(traj, truth) == pytest.approx(0.0, abs=1e-9)
    sq = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    tr = _stepping_traj(np.column_stack([1.1 * sq, np.zeros(4)]))
    truth = GroundTruth(footprint_indices=tr.stance_intervals()[:, 0] + 1, footprints=sq)
    assert M.footprint_rmse(tr, truth) == pytest.approx(0.1 * np.sqrt(2), rel=1e-9)
    assert M.footprint_rmse(tr, GroundTruth()) is None
    with pytest.raises(DataError, match="outside"):
        M.stance_positions_at(tr, [10**6])


def test_step_count_error_against_each_kind_of_truth():
    fp = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    traj = _stepping_traj(fp)
    assert M.step_count_error(traj, GroundTruth(step_events=np.array([[0, 5], [10, 15], [20, 25]]))) == 1
    labels = traj.stance.copy()
    assert M.step_count_error(traj, GroundTruth(zero_velocity={"vicon": labels})) == 0
    assert M.step_count_error(traj, GroundTruth()) is None
    assert M.step_count_error(traj, None) is None


# ------------------------------------------------------------------------ evaluate
def test_evaluate_with_position_truth_gives_zero_for_a_moved_copy():
    fp = np.array([[0, 0, 0], [1.4, 0, 0], [2.8, 0.2, 0], [4.0, 1.0, 0], [4.5, 2.4, 0], [4.0, 3.8, 0]], float)
    traj = _stepping_traj(fp)
    truth_pos = YawTransform(-0.5, np.array([2, 2, 0.0])).apply(traj.position)
    truth = GroundTruth(position_t=traj.t, position=truth_pos)
    out = M.evaluate(traj, _recording(traj.n_samples, truth))
    assert out["ate_m"] == pytest.approx(0, abs=1e-9)
    assert out["pyshoe_m"] == pytest.approx(0, abs=1e-9)
    assert out["pyshoe_yaw_offset_deg"] == pytest.approx(0, abs=1e-7)
    assert out["end_error_m"] == pytest.approx(0, abs=1e-9)
    assert out["ate_source"] == "position"
    assert (out["truth_kind"], out["primary_metric"]) == ("trajectory", "ate_m")
    assert out["distance_m"] == pytest.approx(traj.path_length(), rel=0.05)
    assert out["steps"] == 6
    assert out["footprint_rmse_m"] is None
    assert out["step_count_error"] is None


def test_evaluate_with_footprints_and_closed_loop():
    fp = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.1, 0, 0]], float)
    traj = _stepping_traj(fp)
    idx = traj.stance_intervals()[:, 0] + 2
    truth = GroundTruth(footprint_indices=idx, footprints=fp[:, :2] * [1, 1], closed_loop=True)
    out = M.evaluate(traj, _recording(traj.n_samples, truth))
    # footprints are never reported as an ATE: the two truth kinds stay apart
    assert out["ate_m"] is None and out["ate_source"] is None
    assert (out["truth_kind"], out["primary_metric"]) == ("footprints", "footprint_rmse_m")
    assert out["footprint_rmse_m"] == pytest.approx(0, abs=1e-9)
    assert out["end_error_kind"] == "loop_closure"
    assert out["end_error_m"] == pytest.approx(0.1)
    assert out["distance_m"] == pytest.approx(3 + np.hypot(0.1, 1.0), rel=1e-9)
    assert out["end_error_pct"] == pytest.approx(100 * 0.1 / out["distance_m"])
    assert out["steps_true"] == 5 and out["step_count_error"] == 0


def test_evaluate_without_truth_fills_none():
    traj = _stepping_traj(np.array([[0, 0, 0], [1, 0, 0]], float))
    out = M.evaluate(traj, _recording(traj.n_samples, None))
    for key in ("ate_m", "pyshoe_m", "pyshoe_yaw_offset_deg", "end_error_m", "end_error_pct", "footprint_rmse_m", "steps_true"):
        assert out[key] is None
    assert out["distance_source"] == "estimate" and out["distance_m"] == pytest.approx(1.0)
    with pytest.raises(DataError, match="primary"):
        M.evaluate(traj, _recording(traj.n_samples + 1, None))


def test_heading_drift_is_robust_to_a_few_stretches_across_a_turn():
    t = np.arange(0, 120, 0.01)
    truth = np.column_stack([1.2 * t, 0 * t])
    omega = np.radians(3.0) / 60.0
    heading = omega * t
    est = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * 1.2 * 0.01, axis=0)
    est[-300:] = est[-300] + (est[-300:] - est[-300]) @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # a late 90° kink
    assert M.heading_drift(est, truth, t) == pytest.approx(omega, rel=0.05)


def test_evaluate_warns_when_the_truth_is_the_estimates_mirror_image():
    fp = np.array([[0, 0, 0], [1.4, 0, 0], [2.8, 0.2, 0], [4.0, 1.0, 0], [4.5, 2.4, 0], [4.0, 3.8, 0],
                   [2.6, 4.5, 0], [1.2, 4.0, 0]], float)
    traj = _stepping_traj(fp)
    mirrored = traj.position * np.array([1.0, -1.0, 1.0])
    out = M.evaluate(traj, _recording(traj.n_samples, GroundTruth(position_t=traj.t, position=mirrored)))
    assert out["ate_m"] > 0.5 and "handedness" in out["frame_warning"]
    same = M.evaluate(traj, _recording(traj.n_samples, GroundTruth(position_t=traj.t, position=traj.position)))
    assert same["frame_warning"] is None


def test_step_count_prefers_motion_capture_labels():
    labels = {"amvd_opt": np.array([1, 0, 1, 0, 1, 0], bool), "vicon_opt": np.array([1, 1, 0, 0, 1, 1], bool)}
    assert M.preferred_label(GroundTruth(zero_velocity=labels)) == "vicon_opt"
    assert M.true_step_count(GroundTruth(zero_velocity=labels)) == 2


# ------------------------------------------------------ published numbers (real data)
@pytest.mark.parametrize("trial", ["2017-11-22-11-27-30", "2017-11-22-11-39-47", "2017-11-22-11-44-47"])
def test_pyshoe_error_reproduces_the_authors_trial_error(trial):
    """The authors' filter settings (the EKF's ``pyshoe`` preset, the trial's optimal
    SHOE threshold) scored with :func:`pyshoe_error` give their published SHOE
    ``trial_error`` within 10 %. The estimate is mirrored first when its mirror image
    fits the truth better, so this checks the metric, not the reader's frame
    convention (which ``evaluate``'s ``frame_warning`` reports)."""
    from footnav.data.readers import load_recording
    from footnav.errors import ConfigError
    from footnav.estimators import make_estimator
    from tests.conftest import require_dataset

    rec = load_recording(require_dataset("pyshoe-vicon") / f"{trial}.mat")
    try:
        ekf = make_estimator("ekf", preset="pyshoe", detector__threshold=rec.metadata["G_shoe_opt"])
    except ConfigError as exc:
        pytest.skip(str(exc))
    _, est, true = M.estimate_at_truth(ekf.estimate(rec), rec.truth)
    if M.ate_horizontal(est * [1, -1, 1], true) < M.ate_horizontal(est, true):
        est = est * [1, -1, 1]
    assert M.pyshoe_error(est, true) == pytest.approx(rec.metadata["trial_error"][0], rel=0.10)
