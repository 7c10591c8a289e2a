"""The EKF's timing, gate and trust-limit treatment on simulated error-free walks
(known answers) and against the filterpy reference backend."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.data.model import intervals
from footnav.data.simulate import Gait, simulate
from footnav.data.simulate.gaps import gaps_in_stance
from footnav.data.simulate.sensors import SampleTiming
from footnav.detectors import make_detector
from footnav.detectors.labels import GivenStance, LabelDetector
from footnav.estimators.ekf import ZuptEKF, ZuptEKFRTS, used_stances
from footnav.estimators.ekf_kernel import shape_noise, transition
from footnav.estimators.ekf_reference import transition as ref_transition
from footnav.eval.metrics import horizontal_errors
from footnav.rotations import euler_to_quat, quat_to_matrix

#: a gentle walk (0.8 Hz, ±15° pitch, no heel-strike ringing): its IMU signals are
#: smooth at 60 Hz, so what remains is the integration's own error
GENTLE = Gait(heel_strike_peak_g=0.0, step_frequency_hz=0.8, toe_off_pitch_deg=-15.0,
              heel_strike_pitch_deg=8.0, stride_length_m=1.0)
#: 60, 150 and 400 Hz in clusters switching every 5 s on average, 0.5 ms jitter
WIDE = SampleTiming(rates_hz=(60.0, 150.0, 400.0), dwell_s=5.0, drop_rates_hz=(), drops_per_min=0.0, jitter_s=5e-4)


def _walk(timing, rate_hz=100.0, gait=GENTLE, sampling="point"):
    return simulate("track", ideal=True, timing=timing, rate_hz=rate_hz, seed=1, gait=gait, sampling=sampling)


def test_irregular_stamps_error_free_walk():
    rec = gaps_in_stance(_walk(WIDE))
    dt = np.diff(rec.primary.t)
    rate = 1 / dt
    assert dt.max() > 0.2 and rate.max() > 400 and np.any(np.abs(rate - 60) < 3)  # gaps, 60-400 Hz, jitter
    est = ZuptEKF(detector=make_detector("labels", label="truth"))
    traj = est.estimate(rec)
    err = horizontal_errors(traj.position, rec.truth.position)
    per_100m = 100 / rec.truth.path_length_m
    assert est.gaps_[0] == 2 and any("2 timestamp gap" in n for n in est.notes())
    # horizontal error after yaw + translation alignment: RMS within 1 cm per 100 m
    # (issue 15), the worst sample within 1.5 cm per 100 m (measured 1.03 cm)
    assert np.sqrt(np.mean(err**2)) * per_100m < 0.01, np.sqrt(np.mean(err**2)) * per_100m
    assert err.max() * per_100m < 0.015, err.max() * per_100m
    # the nominal-rate assumption this replaces is metres off on the same data
    old = ZuptEKF(detector=make_detector("labels", label="truth"), timing="median", integration="hold")
    assert horizontal_errors(old.estimate(rec).position, rec.truth.position).max() > 50 * err.max()


def _rms_per_100m(rec) -> float:
    traj = ZuptEKF(detector=make_detector("labels", label="truth")).estimate(rec)
    err = horizontal_errors(traj.position, rec.truth.position)
    return float(np.sqrt(np.mean(err**2)) * 100 / rec.truth.path_length_m)


def test_irregular_stamps_normal_gait():
    """The simulator's normal walking gait (1.83 Hz, -40/+22 deg pitch, 1.5 g heel
    strike ringing at 20 Hz) with irregular stamps, jitter and gaps: 150-400 Hz
    stays within issue 15's 1 cm per 100 m; with 60 Hz clusters added, the error
    is what the same rates give on regular stamps (the irregular timing costs
    nothing of its own). At a regular 60 Hz this gait alone is above the bound:
    its toe-off (-40 deg within about 0.13 s), its heel-strike ringing and the
    acceleration steps at the centres of the simulator's asymmetric bumps (C1
    there) hold more than 60 Hz samples carry; a cubic rule through four samples
    integrates a stride's acceleration no better than the quadratic."""
    fast = SampleTiming(rates_hz=(150.0, 400.0), dwell_s=5.0, drop_rates_hz=(), drops_per_min=0.0, jitter_s=5e-4)
    rec = gaps_in_stance(_walk(fast, gait=Gait()))
    assert np.diff(rec.primary.t).max() > 0.2
    assert _rms_per_100m(rec) < 0.01  # measured 0.47 cm
    wide = _rms_per_100m(gaps_in_stance(_walk(WIDE, gait=Gait())))
    regular = [_rms_per_100m(_walk(None, r, Gait())) for r in WIDE.rates_hz]
    # about a third of the walk at each rate: the mean of the regular-rate errors
    assert wide < 1.25 * np.mean(regular), (wide, regular)  # measured 1.41 against 1.39 cm


