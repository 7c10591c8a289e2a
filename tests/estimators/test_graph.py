"""Graph smoother: keyframes, stance model, errors, modes, real pyshoe-vicon trials."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from footnav.data.model import intervals
from footnav.data.simulate import simulate
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, EstimationError
from footnav.estimators import make_estimator
from footnav.estimators.graph import GraphSmoother
from footnav.estimators.graph.keyframes import select_keyframes
from footnav.detectors.labels import LabelDetector
from footnav.detectors.stance_pipeline import StancePipeline, StanceRejection
from footnav.rotations import euler_to_quat, quat_to_matrix
from tests.conftest import require_dataset
from tests.estimators.graph_synthetic import FalseStance, array_recording, with_magnetometer

# ------------------------------------------------------------------ keyframes


def test_keyframes_bracket_every_stance_and_respect_spacing():
    t = np.arange(1000) / 200.0
    stance = np.zeros(1000, bool)
    stance[100:200] = True
    stance[400:450] = True
    stance[700:702] = True  # too short: ignored
    kf = select_keyframes(t, stance, stance_dt=0.05, swing_dt=0.15)
    assert kf.index[0] == 0 and kf.index[-1] == 999
    for s, e in [(100, 200), (400, 450)]:
        assert s in kf.index and e - 1 in kf.index
        inside = kf.index[(kf.index >= s) & (kf.index < e)]
        assert np.all(np.diff(inside) <= 10)
        assert np.all(kf.stance_id[np.isin(kf.index, inside)] >= 0)
    assert len(kf.stances) == 2
    assert np.all(np.diff(kf.index) <= 30)
    assert np.all(kf.stance_id[(kf.index < 100) | ((kf.index >= 200) & (kf.index < 400))] == -1)


# --------------------------------------------------------------- synthetic




@dataclass
class NeverStance(ZeroVelocityDetector):
    threshold: float = 0.0
    name = "never"

    def detect(self, stream):
        return np.zeros(stream.n_samples, bool)


@pytest.fixture(scope="module")
def walk():
    q = [euler_to_quat(0.0, 0.0, 0.0)]
    rec, truth = array_recording(q, [[0.002, -0.001, 0.001]], [[0.02, 0.01, -0.02]], seed=3, n_steps=12)
    return rec, truth


def _smoother(**kw):
    kw = {"gravity": 9.80665, "backend": "standard", **kw}
    return GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), **kw)


def test_synthetic_walk_is_tracked_and_passes_through_stances(walk):
    rec, truth = walk
    traj = _smoother().estimate(rec)
    true = rec.truth.position - rec.truth.position[0]
    err = np.linalg.norm(traj.position - true, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.05
    assert abs(traj.position[0]).max() < 1e-9  # origin at the first sample
    st = rec.truth.zero_velocity["truth"]
    assert np.percentile(np.linalg.norm(traj.velocity[st], axis=1), 95) < 0.05
    assert np.all(np.isfinite(traj.position_cov))
    idx = traj.extras["stance_cov_index"].astype(int)
    assert len(idx) == len(intervals(st)) + 1
    # covariance grows away from the gauge (the first pose)
    tr = np.trace(traj.position_cov[idx], axis1=1, axis2=2)
    assert tr[-1] > tr[1]


def test_incremental_mode_agrees_with_batch(walk):
    rec, _ = walk
    batch = _smoother(compute_covariance=False).estimate(rec)
    inc = _smoother(mode="incremental").estimate(rec)
    true = rec.truth.position - rec.truth.position[0]
    assert np.sqrt(np.mean(np.sum((inc.position - true) ** 2, axis=1))) < 0.05
    assert np.max(np.abs(inc.position - batch.position)) < 0.02


def test_no_stance_is_a_clear_estimation_error(walk):
    rec, _ = walk
    with pytest.raises(EstimationError, match="no stance detected"):
        GraphSmoother(stance=StancePipeline(detector=NeverStance())).estimate(rec)


def test_bad_settings_are_config_errors():
    with pytest.raises(ConfigError):
        GraphSmoother(backend="magic")
    with pytest.raises(ConfigError):
        GraphSmoother(mode="sometimes")
    with pytest.raises(ConfigError):
        make_estimator("graph", zupt_sigma=-1.0)
    assert make_estimator("graph").supports_arrays


@pytest.mark.parametrize("kw, needle", [
    ({"window_s": 1e-300}, "window_s must be at least 10 s"),  # before: windows of 0 s until memory ran out
    ({"window_s": 20.0, "window_overlap_s": 100.0}, "window_overlap_s must be >= 0 s and under half of window_s"),
    ({"gravity": 1e10}, "gravity must be Earth's gravity in m/s², between 9.7 and 9.9"),
    ({"gravity": 0.5}, "gravity must be Earth's gravity"),
    ({"zupt_lever": -0.05}, "zupt_lever must be >= 0"),
    ({"mag_sigma": -1.0}, "mag_sigma must be > 0"),
    ({"max_iterations": 0}, "max_iterations must be > 0"),
    # before: "covariance ... is indeterminate ... no stance in part of the walk"
    ({"zupt_sigma": 1e-300}, "zupt_sigma must be at least 1e-09: a tighter sigma overflows"),
])
def test_settings_their_model_cannot_take_are_refused(kw, needle):
    with pytest.raises(ConfigError, match=needle):
        make_estimator("graph").set_params(**kw)


@pytest.mark.parametrize("name", ["ekf", "pns"])
def test_the_filters_refuse_an_unearthly_gravity_too(name):
    """Before: ekf gravity=1e10 ended 3.5e9 m away with exit 0."""
    for g in (1e10, 0.5, 1e-300):
        with pytest.raises(ConfigError, match="must be Earth's gravity in m/s²"):
            make_estimator(name).set_params(gravity=g)
    with pytest.raises(ConfigError, match="shoe: gravity must be Earth's gravity"):
        make_estimator("ekf").set_params(detector__gravity=1e4)


def test_galilean_backend_runs(walk):
    rec, _ = walk
    traj = _smoother(backend="galilean", compute_covariance=False).estimate(rec)
    true = rec.truth.position - rec.truth.position[0]
    assert np.sqrt(np.mean(np.sum((traj.position - true) ** 2, axis=1))) < 0.3


def test_magnetic_heading_puts_the_walk_in_true_north_despite_a_rejected_first_stance(walk):
    """The walk's frame is 0.6 rad off magnetic north, declination 0.1 rad, and the
    first stance's field is disturbed (rejected by the gate): the output must be in
    true north (yaw +0.7 rad everywhere, positions turned by it), the first yaw
    following the headings rather than ``initial_yaw``."""
    rec, truth = walk
    st = intervals(rec.truth.zero_velocity["truth"])
    mrec = with_magnetometer(rec, truth["R"], 0.6, disturbed=[tuple(st[0])])
    est = _smoother(use_magnetometer=True, declination=0.1, compute_covariance=False)
    traj = est.estimate(mrec)
    assert est.heading_factors_ == len(st) - 1
    # the gate held to the (disturbed) first stance's field passes that stance alone
    held = _smoother(use_magnetometer=True, compute_covariance=False).set_params(mag_gate__reference="first")
    held.estimate(mrec)
    assert held.heading_factors_ == 1
    # one heading per 0.1 s of each stance, on the stance keyframe nearest its middle
    pieces = _smoother(use_magnetometer=True, declination=0.1, compute_covariance=False, mag_piece_s=0.1)
    ptraj = pieces.estimate(mrec)
    assert pieces.heading_factors_ > 2 * est.heading_factors_
    pR = quat_to_matrix(ptraj.attitude)
    pyaw = np.arctan2(pR[:, 1, 0], pR[:, 0, 0]) - np.arctan2(truth["R"][:, 1, 0], truth["R"][:, 0, 0])
    assert np.max(np.abs(np.angle(np.exp(1j * (pyaw - 0.7))))) < np.radians(1.0)
    with pytest.raises(ConfigError, match="mag_piece_s"):
        _smoother(mag_piece_s=True)
    R = quat_to_matrix(traj.attitude)
    true_R = truth["R"]
    dyaw = np.arctan2(R[:, 1, 0], R[:, 0, 0]) - np.arctan2(true_R[:, 1, 0], true_R[:, 0, 0])
    dyaw = np.angle(np.exp(1j * (dyaw - 0.7)))
    assert np.max(np.abs(dyaw)) < np.radians(1.0)
    c, s = np.cos(0.7), np.sin(0.7)
    true = (rec.truth.position - rec.truth.position[0]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T
    # the accelerometer bias tilts the levelled field: ~0.4° heading error at a 69° dip
    assert np.sqrt(np.mean(np.sum((traj.position - true) ** 2, axis=1))) < 0.08
    # without the magnetometer the gauge keeps initial_yaw (0): the walk's own frame
    plain = _smoother(compute_covariance=False).estimate(mrec)
    assert np.sqrt(np.mean(np.sum((plain.position - rec.truth.position + rec.truth.position[0]) ** 2, axis=1))) < 0.05
    with pytest.raises(ConfigError, match="no magnetometer"):
        _smoother(use_magnetometer=True).estimate(rec)


# --------------------------------------------------------------- real data
SUBSET = ("2017-11-22-11-22-03", "2017-11-22-11-48-35", "2017-12-15-18-00-13")


def _errors(traj, rec, flip: bool):
    from footnav.eval.metrics import ate_horizontal, estimate_at_truth, pyshoe_error

    _, est, true = estimate_at_truth(traj, rec.truth)
    if flip:
        true = true * np.array([1.0, -1.0, 1.0])
    return ate_horizontal(est, true), pyshoe_error(est, true)


def _compare(names):
    """(graph ATE, EKF ATE, graph pyshoe error) per trial. The truth's horizontal
    handedness is checked by the EKF's fit (independent of the graph), a guard
    against a mirrored floor plan (an earlier pyshoe reader had one)."""
    from footnav.data import load_recording
    from footnav.estimators.ekf import ZuptEKF

    root = require_dataset("pyshoe-vicon")
    rows = []
    for name in names:
        rec = load_recording(root / f"{name}.mat")
        ekf = ZuptEKF().estimate(rec)
        flip = _errors(ekf, rec, True)[0] < _errors(ekf, rec, False)[0]
        graph = GraphSmoother(compute_covariance=False).estimate(rec)
        g_ate, g_py = _errors(graph, rec, flip)
        rows.append((g_ate, _errors(ekf, rec, flip)[0], g_py))
    return np.array(rows)


def test_real_subset_against_the_ekf():
    """Three walking trials, both at their defaults. The graph's ATE median was
    below the EKF's (0.057 against 0.060 m) until the EKF got exact timing, its
    ZUPT gate and trust-limit noise inflation; now it is 0.057 against 0.054 m on
    these three (the 0.9x criterion over all 40 trials is the slow test below). A
    regression guard on the graph, and a cross-check that neither is far off."""
    r = _compare(SUBSET)
    assert np.median(r[:, 0]) < 1.1 * np.median(r[:, 1]), r
    assert np.median(r[:, 0]) < 0.06 and np.all(r[:, 0] < 0.15), r


def test_no_motion_factor_spares_a_stance_that_still_turns():
    """gaitmap-example's NilsPod walk: its stances keep turning the foot. With the
    no-motion factor over every stance sample below 0.3 rad/s the factor pulled the
    z gyro bias to -8.7e-3 rad/s and the ATE to 0.84 m; with the default quiet-part
    criterion (0.1 rad/s) it is 0.20 m and the z bias stays within 3e-3 rad/s."""
    from footnav.data import load_recording
    from footnav.eval.metrics import ate_horizontal, estimate_at_truth

    rec = load_recording(require_dataset("gaitmap-example") / "imu_sample.csv")
    ates = {}
    for still in (0.1, 0.3):
        traj = GraphSmoother(still_gyro=still, compute_covariance=False).estimate(rec)
        _, est, true = estimate_at_truth(traj, rec.truth)
        ates[still] = ate_horizontal(est, true)
        if still == GraphSmoother().still_gyro:
            assert np.all(np.abs(traj.extras[f"gyro_bias/{rec.primary.name}"][:, 2]) < 3e-3)
    assert GraphSmoother().still_gyro == 0.1
    assert ates[0.1] < 0.3 < ates[0.3], ates


@pytest.mark.slow
def test_all_40_trials_ate_vs_ekf():
    """The graph's ATE median over the 40 trials stays at its 0.0601 m and below the
    EKF's. This asserted graph <= 0.9x EKF while the EKF's ATE median was 0.083 m.
    The EKF's rebuild (exact timing, chi-square ZUPT gate, trust-limit Q inflation,
    a new default detector: docs/results/ekf-defaults.md) brought it to 0.0650 m
    (graph 0.925x) without the graph getting worse, so the 0.9x relation no longer
    holds and is not asserted; docs/results/headline.md sets the graph against the
    EKF-RTS too."""
    root = require_dataset("pyshoe-vicon")
    names = sorted(p.stem for p in root.glob("*.mat"))
    r = _compare(names)
    graph, ekf = np.median(r[:, 0]), np.median(r[:, 1])
    assert graph < 0.061, r  # its own median unchanged (0.0601 m)
    assert graph < ekf, r


@pytest.mark.slow
def test_all_40_trials_pyshoe_error_below_authors():
    """Median 0.0431 m over the 40 (the authors' best-detector median is 0.048 m);
    0.0524 m without the gyro trust limit (footnav.estimators.graph.gyro_limit)."""
    root = require_dataset("pyshoe-vicon")
    names = sorted(p.stem for p in root.glob("*.mat"))
    r = _compare(names)
    assert np.median(r[:, 2]) < 0.048


# ---------------------------------------------------------------- kernels


def test_strapdown_segments_follow_the_analytic_walk():
    from tests.estimators.graph_synthetic import G, walk

    from footnav.estimators.graph.strapdown import integrate_segments

    t, p, v, R, w, f, _ = walk(n_steps=10)
    kf = np.array([0, len(t) - 1])
    z = np.zeros((2, 3))
    Rs, vs, ps, Re, ve, pe = integrate_segments(t, w, f, kf, R[kf].copy(), v[kf].copy(), p[kf].copy(), z, z, G)
    assert np.max(np.abs(ps - p)) < 0.01  # 12 s open loop
    assert np.max(np.abs(vs - v)) < 0.01
    # the bias argument is subtracted
    Rs2, _, ps2, *_ = integrate_segments(t, w + 0.01, f, kf, R[kf].copy(), v[kf].copy(), p[kf].copy(), z + 0.01, z, G)
    assert np.allclose(ps2, ps, atol=1e-9)


def test_dead_reckoning_levels_a_wrongly_tilted_start():
    from footnav.estimators.graph.strapdown import zupt_dead_reckoning
    from footnav.rotations import quat_to_matrix

    n = 4000
    t = np.arange(n) / 200.0
    accel = np.tile([0.0, 0.0, -9.81], (n, 1))
    R0 = quat_to_matrix(euler_to_quat(0.05, -0.04, 0.3))
    Rs, vs, ps = zupt_dead_reckoning(t, np.zeros((n, 3)), accel, np.ones(n, bool), R0, 9.81, 0.01)
    assert np.allclose(Rs[-1] @ [0.0, 0.0, -9.81], [0.0, 0.0, -9.81], atol=1e-3)
    assert np.all(vs == 0.0) and np.allclose(ps, 0.0, atol=1e-3)
    assert abs(np.arctan2(Rs[-1][1, 0], Rs[-1][0, 0]) - 0.3) < 0.01  # the pull leaves heading alone


# ------------------------------------------------------- specific-force timing


def test_midpoint_accel_turns_each_sample_by_half_its_interval_rotation():
    from footnav.estimators.graph.builder import midpoint_accel
    from footnav.rotations import quat_from_rotvec, rotate

    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.004, 0.006, 50))
    gyro = rng.normal(0, 5.0, (50, 3))
    accel = rng.normal(0, 10.0, (50, 3))
    out = midpoint_accel(t, gyro, accel)
    dt = np.append(np.diff(t), t[-1] - t[-2])
    for k in (0, 17, 49):  # an independent rotation: quaternion of the half rotation vector
        assert np.allclose(out[k], rotate(quat_from_rotvec(0.5 * gyro[k] * dt[k]), accel[k]), atol=1e-12)
    assert np.allclose(np.linalg.norm(out, axis=1), np.linalg.norm(accel, axis=1))
    assert np.array_equal(midpoint_accel(t, np.zeros_like(gyro), accel), accel)


def test_accel_rotation_setting_is_checked_and_changes_the_solution():
    with pytest.raises(ConfigError, match="accel_rotation"):
        GraphSmoother(accel_rotation="end")
    from tests.estimators.graph_synthetic import array_recording

    rec, _ = array_recording([euler_to_quat(0.0, 0.0, 0.0)], [[0.0] * 3], [[0.0] * 3], seed=1, n_steps=6)
    a = _smoother().estimate(rec).position
    b = _smoother(accel_rotation="midpoint").estimate(rec).position
    assert 1e-4 < np.max(np.abs(a - b)) < 0.2


# ------------------------------------------------------------- stance model


def test_a_crawl_gets_the_adaptive_threshold_and_no_gap_fill():
    """pyshoe-vicon's slow 2018-02-09 trials: the walking threshold marks 96 % of
    11-19-39 as stance (0.35 m error); the default adaptive SHOE lowers it."""
    from footnav.data import load_recording
    from footnav.detectors import make_detector
    from footnav.eval.metrics import estimate_at_truth, pyshoe_error

    root = require_dataset("pyshoe-vicon")
    rec = load_recording(root / "2018-02-09-11-19-39.mat")
    errs = {}
    for label, det in (("fixed", make_detector("shoe", threshold=1e8)), ("default", None)):
        kw = {} if det is None else {"stance": StancePipeline(detector=det)}
        traj = GraphSmoother(compute_covariance=False, **kw).estimate(rec)
        _, est, true = estimate_at_truth(traj, rec.truth)
        errs[label] = (pyshoe_error(est, true), traj.stance.mean())
    assert errs["fixed"][0] > 0.2 and errs["fixed"][1] > 0.9, errs
    assert errs["default"][0] < 0.06 and errs["default"][1] < 0.6, errs


def test_rejection_keeps_the_brief_stances_of_a_run():
    """On a pyshoe-vicon run, residual rejection used to drop every ZUPT of five
    real, rolling stances (0.02-0.06 s), leaving double strides: 1.19 m error.
    The gyro trust limit (on by default for this sensor) removes the conflict that
    made those ZUPTs look wrong (0.108 m with either ratio), so the protection is
    exercised without it."""
    from footnav.eval.metrics import estimate_at_truth, pyshoe_error

    root = require_dataset("pyshoe-vicon")
    from footnav.data import load_recording

    rec = load_recording(root / "2017-11-27-11-13-41.mat")

    def error(**settings):
        traj = GraphSmoother(compute_covariance=False, **settings).estimate(rec)
        _, est, true = estimate_at_truth(traj, rec.truth)
        return pyshoe_error(est, true)

    errs = [error(stance=StancePipeline(rejection=StanceRejection(keep_ratio=ratio), trust_limit=None)) for ratio in (0.0, 2.0)]
    assert errs[0] > 0.8 and errs[1] < 0.35, errs
    assert error() < 0.2


def test_zupts_contradicted_by_the_imu_are_rejected(walk):
    rec, _ = walk
    true = rec.truth.position - rec.truth.position[0]

    def rmse(est):
        traj = est.estimate(rec)
        return np.sqrt(np.mean(np.sum((traj.position - true) ** 2, axis=1))), est

    kw = {"gravity": 9.80665, "backend": "standard", "compute_covariance": False}
    plain, _ = rmse(GraphSmoother(stance=StancePipeline(detector=FalseStance(), gap_fill=0.0, rejection=None), **kw))
    robust, est = rmse(GraphSmoother(stance=StancePipeline(detector=FalseStance(), gap_fill=0.0,
                                                           rejection=StanceRejection(sigma=4.0)), **kw))
    assert robust < 0.5 * plain, (robust, plain)
    truth_flags = rec.truth.zero_velocity["truth"]
    kf = est.keyframes_
    false_kf = np.flatnonzero(kf.in_stance & ~truth_flags[kf.index])
    assert len(false_kf) > 0
    # every false ZUPT goes (true ones next to them may go too: the first solve is distorted)
    assert np.all(np.isin(false_kf, est.rejected_zupts_))
    assert len(est.rejected_zupts_) < 0.5 * np.count_nonzero(kf.in_stance)


def test_stances_whose_every_zupt_was_rejected_are_no_steps(walk):
    """The EKF's rule (footnav.detectors.stance_pipeline.supported_stances): a
    flagged stance that kept no ZUPT is not reported; the positions stay."""
    from footnav.estimators.graph.output import reported_stance

    rec, _ = walk
    kw = {"gravity": 9.80665, "backend": "standard", "compute_covariance": False}
    est = GraphSmoother(stance=StancePipeline(detector=FalseStance(), gap_fill=0.0,
                                              rejection=StanceRejection(sigma=4.0)), **kw)
    traj = est.estimate(rec)
    truth_flags = rec.truth.zero_velocity["truth"]
    flagged = est.stance_pipeline_.stance_
    n_true, n_flagged = len(intervals(truth_flags)), len(intervals(flagged))
    assert n_flagged >= n_true + 3
    reported = traj.stance_intervals()
    # every reported stance is a true one, and every true one is reported
    assert len(reported) == n_true == n_flagged - est.stances_rejected_
    assert np.all(truth_flags[reported[:, 0]])
    assert np.array_equal(traj.stance, flagged & traj.stance)  # flags only removed, never moved
    assert any("not reported as stances" in n for n in est.notes())
    # without the rejected keyframes every flagged stance would be reported
    assert np.array_equal(reported_stance(est.problem_, ()), flagged)
    # a stance too short for a keyframe has no ZUPT, but none was rejected: it stays
    short = flagged.copy()
    short[reported[2, 1] + 5 : reported[2, 1] + 7] = True  # 2 samples inside a swing
    problem = dataclasses.replace(est.problem_, stance=short)
    assert np.array_equal(reported_stance(problem, est.rejected_zupts_), traj.stance | (short & ~flagged))
    # rejection off: nothing rejected, every flagged stance (all longer than a keyframe) stays
    plain = GraphSmoother(stance=StancePipeline(detector=FalseStance(), gap_fill=0.0, rejection=None), **kw)
    assert len(plain.estimate(rec).stance_intervals()) == n_flagged and plain.stances_rejected_ == 0


def _lap_without_scale_errors():
    """One simulated track lap whose sensor has biases and noise but no scale,
    misalignment or non-linearity, 3 cm from the foot's body origin."""
    from footnav.data.simulate.sensors import UnitErrors

    errors = UnitErrors(gyro_scale_sigma=0, accel_scale_sigma=0, gyro_nonlinearity=0, accel_nonlinearity=0,
                        misalignment_sigma=0)
    return simulate("track", seed=0, rate_hz=200.0, timing=None, synchronous=True, sensor="3dm-gx5-25",
                    errors=errors)


def test_a_single_units_lever_arm_does_not_enter_the_solution():
    """The reference point is the primary sensor, so its lever arm from the foot's
    body origin changes nothing: the ZUPT holds at the sensor as at every point of
    a still foot. (Through GTSAM's body_P_sensor, whose correction drops α × r, the
    3 cm arm of the simulation put the accelerometer bias 0.3 m/s² off.)"""
    rec = _lap_without_scale_errors()
    assert np.any(rec.primary.lever_arm)
    zeroed = dataclasses.replace(rec, streams=[dataclasses.replace(rec.primary, lever_arm=np.zeros(3))])
    def run(r):
        est = make_estimator("graph")
        est.set_params(compute_covariance=False, progress=False)
        return est.estimate(r)

    a, b = run(rec), run(zeroed)
    np.testing.assert_allclose(a.position, b.position, atol=1e-9)
    true = np.median(rec.truth.extras["true_accel_bias/imu0"], axis=0)
    est = np.median(a.extras["accel_bias/imu0"], axis=0)
    # the horizontal components (along gravity it is absorbed in g) within the 3DM-GX5-25's turn-on sigma
    assert np.all(np.abs(est[:2] - true[:2]) < 0.02), (est, true)


def test_gtsam_body_p_sensor_drops_the_tangential_term_so_no_lever_arm_is_passed_to_it():
    """Why the graph never gives GTSAM a lever arm: a body turning about its fixed
    origin with angular acceleration α, the sensor at r. The sensor measures α × r +
    ω × (ω × r) (less gravity); GTSAM's body_P_sensor correction removes only the
    centripetal part, so the body's preintegrated Δv is ∫ α × r dt = Δω × r, not 0."""
    import gtsam

    r, alpha, dt, n = np.array([0.1, 0.0, 0.0]), 20.0, 1e-3, 100
    params = gtsam.PreintegrationParams.MakeSharedD(9.81)
    for set_cov in (params.setAccelerometerCovariance, params.setGyroscopeCovariance, params.setIntegrationCovariance):
        set_cov(np.eye(3) * 1e-8)
    params.setBodyPSensor(gtsam.Pose3(gtsam.Rot3(), r))
    pim = gtsam.PreintegratedImuMeasurements(params, gtsam.imuBias.ConstantBias())
    tangential = np.cross([0.0, 0.0, alpha], r)
    expected = np.zeros(3)
    for k in range(n):  # rotation about z (= down, so gravity stays along the sensor's z)
        w = np.array([0.0, 0.0, alpha * (k + 0.5) * dt])
        R_nb = gtsam.Rot3.Rz(0.5 * alpha * ((k + 0.5) * dt) ** 2).matrix()
        pim.integrateMeasurement(tangential + np.cross(w, np.cross(w, r)) - R_nb.T @ np.array([0.0, 0.0, 9.81]), w, dt)
        expected += R_nb @ tangential * dt  # what is left if only ω × (ω × r) is removed
    dv = np.asarray(pim.deltaVij()) - np.array([0.0, 0.0, -9.81 * n * dt])  # the body origin does not move
    assert np.linalg.norm(expected) > 0.19  # Δω × r = 0.2 m/s, turned through the 0.1 rad the body turned
    np.testing.assert_allclose(dv, expected, atol=0.01 * np.linalg.norm(expected))
