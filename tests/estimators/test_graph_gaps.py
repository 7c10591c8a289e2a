"""The graph smoother across timestamp gaps: a gap where the foot stood changes
nothing, a gap in swing is one neutral, loosened interval between two keyframes
(the EKF's inflation), and a gap of any length ends on the walk's scale."""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest

from footnav.data.model import intervals
from footnav.data.simulate.gaps import drop_samples
from footnav.detectors.labels import LabelDetector
from footnav.detectors.stance_pipeline import StancePipeline
from footnav.estimators.graph import GraphSmoother
from footnav.estimators.graph.problem import _gap_samples
from footnav.preprocessing.gaps import MAX_GAP_TURN, unknown_gaps
from footnav.estimators.graph.unit_noise import UnitModel
from footnav.rotations import euler_to_quat, quat_to_matrix
from tests.estimators.graph_synthetic import array_recording


@pytest.fixture(scope="module")
def walk():
    rec, _ = array_recording([euler_to_quat(0.0, 0.0, 0.0)], [[0.002, -0.001, 0.001]], [[0.02, 0.01, -0.02]],
                             seed=3, n_steps=12)
    return rec


def _smoother(**kw):
    return GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), gravity=9.80665,
                         backend="standard", **kw)


def _stances(rec):
    return intervals(rec.truth.zero_velocity["truth"])