def test_interval_means_irregular_60_to_400_hz_normal_gait():
    """Issue 15's irregular-timing bound on the simulator's normal gait: error-free
    interval means (what an IMU that integrates internally delivers, ``Δθ / Δt``
    and ``Δv / Δt``) at 60, 150 and 400 Hz in clusters with jitter and two gaps.
    The EKF reads ``sampling == "interval"`` from the stream and integrates each
    mean over its own interval with the coning and sculling terms; at most 1 cm
    per 100 m everywhere on the walk. Treating the stamps as regular, or the
    means as point samples, is far off on the same data."""
    rec = gaps_in_stance(_walk(WIDE, gait=Gait(), sampling="interval"))
    assert rec.primary.sampling == "interval"
    dt = np.diff(rec.primary.t)
    assert dt.max() > 0.2 and (1 / dt).max() > 400 and np.any(np.abs(1 / dt - 60) < 3)
    per_100m = 100 / rec.truth.path_length_m

    def worst(**kw):
        est = ZuptEKF(detector=make_detector("labels", label="truth"), **kw)
        err = horizontal_errors(est.estimate(rec).position, rec.truth.position) * per_100m
        return est, float(np.sqrt(np.mean(err**2))), float(err.max())

    est, rms, largest = worst()
    assert est.integration_ == "increment" and est.gaps_[0] == 2
    assert any("interval means" in n for n in est.notes())
    assert largest < 0.01 and rms < 0.003, (rms, largest)  # measured 0.07 and 0.18 cm per 100 m
    _, _, regular = worst(timing="median")
    assert regular > 50 * largest, regular  # irregular stamps taken as regular
    _, point_rms, _ = worst(integration="quadratic")
    assert point_rms > 0.01, point_rms  # means integrated as point samples (1.9 cm measured)


def test_increment_backends_agree():
    rec = simulate("corridor", ideal=True, seed=1, sampling="interval",
                   timing=SampleTiming(rates_hz=(60.0, 150.0), dwell_s=3.0))
    s = rec.primary.slice(0, 1500)
    zv = rec.truth.zero_velocity["truth"][:1500]
    rec = dataclasses.replace(rec, streams=(dataclasses.replace(s, mag=None),), truth=None)
    est = ZuptEKFRTS(detector=GivenStance.of(zv))
    a = est.estimate(rec)
    assert est.integration_ == "increment"
    b = est.clone().set_params(backend="filterpy").estimate(rec)
    np.testing.assert_allclose(a.position, b.position, atol=1e-8)
    np.testing.assert_allclose(a.position_cov, b.position_cov, atol=1e-12)


def test_trapezoid_is_second_order_where_holding_is_first():
    errs = {}
    for rate in (100.0, 400.0):
        rec = _walk(None, rate)
        for integ in ("trapezoid", "hold"):
            traj = ZuptEKF(detector=make_detector("labels", label="truth"), integration=integ).estimate(rec)
            errs[integ, rate] = horizontal_errors(traj.position, rec.truth.position).max()
    assert errs["trapezoid", 100.0] / errs["trapezoid", 400.0] > 10  # ~16 for second order
    assert errs["hold", 100.0] / errs["hold", 400.0] < 8
    assert errs["trapezoid", 400.0] < errs["hold", 400.0] / 5


