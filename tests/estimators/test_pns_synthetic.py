"""PNS on a synthetic walk with known truth (ideal sensors), and the ZUPT drift
removal on its own.

The generator here is deliberately simple and analytic: the foot rests (level,
heading of the path) at footprints on a circle, and swings between them with a
minimum-jerk horizontal profile, a smooth lift, a pitch swing and a min-jerk
heading change; gyro and specific force follow from the analytic derivatives.
"""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, intervals
from footnav.detectors.angular_rate import AngularRateDetector
from footnav.estimators.pns import PNS
from footnav.estimators.pns.zupt import integrate_position, zupt_velocity
from footnav.rotations import euler_to_quat, quat_to_matrix

G = 9.80665
FIELD_NED = np.array([0.2, 0.03, 0.4])


def synthetic_walk(length_m=400.0, stride_m=1.4, rate=200.0, swing_s=0.7, stance_s=0.4,
                   first_stance_s=1.0, lift_m=0.12, pitch_amp=1.2):
    """A closed circular walk of ``length_m``: returns (recording, truth dict with
    ``position`` (N, 3) NED, ``stance`` (N,) bool, ``quat`` (N, 4))."""
    n_strides = int(round(length_m / stride_m))
    radius = length_m / (2 * np.pi)
    beta = 2 * np.pi * np.arange(n_strides + 1) / n_strides
    foot = np.stack([radius * np.sin(beta), radius * (1 - np.cos(beta))], axis=1)
    heading = beta
    n_sw, n_st, n_0 = int(round(swing_s * rate)), int(round(stance_s * rate)), int(round(first_stance_s * rate))
    n = n_0 + n_strides * (n_sw + n_st)
    t = np.arange(n) / rate
    pos = np.zeros((n, 3))
    acc_n = np.zeros((n, 3))
    yaw = np.zeros(n)
    yaw_rate = np.zeros(n)
    pitch = np.zeros(n)
    pitch_rate = np.zeros(n)
    stance = np.ones(n, bool)
    pos[:n_0, :2] = foot[0]
    for i in range(n_strides):
        a = n_0 + i * (n_sw + n_st)
        tau = np.arange(n_sw) / n_sw
        T = swing_s
        # translation and turn in the middle 80 % of the swing: the foot rotates
        # (heel off, toe landing) before it accelerates and after it stops, as a
        # real foot does
        r = np.clip((tau - 0.1) / 0.8, 0.0, 1.0)
        Tr = 0.8 * T
        s = 10 * r**3 - 15 * r**4 + 6 * r**5
        ds = (30 * r**2 - 60 * r**3 + 30 * r**4) / Tr
        dds = (60 * r - 180 * r**2 + 120 * r**3) / Tr**2
        d = foot[i + 1] - foot[i]
        sl = slice(a, a + n_sw)
        pos[sl, :2] = foot[i] + s[:, None] * d
        acc_n[sl, :2] = dds[:, None] * d
        u, du = r * (1 - r), 1 - 2 * r
        pos[sl, 2] = -lift_m * 64 * u**3
        acc_n[sl, 2] = -lift_m * 64 * (6 * u * du**2 - 6 * u**2) / Tr**2
        dpsi = heading[i + 1] - heading[i]
        yaw[sl] = heading[i] + s * dpsi
        yaw_rate[sl] = ds * dpsi
        pitch[sl] = pitch_amp / 2 * (np.sin(2 * np.pi * tau) - 0.5 * np.sin(4 * np.pi * tau))
        pitch_rate[sl] = pitch_amp * np.pi * (np.cos(2 * np.pi * tau) - np.cos(4 * np.pi * tau)) / T
        stance[sl] = False
        st = slice(a + n_sw, a + n_sw + n_st)
        pos[st, :2] = foot[i + 1]
        yaw[st] = heading[i + 1]
    q = euler_to_quat(np.zeros(n), pitch, yaw)
    R = quat_to_matrix(q)
    gyro = np.stack([-yaw_rate * np.sin(pitch), pitch_rate, yaw_rate * np.cos(pitch)], axis=1)
    accel = np.einsum("nji,nj->ni", R, acc_n - np.array([0.0, 0.0, G]))
    mag = np.einsum("nji,j->ni", R, FIELD_NED)
    stream = ImuStream("imu0", t, gyro, accel, mag=mag, mag_unit="normalized", placement="right_foot",
                       nominal_rate_hz=rate)
    rec = Recording((stream,), truth=GroundTruth(closed_loop=True, path_length_m=n_strides * float(np.linalg.norm(foot[1] - foot[0])),
                                                 zero_velocity={"truth": stance}),
                    source=SourceInfo(path="synthetic-walk", format="test"))
    return rec, {"position": pos - pos[0], "stance": stance, "quat": q}


@pytest.fixture(scope="module")
def walk():
    return synthetic_walk()