def _swing_middle(rec, k):
    iv = _stances(rec)
    return int((iv[k - 1][1] + iv[k][0]) // 2)


def _yaw(q):
    R = quat_to_matrix(q)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def _gap_factor(est, m):
    """The IMU factor over the gap before sample ``m`` (an interval of its own)."""
    kfs = est.keyframes_
    k = int(np.flatnonzero(kfs.index == m - 1)[0])
    assert kfs.index[k + 1] == m
    graph = est.problem_.graph
    return next(f for f in (graph.at(i) for i in range(graph.size()))
                if isinstance(f, gtsam.ImuFactor) and list(f.keys())[0] == gtsam.symbol("x", k))


def test_an_hour_long_gap_where_the_foot_stood_changes_nothing(walk):
    a, b = _stances(walk)[len(_stances(walk)) // 2]
    m = int((a + b) // 2)
    cut = drop_samples(walk, m, m + 1, 3600.0)
    whole = _smoother().estimate(walk)
    est = _smoother()
    traj = est.estimate(cut)
    keep = np.r_[0:m, m + 1:walk.primary.n_samples]
    assert np.abs(traj.position - whole.position[keep]).max() < 0.01  # m
    assert len(est.gaps_) == 1 and est.moving_gaps_ == 0
    # the same rules as outside stance, but not loosened: the foot stood
    pim = _gap_factor(est, m).preintegratedMeasurements()
    assert pim.deltaTij() == pytest.approx(1.0)
    assert gtsam.Rot3.Logmap(pim.deltaRij()) == pytest.approx(est.problem_.units[0].bias[3:], abs=1e-9)
    assert np.sqrt(np.diag(pim.preintMeasCov())[:3]).max() < 0.01 * est.gap_rate_sigma
    notes = " ".join(est.notes())
    assert "1 timestamp gap(s) longer than 0.05 s" in notes and "0 outside a stance" in notes
    assert "joins each gap's two ends" in notes


def test_a_swing_gap_is_one_neutral_interval_loosened_in_tilt_as_the_ekf_inflates(walk):
    """A 1e6 s clock jump mid-swing: the gap's two ends are keyframes, the factor
    between them keeps the attitude and velocity (no rotation, gravity cancelled)
    with the variances (gap_rate_sigma Δt)² on tilt and (gap_accel_sigma Δt)² on
    velocity added over the 1 s join, and the heading of the rest of the walk does
    not jump."""
    m = _swing_middle(walk, len(_stances(walk)) // 2)
    cut = drop_samples(walk, m, m + 1, 1e6)
    est = _smoother(compute_covariance=False)
    traj = est.estimate(cut)
    assert est.moving_gaps_ == 1
    problem = est.problem_
    pim = _gap_factor(est, m).preintegratedMeasurements()
    assert pim.deltaTij() == pytest.approx(1.0)  # joined: one JOIN_GAP_S step
    cov = pim.preintMeasCov()  # [rotation, position, velocity]
    # tilt loosened by gap_rate_sigma x 1 s about the level axes, heading (about the vertical) not
    w, vecs = np.linalg.eigh(cov[:3, :3])
    assert np.sqrt(w[1:]) == pytest.approx(np.full(2, est.gap_rate_sigma * 1.0), rel=0.01)
    assert np.sqrt(w[0]) < 0.01 * est.gap_rate_sigma
    down_b = quat_to_matrix(traj.attitude[m - 1]).T @ np.array([0.0, 0.0, 1.0])  # body frame (no mounting)
    assert abs(vecs[:, 0] @ down_b) > np.cos(0.1)
    assert np.sqrt(np.diag(cov)[6:]) == pytest.approx(np.full(3, est.gap_accel_sigma * 1.0), rel=0.01)
    # neutral: the raw sample is the gyro bias, so the bias-corrected turn is zero
    assert gtsam.Rot3.Logmap(pim.deltaRij()) == pytest.approx(problem.units[0].bias[3:] * 1.0, abs=1e-9)
    true = walk.truth.position[np.r_[0:m, m + 1:walk.primary.n_samples]]
    true = true - true[0]
    err = np.linalg.norm(traj.position - true, axis=1)
    speed = np.linalg.norm(np.diff(walk.truth.position, axis=0), axis=1) / np.diff(walk.primary.t)
    # before the gap as without it; after it, off by at most what the 1 s join moves the foot at its speed
    assert np.sqrt(np.mean(err[: m - 1] ** 2)) < 0.05 and err.max() < 1.1 * speed.max() * 1.0
    yaw = np.unwrap(_yaw(traj.attitude))
    true_yaw = np.unwrap(_yaw(walk.truth.extras["attitude"])) if "attitude" in walk.truth.extras else None
    jump = yaw[m] - yaw[m - 1]
    if true_yaw is not None:
        jump -= true_yaw[m + 1] - true_yaw[m - 1]
    assert abs(jump) < 0.2  # rad


def test_a_joined_gap_gets_the_neutral_sample_and_a_real_one_the_mean_of_its_ends():
    """Joined (its length unknown): no rotation, gravity and the bias cancelled, so
    the foot keeps attitude and velocity; on the real clock: the trapezoid mean."""
    rng = np.random.default_rng(0)
    R_nb = quat_to_matrix(euler_to_quat(0.3, -0.2, 1.1))[None].repeat(2, axis=0)
    R_bs = quat_to_matrix(euler_to_quat(0.0, 0.1, -0.4))
    bias = rng.normal(0, 0.05, 6)

    @dataclasses.dataclass
    class S:
        gyro: np.ndarray
        accel: np.ndarray

    s = S(rng.normal(0, 3, (6, 3)), rng.normal(0, 20, (6, 3)))
    unit = UnitModel.__new__(UnitModel)
    object.__setattr__(unit, "bias", bias)
    (out,) = _gap_samples([s], [unit], [R_bs], np.array([1, 3]), np.array([False, True]), R_nb, 9.81)
    assert out.gyro[3] == pytest.approx(bias[3:])
    f_n = R_nb[1] @ R_bs @ (out.accel[3] - bias[:3])
    assert f_n + np.array([0.0, 0.0, 9.81]) == pytest.approx(np.zeros(3), abs=1e-12)  # a_n = f_n + g_n = 0
    assert out.gyro[1] == pytest.approx(0.5 * (s.gyro[1] + s.gyro[2]))
    assert out.accel[1] == pytest.approx(0.5 * (s.accel[1] + s.accel[2]))
    assert np.array_equal(out.gyro[[0, 2, 4, 5]], s.gyro[[0, 2, 4, 5]])


def test_a_gap_is_unknown_when_joined_or_when_its_ends_would_turn_the_foot_past_a_quarter_turn():
    t = np.array([0.0, 0.01, 0.31, 0.32, 0.62, 0.63, 1.63])
    gyro = np.zeros((7, 3))
    gyro[1:3, 1] = 0.9 * MAX_GAP_TURN / 0.3  # mean rate x 0.3 s: 0.9 of the bound
    gyro[3:5, 1] = 1.1 * MAX_GAP_TURN / 0.3
    sample = np.array([1, 3, 5])
    unknown = unknown_gaps(gyro, sample, t[sample + 1] - t[sample], np.array([False, False, True]))
    assert unknown.tolist() == [False, True, True]


def test_the_gap_settings_are_the_ekfs_and_none_integrates_every_interval(walk):
    from footnav.errors import ConfigError
    from footnav.estimators.ekf import ZuptEKF

    for key in ("gap_limit", "gap_accel_sigma", "gap_rate_sigma"):
        assert getattr(GraphSmoother(), key) == getattr(ZuptEKF(), key)
    with pytest.raises(ConfigError, match="gap_limit must be a positive"):
        GraphSmoother(gap_limit=0.0)
    m = _swing_middle(walk, 4)
    cut = drop_samples(walk, m - 5, m + 5, 0.0)  # 10 samples at 200 Hz: a 55 ms interval mid-swing
    est = _smoother(compute_covariance=False)
    est.estimate(cut)
    assert est.moving_gaps_ == 1 and m - 6 in est.keyframes_.index and m - 5 in est.keyframes_.index
    off = _smoother(compute_covariance=False, gap_limit=None)
    off.estimate(cut)
    assert off.gaps_ == [] and not any("gap" in n for n in off.notes())


def test_fixed_windows_are_spread_on_the_integration_clock_across_a_joined_gap():
    """A 1e6 s clock jump mid-walk: the windows split the walk as its integration
    clock runs (the gap lasts 1 s there), not its stamps, so they stay even."""
    from footnav.data.simulate import simulate

    rec = simulate("track", seed=0, rate_hz=100.0, sensor="3dm-gx5-25", timing=None)
    iv = _stances(rec)
    m = int((iv[len(iv) // 2 - 1][1] + iv[len(iv) // 2][0]) // 2)
    cut = drop_samples(rec, m, m + 1, 1e6)
    est = GraphSmoother(window="fixed", window_s=60.0, window_overlap_s=10.0, progress=False, compute_covariance=False)
    traj = est.estimate(cut)
    kfs = est.keyframes_
    keeps = [w.keep for w in est.windows_.windows] + [kfs.n]
    spans = np.diff(kfs.index[np.minimum(keeps, kfs.n - 1)])
    assert len(est.windows_.windows) == round((rec.primary.t[-1] - rec.primary.t[0]) / 60.0)
    assert spans.max() < 1.5 * spans.min()
    assert np.isfinite(traj.position).all()