def _with_false_stances(zv):
    """``zv`` plus a 4-sample stance flag in the middle of every other swing."""
    d = np.diff(zv.astype(int))
    ends = np.flatnonzero(d == -1) + 1
    starts = np.flatnonzero(d == 1) + 1
    starts = starts[starts > ends[0]]
    false = np.zeros_like(zv)
    for a, b in list(zip(ends, starts))[::2]:
        false[(a + b) // 2:(a + b) // 2 + 4] = True
    return false


def test_gate_rejects_stance_flags_on_a_moving_foot():
    rec = _walk(None, 100.0, Gait())
    zv = rec.truth.zero_velocity["truth"].copy()
    t = rec.primary.t
    false = _with_false_stances(zv)
    flags = zv | false
    errs, rejected = {}, {}
    for gate in (0.0, 16.3):
        est = ZuptEKF(detector=GivenStance.of(flags), zupt_gate=gate)
        traj = est.estimate(rec)
        errs[gate] = horizontal_errors(traj.position, rec.truth.position).max()
        rejected[gate] = traj.extras["zupt_status"] == 2
    assert not rejected[0.0].any()
    assert rejected[16.3][false].mean() > 0.9  # the false stances go
    assert rejected[16.3][zv].mean() < 0.02  # the true ones stay
    assert errs[16.3] < 0.2 * errs[0.0], errs
    assert t[-1] > 60


def test_stances_the_gate_rejected_whole_are_no_steps():
    zv = np.zeros(40, bool)
    zv[0:5] = zv[10:14] = zv[20:30] = True
    status = np.zeros(40, np.int8)
    status[1:5] = 1
    status[10:14] = 2  # rejected whole: a dip of the statistic in a swing
    status[20:23] = 2
    status[23:30] = 1  # partly rejected: kept whole
    out = used_stances(zv, status)
    assert not out[10:14].any() and out[20:30].all() and out[0:5].all() and out.sum() == 15
    # on a walk with false stance flags, the reported stances are the true steps
    rec = _walk(None, 100.0, Gait())
    zv = rec.truth.zero_velocity["truth"]
    flags = zv | _with_false_stances(zv)
    est = ZuptEKF(detector=GivenStance.of(flags), zupt_gate=16.3)
    traj = est.estimate(rec)
    n_true, n_flagged = len(intervals(zv)), len(intervals(flags))
    assert n_flagged > n_true + 20
    assert len(traj.stance_intervals()) == n_true == n_flagged - est.stances_rejected_
    assert any("not reported as stances" in n for n in est.notes())


def test_gate_keeps_part_of_every_long_stance_and_stance_after_long_swing():
    est = ZuptEKF(zupt_gate=16.3, gate_max_rejected=0.1, gate_stance_fraction=0.5, gate_protect=0.1)
    zv = np.zeros(200, bool)
    zv[10:14] = True  # 4 samples: short, may go whole
    zv[50:60] = True  # 10 samples (0.1 s): at most half
    zv[100:180] = True  # 80 samples: at most 0.1 s = 10
    allow = est._gate_allow(zv, 0.01)
    assert allow[10] == 4 and allow[50] == 5 and allow[100] == 10 and allow[0] == 0
    swing = est._keep_after(zv, np.full(200, 0.01))
    # swings of 35 and 39 samples, each spanning (n - 1) intervals of 0.01 s
    assert swing == pytest.approx(1.3 * 0.35, abs=1e-9)  # swings 0.35, 0.39, 0.19 s; 0.09 s is below gate_protect


def test_trust_limit_inflates_the_rotation_noise_of_that_body_axis():
    R = quat_to_matrix(euler_to_quat(0.3, -0.2, 1.1))
    noise = np.array([1e-3, 4e-7, 0.0, 0.0])
    gscale = np.array([1.0, 2500.0, 1.0])
    _, Q = transition(R, np.array([0.0, 0.0, -9.8]), 0.005, noise)
    shape_noise(Q, R, 0.005, noise, gscale, 0.01, 0.02)
    tilt = np.diag([0.02, 0.02, 0.0])  # a gap's attitude term widens tilt, not heading
    expect = noise[1] * 0.005 * R @ np.diag(gscale) @ R.T + tilt
    np.testing.assert_allclose(Q[6:9, 6:9], expect, rtol=1e-12)
    np.testing.assert_allclose(Q[3:6, 3:6], (noise[0] * 0.005 + 0.01) * np.eye(3), rtol=1e-12)
    _, Qr = ref_transition(R, np.array([0.0, 0.0, -9.8]), 0.005, noise, gscale, 0.01, 0.02)
    np.testing.assert_allclose(Q, Qr, rtol=1e-12, atol=1e-18)
    # body-frame check: the inflated direction is the body y axis
    Qb = R.T @ (Q[6:9, 6:9] - tilt) @ R
    assert Qb[1, 1] == pytest.approx(2500 * Qb[0, 0])


def test_defaults_backends_agree_with_gate_limit_and_gap():
    rec = gaps_in_stance(_walk(SampleTiming(), 100.0, Gait()))
    s = rec.primary
    n = min(s.n_samples, 3000)
    s = dataclasses.replace(s, t=s.t[:n], gyro=s.gyro[:n], accel=s.accel[:n], mag=None)
    zv = rec.truth.zero_velocity["truth"][:n]
    flags = zv | _with_false_stances(zv)
    rec = dataclasses.replace(rec, streams=(s,), truth=None)
    for cls in (ZuptEKF, ZuptEKFRTS):
        est = cls(detector=GivenStance.of(flags), zupt_gate=16.3, gyro_trust_limit=2.0)
        a = est.estimate(rec)
        assert (a.extras["zupt_status"] == 2).any() and est.beyond_limit_ > 0
        b = est.clone().set_params(backend="filterpy").estimate(rec)
        np.testing.assert_allclose(a.position, b.position, atol=1e-8)
        np.testing.assert_allclose(a.position_cov, b.position_cov, atol=1e-12)
        np.testing.assert_array_equal(a.extras["zupt_status"], b.extras["zupt_status"])



def test_stance_pipeline_as_nested_algorithm():
    from footnav.detectors.stance_pipeline import StancePipeline, StanceRejection

    rec = _walk(None, 100.0, Gait())
    s = rec.primary
    rec = dataclasses.replace(rec, streams=(dataclasses.replace(s, t=s.t[:4000], gyro=s.gyro[:4000],
                                                                 accel=s.accel[:4000], mag=None),), truth=None)
    shoe = make_detector("shoe", threshold=3e8)
    own = ZuptEKF(detector=shoe, gyro_trust_limit=3.0, gyro_limit_scale=20.0).estimate(rec)
    pipe = StancePipeline(detector=shoe, gap_fill=0.0, rejection=None, trust_limit=3.0, trust_scale=20.0)
    est = ZuptEKF(stance=pipe)
    shared = est.estimate(rec)
    np.testing.assert_array_equal(own.position, shared.position)  # same flags, same inflation, same gate
    assert est.beyond_limit_ > 0
    # the pipeline's rejection rule as the gate: sigma² on νᵀ S⁻¹ ν
    est = ZuptEKF(stance=dataclasses.replace(pipe, rejection=StanceRejection(sigma=4.0)), zupt_gate="pipeline")
    est.estimate(rec)
    assert est.gate_ == 16.0
    assert ZuptEKF(stance=True).stance.gap_fill > 0  # true: the pipeline's defaults


@pytest.mark.parametrize("cls", [ZuptEKF, ZuptEKFRTS])
def test_a_very_long_gap_is_joined_not_integrated(cls):
    """A 1e6 s hole in the stamps: the filter must not integrate across it (that
    would put the foot 1e11 m away) nor break down; it joins the two ends and says so."""
    rec = _walk(None)
    s = rec.primary
    t = s.t.copy()
    half = len(t) // 2
    t[half:] += 1e6
    rec = dataclasses.replace(rec, streams=(dataclasses.replace(s, t=t),), truth=None)
    est = cls()
    traj = est.estimate(rec)
    assert np.isfinite(traj.position).all()
    # the walk is 405 m around the track: the solution stays on the walk's scale
    assert np.abs(traj.position).max() < 500.0
    notes = " ".join(est.notes())
    assert "joins each gap's two ends" in notes and "1000000" in notes


def test_the_filter_bridges_a_gap_as_the_graph_does():
    """The gap rules of footnav.preprocessing.gaps, shared with the graph: a gap
    whose two ends tell the motion is integrated with their mean (trapezoid, under
    any integration rule); a joined one, or one whose ends' mean rate would turn the
    foot past a quarter turn, keeps the attitude and velocity (the neutral step)."""
    from footnav.data.simulate.gaps import drop_samples
    from footnav.preprocessing.gaps import MAX_GAP_TURN

    rec = _walk(None)
    zv = rec.truth.zero_velocity["truth"]
    iv = intervals(zv)
    s = rec.primary
    swings = [(int(b), int(c)) for (_, b), (c, _) in zip(iv[:-1], iv[1:])]
    (a1, b1), (a2, b2) = swings[3], swings[6]
    short = (a1 + b1) // 2  # 0.1 s lost: its ends tell the motion unless they turn the foot far
    joined = (a2 + b2) // 2
    rec = drop_samples(drop_samples(rec, joined, joined + 1, 1e6), short, short + 10, 0.0)
    est = ZuptEKFRTS(integration="hold", detector=LabelDetector(label="truth"))
    inp = est._inputs(rec)
    k_short, k_joined = short, joined - 10  # the samples after each gap, in the cut recording
    turn = np.linalg.norm(0.5 * (s.gyro[short - 1] + s.gyro[short + 10])) * inp["dt"][k_short]
    assert inp["bridge"][k_short] == (2 if turn > MAX_GAP_TURN else 1)
    assert inp["bridge"][k_joined] == 2 and inp["dt"][k_joined] == pytest.approx(1.0)
    assert np.count_nonzero(inp["bridge"]) == 2
    traj = ZuptEKF(integration="hold", detector=LabelDetector(label="truth")).estimate(rec)
    # the neutral step, mid-swing (no update there): attitude and velocity kept
    assert not inp["zv"][k_joined]
    assert np.array_equal(traj.attitude[k_joined], traj.attitude[k_joined - 1])
    assert np.array_equal(traj.velocity[k_joined], traj.velocity[k_joined - 1])
    assert np.isfinite(traj.position).all() and np.abs(traj.position).max() < 500.0
