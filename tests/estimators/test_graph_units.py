"""Per-unit models of the graph smoother: stance turn-on bias estimates and noise scales."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.errors import ConfigError
from footnav.estimators.graph import GraphSmoother
from footnav.estimators.graph.bias_init import stance_bias
from footnav.estimators.graph.problem import imu_noise, resolve_sensor_model
from footnav.estimators.graph.unit_noise import noise_scales, unit_models
from footnav.rotations import euler_to_quat
from tests.conftest import require_dataset
from tests.estimators.graph_synthetic import array_recording
from footnav.detectors.labels import LabelDetector
from footnav.detectors.stance_pipeline import StancePipeline

G = 9.80665


def _stance_data(rng, bias_g, bias_a, n_stances=40, stance_n=100, swing_n=120, noise_g=2e-3, noise_a=0.02,
                 stance_offsets=None):
    """A unit tilted by a fixed attitude standing still in stances (known biases),
    moving fast in between (large rates, never flagged as stance)."""
    R = np.array([[0.9950, 0.0, 0.0998], [0.0, 1.0, 0.0], [-0.0998, 0.0, 0.9950]])  # 0.1 rad pitch
    f_still = R.T @ np.array([0.0, 0.0, -G])
    gyro, accel, stance = [], [], []
    for k in range(n_stances):
        off = np.zeros(3) if stance_offsets is None else stance_offsets[k]
        gyro.append(bias_g + off + rng.normal(0, noise_g, (stance_n, 3)))
        accel.append(f_still + bias_a + rng.normal(0, noise_a, (stance_n, 3)))
        stance.append(np.ones(stance_n, bool))
        gyro.append(rng.normal(0, 3.0, (swing_n, 3)))
        accel.append(rng.normal(0, 20.0, (swing_n, 3)))
        stance.append(np.zeros(swing_n, bool))
    return np.concatenate(gyro), np.concatenate(accel), np.concatenate(stance), R


def test_stance_bias_recovers_gyro_bias_and_along_gravity_accel_bias():
    rng = np.random.default_rng(3)
    bg = np.array([0.012, -0.007, 0.004])  # ~0.7 °/s: a YEI-class turn-on bias
    ba = np.array([0.10, -0.05, 0.15])
    gyro, accel, stance, R = _stance_data(rng, bg, ba)
    est = stance_bias(gyro, accel, stance, G, gyro_sigma=0.0087, accel_sigma=0.17)
    assert est.n_stances == 40
    sig = np.sqrt(np.diag(est.covariance))
    # gyro: 40 stances × ~80 samples of σ 2e-3: the estimate is within 1e-4 and its σ honest
    assert np.all(np.abs(est.bias[3:] - bg) < 1e-4)
    assert np.all(np.abs(est.bias[3:] - bg) < 3 * sig[3:])
    assert np.all(sig[3:] < 0.0087 / 10)
    # accel: only the component along gravity is seen, the rest is left to the graph
    up = R.T @ np.array([0.0, 0.0, -1.0])  # sensor-frame direction of the measured specific force
    assert np.isclose(est.bias[:3] @ up, ba @ up, atol=3e-3)
    f_dir = accel[stance].mean(axis=0)
    assert np.allclose(np.cross(est.bias[:3], f_dir / np.linalg.norm(f_dir)), 0.0, atol=1e-4)
    var_along = up @ est.covariance[:3, :3] @ up
    across = np.cross(up, [0.0, 1.0, 0.0])
    across /= np.linalg.norm(across)
    assert var_along < 0.01**2
    assert np.isclose(across @ est.covariance[:3, :3] @ across, 0.17**2, rtol=0.02)


def test_stance_bias_falls_back_to_the_prior_when_stances_disagree():
    # foot motion left in the stances: each stance's mean rate differs by ~0.05 rad/s
    rng = np.random.default_rng(4)
    offsets = rng.normal(0, 0.05, (40, 3))
    gyro, accel, stance, _ = _stance_data(rng, np.array([0.01, 0.0, 0.0]), np.zeros(3), stance_offsets=offsets)
    est = stance_bias(gyro, accel, stance, G, gyro_sigma=4e-4, accel_sigma=3e-3)
    assert np.all(est.bias[3:] == 0.0)
    assert np.allclose(np.sqrt(np.diag(est.covariance))[3:], 4e-4)


def test_stance_bias_without_stances_is_the_prior():
    rng = np.random.default_rng(5)
    gyro = rng.normal(0, 1.0, (500, 3))
    accel = rng.normal(0, 1.0, (500, 3))
    est = stance_bias(gyro, accel, np.zeros(500, bool), G, 0.01, 0.1)
    assert np.all(est.bias == 0) and np.allclose(np.diag(est.covariance), [0.01] * 3 + [1e-4] * 3)


def _array(noise_factors, seed=1, n_steps=12):
    mount = [euler_to_quat(0.0, 0.0, 0.0), euler_to_quat(np.pi, 0.0, 0.0), euler_to_quat(0.0, 0.0, np.pi / 2),
             euler_to_quat(0.3, -0.2, -2.0)]
    gb = np.array([[0.010, -0.006, 0.008], [-0.007, 0.009, -0.006], [0.006, 0.004, 0.009], [-0.009, -0.008, -0.005]])
    ab = np.array([[0.05, -0.04, 0.03], [-0.03, 0.06, -0.05], [0.04, 0.03, 0.06], [-0.06, -0.05, -0.03]])
    recs = []
    for i, k in enumerate(noise_factors):
        rec, truth = array_recording([mount[i]], [gb[i]], [ab[i]], seed=seed + i, n_steps=n_steps, gyro_noise=2e-3 * k,
                                     accel_noise=0.02 * k)
        recs.append(rec)
    import dataclasses

    streams = [dataclasses.replace(r.primary, name=f"imu{i}") for i, r in enumerate(recs)]
    return recs[0].with_streams(streams), truth, gb


def test_noise_scales_single_out_the_noisy_unit_wherever_it_is():
    from footnav.estimators.graph.unit_noise import DROPPED_SCALE

    rec, _, _ = _array([1, 1, 2, 1])
    stance = rec.truth.zero_velocity["truth"]
    s = noise_scales(rec.streams, stance)
    assert np.allclose(s[[0, 1, 3]], 1.0)
    # 2× noisier: densities × 2² (1.6² … 2.5² allows for the estimate's scatter)
    assert np.all((s[2] > 1.6**2) & (s[2] < 2.5**2)), s
    # the noisy unit as the primary: same verdict
    s2 = noise_scales([rec.streams[2], *rec.streams[:2]], stance)
    assert np.all(s2[0] > 1.6**2) and np.allclose(s2[1:], 1.0)
    # 5× noisier: in effect dropped
    rec5, _, _ = _array([1, 1, 5, 1])
    s5 = noise_scales(rec5.streams, rec5.truth.zero_velocity["truth"])
    assert np.all(s5[2] == DROPPED_SCALE) and np.allclose(s5[[0, 1, 3]], 1.0)
    # a lone unit keeps the shared densities
    assert np.all(noise_scales(rec.streams[2:3], stance) == 1.0)


def test_unit_models_scale_densities_and_centre_priors():
    rec, _, gb = _array([1, 2])
    stance = rec.truth.zero_velocity["truth"]
    est = GraphSmoother(sensor="yei-3space")
    base = imu_noise(est, resolve_sensor_model(est.sensor, rec))
    units = unit_models(rec.streams, stance, G, base)
    assert units[0].noise.gyro_density == base.gyro_density and units[0].noise.accel_bias_rw == base.accel_bias_rw
    kg, ka = units[1].scale
    assert kg > 2.5 and np.isclose(units[1].noise.gyro_density, base.gyro_density * kg)
    assert np.isclose(units[1].noise.gyro_bias_rw, base.gyro_bias_rw * kg)
    # accelerometer densities × the effective number of units (the noisy one hardly counts)
    m_eff = 1.0 + 1.0 / ka**2
    assert np.isclose(units[0].noise.accel_density, base.accel_density * m_eff)
    assert np.isclose(units[1].noise.accel_density, base.accel_density * ka * m_eff)
    # three equal units: accelerometer densities × 3, gyro unchanged
    rec3, _, _ = _array([1, 1, 1])
    equal = unit_models(rec3.streams, rec3.truth.zero_velocity["truth"], G, base)
    for u in equal:
        assert u.scale == (1.0, 1.0)
        assert np.isclose(u.noise.accel_density, 3 * base.accel_density) and u.noise.gyro_density == base.gyro_density
    for u, b in zip(units, gb):
        assert np.all(np.abs(u.bias[3:] - b) < 1e-3)
    off = unit_models(rec.streams, stance, G, base, per_unit_noise=False, bias_init="none")
    assert off[1].noise == base and np.all(off[1].bias == 0)


def _err(traj, rec):
    e = traj.position - (rec.truth.position - rec.truth.position[0])
    return float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))))


def test_graph_copes_with_turn_on_biases_through_the_stance_estimate():
    # YEI-class gyro turn-on biases (~0.5 °/s) against the default prior (σ 0.05 °/s)
    rec, _, _ = _array([1, 1], n_steps=16)

    def run(**kw):
        est = GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), sensor="yei-3space", gravity=G, backend="standard",
                            compute_covariance=False, **kw)
        return _err(est.estimate(rec), rec)

    with_init = run()
    without = run(bias_init="none")
    assert with_init < 0.5 * without, (with_init, without)
    assert with_init < 0.3


def test_bad_bias_init_is_a_config_error():
    with pytest.raises(ConfigError, match="bias_init"):
        GraphSmoother(bias_init="zero")


def test_real_stances_with_foot_motion_leave_single_unit_results_unchanged():
    # pyshoe-vicon stances carry foot roll (stance means differ by ~0.05 rad/s):
    # the stance estimate falls back to the sensor prior and the output is as before
    from footnav.data import load_recording

    root = require_dataset("pyshoe-vicon")
    rec = load_recording(root / "2017-11-22-11-22-03.mat")
    a = GraphSmoother(compute_covariance=False).estimate(rec)
    b = GraphSmoother(compute_covariance=False, bias_init="none", per_unit_noise=False).estimate(rec)
    assert np.array_equal(a.position, b.position)


def test_a_far_noisier_unit_does_not_move_the_array_solution():
    # the third unit is 5× noisier: in effect dropped, so the 3-unit walk is the 2-unit walk
    rec, _, _ = _array([1, 1, 5], n_steps=8)

    def run(r, **kw):
        return GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), sensor="yei-3space", gravity=G, compute_covariance=False,
                             array_mode="units", array_calibration=False, **kw).estimate(r)  # the noise model alone

    two = run(rec.with_streams(rec.streams[:2]))
    three = run(rec)
    assert np.max(np.abs(three.position - two.position)) < 1e-3
    # with one shared noise model it does move the solution
    flat = run(rec, per_unit_noise=False)
    assert np.max(np.abs(flat.position - run(rec.with_streams(rec.streams[:2]), per_unit_noise=False).position)) > 1e-3


def test_fused_array_gives_a_far_noisier_unit_almost_no_weight():
    rec, _, _ = _array([1, 1, 5], n_steps=8)
    traj = GraphSmoother(stance=StancePipeline(detector=LabelDetector(label="truth")), sensor="yei-3space", gravity=G,
                         compute_covariance=False).estimate(rec)
    w = np.array([float(traj.extras[f"unit_weight/{s.name}"][0]) for s in rec.streams])
    assert w[2] < 0.05 and w[0] == pytest.approx(w[1], rel=0.3)
    assert traj.extras[f"noise_scale/{rec.streams[2].name}"][0] > 3.0


def test_array_bias_prior_is_floored_at_the_members_spread():
    """Known answer: relative offsets d_i with a known pooled σ floor the turn-on
    priors, for one member (units) and for the weighted mean (fused, σ·√Σw²); a
    prior already looser, or no calibration, is left as it is."""
    import dataclasses

    from footnav.estimators.graph.unit_noise import ArrayCalibration, member_bias_spread, spread_floored_noise

    rng = np.random.default_rng(3)
    d_g = rng.normal(0, 0.01, (3, 3))
    d_a = rng.normal(0, 0.1, (3, 3))
    cal = ArrayCalibration(np.repeat(np.eye(3)[None], 3, 0), np.repeat(np.eye(3)[None], 3, 0), np.ones((3, 2)),
                           gyro_offset=d_g, accel_offset=d_a)
    want_g = np.sqrt(np.sum((d_g - d_g.mean(0)) ** 2) / 6)
    want_a = np.sqrt(np.sum((d_a - d_a.mean(0)) ** 2) / 6)
    assert member_bias_spread(cal) == pytest.approx((want_g, want_a))
    # a common offset (the array's mean bias) is not seen: the spread is unchanged
    shifted = dataclasses.replace(cal, gyro_offset=d_g + 5.0, accel_offset=d_a - 3.0)
    assert member_bias_spread(shifted) == pytest.approx((want_g, want_a))
    noise = imu_noise(GraphSmoother(), resolve_sensor_model("3dm-gx3-25", None))
    assert noise.gyro_bias_sigma < 0.1 * want_g
    units = spread_floored_noise(noise, cal)
    assert (units.gyro_bias_sigma, units.accel_bias_sigma) == pytest.approx((want_g, want_a))
    w = np.array([[0.5, 0.2], [0.3, 0.3], [0.2, 0.5]])
    fused = spread_floored_noise(noise, cal, w)
    assert fused.gyro_bias_sigma == pytest.approx(want_g * np.sqrt(0.38))
    assert fused.accel_bias_sigma == pytest.approx(want_a * np.sqrt(0.38))
    assert fused.gyro_density == noise.gyro_density and fused.gyro_bias_rw == noise.gyro_bias_rw
    loose = dataclasses.replace(noise, gyro_bias_sigma=1.0, accel_bias_sigma=10.0)
    assert spread_floored_noise(loose, cal) == loose
    assert spread_floored_noise(noise, None) == noise


def test_accel_noise_scales_with_the_rate_only_when_asked():
    """(ref / rate)^1.5: a held point sample's discretisation error; off by default."""
    from footnav.errors import ConfigError

    model = resolve_sensor_model("3dm-gx3-25", None)
    fixed = imu_noise(GraphSmoother(), model, 100.0)
    scaled = imu_noise(GraphSmoother(accel_noise_rate_hz=200.0), model, 100.0)
    assert fixed.accel_density == pytest.approx(max(GraphSmoother().accel_noise, model.accel_vrw))
    assert scaled.accel_density == pytest.approx(GraphSmoother().accel_noise * 2.0**1.5)
    assert scaled.gyro_density == fixed.gyro_density
    with pytest.raises(ConfigError, match="accel_noise_rate_hz"):
        GraphSmoother(accel_noise_rate_hz=0.0)