def test_generator_is_self_consistent(walk):
    rec, truth = walk
    s = rec.primary
    assert np.allclose(s.gyro[truth["stance"]], 0.0)
    assert np.allclose(s.accel[truth["stance"]], [0.0, 0.0, -G])
    assert abs(rec.truth.path_length_m - 400.0) < 1.0
    assert np.linalg.norm(truth["position"][-1]) < 1e-9


def test_stance_detection_matches_truth_within_hysteresis_delay(walk):
    rec, truth = walk
    det = AngularRateDetector(threshold=0.35, n_consecutive=5).run(rec.primary)
    det_iv = det.stance_intervals_
    true_iv = intervals(truth["stance"])
    assert len(det_iv) == len(true_iv)
    # the smooth truth metric crosses the threshold within 10 samples (50 ms) of
    # each true motion boundary; the detected boundary is exactly the hysteresis
    # delay (N-1 = 4 samples) after that crossing
    below = det.metric_ < 0.35
    onset_cross = np.array([a + np.argmax(~below[a:]) for a in true_iv[:-1, 1] - 10])
    stance_cross = np.array([a + np.argmax(below[a:]) for a in true_iv[1:, 0] - 10])
    assert np.all(np.abs(onset_cross - true_iv[:-1, 1]) <= 10)
    assert np.all(np.abs(stance_cross - true_iv[1:, 0]) <= 10)
    assert np.array_equal(det_iv[:-1, 1] - onset_cross, np.full(len(onset_cross), 4))
    assert np.array_equal(det_iv[1:, 0] - stance_cross, np.full(len(stance_cross), 4))
    # so every detected boundary is within delay + crossing time of the truth
    assert np.all(np.abs(det_iv[1:, 0] - true_iv[1:, 0]) <= 4 + 10)
    assert np.all(np.abs(det_iv[:-1, 1] - true_iv[:-1, 1]) <= 4 + 10)
    # with N = 1 there is no delay: flags equal the per-sample test
    det1 = AngularRateDetector(threshold=0.35, n_consecutive=1).run(rec.primary)
    assert np.array_equal(det1.stance_, below)


@pytest.mark.parametrize("use_mag", [True, False])
def test_closed_400m_loop_ideal_sensors(walk, use_mag):
    rec, truth = walk
    traj = PNS(use_magnetometer=use_mag).estimate(rec)
    dist = rec.truth.path_length_m
    end_error = float(np.linalg.norm(traj.position[-1, :2] - traj.position[0, :2]))
    assert end_error < 0.005 * dist, end_error
    # the step-plot path has the truth's length, and the track follows the truth
    assert abs(traj.path_length() - dist) < 0.005 * dist
    steps_true = truth["position"][intervals(traj.stance)[:, 0] + 20]
    assert np.max(np.linalg.norm(traj.step_positions()[:, :2] - steps_true[:, :2], axis=1)) < 0.01 * dist


def test_linear_zupt_removes_constant_bias_ramp_exactly():
    rng = np.random.default_rng(3)
    n = 600
    t = np.cumsum(rng.uniform(0.004, 0.006, n))  # irregular sampling
    stance = np.ones(n, bool)
    stance[100:250] = False
    stance[330:480] = False
    acc = np.zeros((n, 3))
    for a, b in ((100, 250), (330, 480)):
        tau = (t[a:b] - t[a]) / (t[b] - t[a])
        acc[a:b] = np.sin(2 * np.pi * tau)[:, None] * np.array([3.0, -1.0, 0.5])
    bias = np.array([0.05, -0.02, 0.3])
    for save in (0, 20):
        v_clean = zupt_velocity(t, acc, stance, save)
        v_biased = zupt_velocity(t, acc + bias, stance, save)
        assert np.max(np.abs(v_biased - v_clean)) < 1e-12
        # without the correction the bias ramps the velocity up by bias * T
        raw = np.cumsum(np.r_[0.0, np.diff(t)][:, None] * bias, axis=0)
        assert np.max(np.abs(raw[250] - raw[100 - save])) > 1e-3
        # zero velocity in stance outside the windows, and at each stance start
        assert np.all(v_biased[:100 - save] == 0.0) and np.all(v_biased[250:330 - save] == 0.0)
        assert np.all(v_biased[480:] == 0.0)
    p = integrate_position(t, v_clean)
    assert np.allclose(p[0], 0.0)


def test_pns_trajectory_contract(walk):
    rec, _ = walk
    traj = PNS().estimate(rec)
    assert traj.n_samples == rec.primary.n_samples
    assert np.allclose(traj.position[0], 0.0)
    assert traj.estimator == "pns"
    assert traj.extras["metric"].shape == (traj.n_samples,)
    assert np.allclose(np.linalg.norm(traj.attitude, axis=1), 1.0)
    # velocity is exactly zero in stance except in the samples-to-save lead of a swing
    swing_ahead = np.convolve((~traj.stance).astype(int), np.ones(21, int))[20:] > 0
    quiet = traj.stance & ~swing_ahead
    assert quiet.sum() > 0.2 * traj.n_samples
    assert np.all(traj.velocity[quiet] == 0.0)
