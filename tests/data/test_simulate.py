"""The simulator: reproducibility, kinematic consistency, gait realism, geometry,
timing, sensor error models and native round-trip."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.data.native import read_recording, write_recording
from footnav.data.simulate import Gait, SampleTiming, UnitErrors, simulate
from footnav.data.simulate.gait import FootMotion, bump, ideal_imu, interval_imu
from footnav.data.simulate.scenarios import corridor, stairs, track
from footnav.errors import ConfigError, DataError
from footnav.rotations import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix
from footnav.sensors import DEG, G0


@pytest.fixture(scope="module")
def lap4():
    return simulate("track", 4, degraded=1, seed=11)


def _strapdown(t, gyro, accel, q0, p0):
    """Independent trapezoidal strapdown integrator (per-sample loop, test only)."""
    q, v, p = q0.copy(), np.zeros(3), p0.copy()
    g = np.array([0.0, 0.0, G0])
    out = np.empty((len(t), 3))
    out[0] = p
    R = quat_to_matrix(q)
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        qn = quat_normalize(quat_multiply(q, quat_from_rotvec(0.5 * (gyro[i - 1] + gyro[i]) * dt)))
        Rn = quat_to_matrix(qn)
        vn = v + 0.5 * (R @ accel[i - 1] + Rn @ accel[i] + 2 * g) * dt
        p = p + 0.5 * (v + vn) * dt
        q, v, R = qn, vn, Rn
        out[i] = p
    return out


@pytest.mark.parametrize("path", [track(), stairs()], ids=["track", "stairs"])
def test_ideal_measurements_integrate_back_to_the_truth_path(path):
    motion = FootMotion(path, Gait())
    t = np.arange(9.0, 15.0, 1e-3)  # five strides from standing
    d = ideal_imu(motion, t, lever_arm=(0.05, -0.02, -0.03))
    est = _strapdown(t, d["gyro"], d["accel"], d["quat"][0], d["position"][0])
    travelled = np.linalg.norm(d["position"][-1] - d["position"][0])
    assert travelled > 4.0
    assert np.max(np.linalg.norm(est - d["position"], axis=1)) < 0.01


def test_ideal_simulation_at_rest_reads_gravity_and_earth_field():
    rec = simulate("static", 1, seed=0, ideal=True, timing=None, duration_s=5.0)
    s = rec.primary
    R = quat_to_matrix(np.array(rec.metadata["units"][0]["mounting_true"]))  # sensor → body
    np.testing.assert_allclose(s.accel @ R.T, np.tile([0, 0, -G0], (s.n_samples, 1)), atol=1e-6)
    np.testing.assert_allclose(s.gyro, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.mag[0] @ R.T, [0.23, 0.05, 0.42], atol=1e-9)


def test_same_seed_same_recording_other_seed_differs():
    a = simulate("corridor", 2, seed=5)
    b = simulate("corridor", 2, seed=5)
    c = simulate("corridor", 2, seed=6)
    for sa, sb in zip(a.streams, b.streams):
        np.testing.assert_array_equal(sa.gyro, sb.gyro)
        np.testing.assert_array_equal(sa.t, sb.t)
    assert a.metadata == b.metadata
    assert not np.array_equal(a.streams[1].t[:100], c.streams[1].t[:100])


def test_gait_realism(lap4):
    s, truth = lap4.primary, lap4.truth
    pitch_rate = np.abs(s.gyro[:, 1]) / DEG
    assert 300 < pitch_rate.max() < 900  # several hundred °/s
    motion = FootMotion(track(), Gait())
    tt = np.arange(20.0, 40.0, 1e-3)
    _, eul = motion.pose(tt)
    assert eul[:, 1].min() / DEG < -30 and eul[:, 1].max() / DEG > 15  # tens of degrees of swing pitch
    walking = (s.t > 12) & (s.t < s.t[-1] - 7)
    still = truth.zero_velocity["truth"][walking].mean()
    assert 0.30 < still < 0.45  # foot flat inside a ~60 % ground-contact stance
    assert Gait().stance_fraction == pytest.approx(0.60)
    n = lap4.metadata["n_strides"]
    assert n == 266  # the thesis's ~266 right-foot steps
    assert len(truth.step_events) == n + 1
    # heel strike: a vertical specific-force transient of more than 1 g above gravity
    assert np.max(np.abs(s.accel[walking, 2])) > 2.0 * G0


def test_track_geometry(lap4):
    truth = lap4.truth
    assert truth.closed_loop and truth.path_length_m == pytest.approx(404.6)
    p = truth.position
    np.testing.assert_allclose(p[-1], p[0], atol=1e-6)
    extent = p.max(0) - p.min(0)
    assert extent[0] == pytest.approx(100.0 + 2 * 204.6 / (2 * np.pi), abs=0.2)
    assert extent[1] == pytest.approx(204.6 / np.pi, abs=0.2)
    # counter-clockwise (left turns): the lap goes north first, then west (negative y)
    assert p[:, 1].min() < -60 and p[:, 1].max() < 0.1
    assert track().length == pytest.approx(404.6)


def test_stairs_climb_and_descend():
    rec = simulate("stairs", 1, seed=2, timing=None)
    z = rec.truth.position[:, 2]
    z_stance = z[rec.truth.zero_velocity["truth"]]
    assert z_stance.min() - z[0] == pytest.approx(-12 * 0.17, abs=1e-4)
    assert z[-1] == pytest.approx(z[0], abs=1e-6)
    assert corridor().closed and corridor().length == pytest.approx(79.03, abs=0.01)


def test_timing_clusters_drops_and_clocks(lap4):
    for s in lap4.streams:
        assert np.all(np.diff(s.t) > 0)
    rates = 10.0 / (lap4.primary.t[10:] - lap4.primary.t[:-10])  # over 10 samples: jitter averages out
    near = lambda f: np.mean(np.abs(rates - f) < 1.0)  # noqa: E731
    assert near(61.5) + near(63.3) > 0.85
    long = SampleTiming(drops_per_min=3.0).timestamps(0.0, 600.0, np.random.default_rng(1))
    r = 1.0 / np.diff(long)
    assert np.any(np.abs(r - 45.0) < 1.0) and np.any(np.abs(r - 25.0) < 1.0)
    units = lap4.metadata["units"]
    assert units[0]["clock_offset_s"] == 0.0 and units[0]["clock_drift_ppm"] == 0.0
    for u in units[1:]:
        assert abs(u["clock_offset_s"]) <= 2.0 and abs(u["clock_drift_ppm"]) <= 200.0
        assert u["clock_offset_s"] != 0.0
    # the recorded clock really is (1 + d) t + o: unit k's first sample after the
    # start delay maps back onto the truth timeline
    u = units[2]
    t_true0 = (lap4.streams[2].t[0] - u["clock_offset_s"]) / (1 + u["clock_drift_ppm"] * 1e-6)
    assert t_true0 == pytest.approx(u["start_delay_s"], abs=1e-3)


def test_turn_on_bias_is_what_the_static_start_shows(lap4):
    for s, u in zip(lap4.streams, lap4.metadata["units"]):
        rest = s.t - s.t[0] < 8.0
        mean_gyro = s.gyro[rest].mean(axis=0)
        np.testing.assert_allclose(mean_gyro, u["gyro"]["turn_on_bias"], atol=0.02 * DEG * (5 if u["degraded"] else 1) + 0.002)


def test_degraded_unit_is_noisier(lap4):
    sig = []
    for s in lap4.streams:
        rest = s.t - s.t[0] < 8.0
        sig.append(np.std(s.accel[rest] - s.accel[rest].mean(0)))
    assert lap4.metadata["units"][3]["degraded"] and not lap4.metadata["units"][0]["degraded"]
    assert sig[3] > 3.0 * max(sig[:3])


def test_saturation_and_quantisation():
    low_range = UnitErrors(gyro_range=250 * DEG)
    rec = simulate("track", 1, seed=0, errors=low_range, timing=None)
    g = rec.primary.gyro
    assert np.max(np.abs(g)) == pytest.approx(250 * DEG, rel=1e-3)
    lsb = UnitErrors().gyro_lsb
    q = rec.primary.gyro / lsb
    np.testing.assert_allclose(q, np.round(q), atol=1e-6)
    assert np.mean(np.abs(g[:, 1]) >= 249.9 * DEG) > 0.005


def test_lever_arms_and_mountings_are_recorded(lap4):
    units = lap4.metadata["units"]
    arms = np.array([u["lever_arm"] for u in units])
    assert len({tuple(a) for a in arms}) == 4
    for s, u in zip(lap4.streams, units):
        np.testing.assert_allclose(s.lever_arm, u["lever_arm"])
        ang = 2 * np.arccos(min(1.0, abs(np.dot(s.mounting, u["mounting_true"]))))
        assert 0 < ang < 6 * DEG  # true mounting is the nominal one plus a small error


def test_native_round_trip(tmp_path):
    rec = simulate("corridor", 2, seed=3)
    path = write_recording(rec, tmp_path / "sim.h5")
    back = read_recording(path)
    assert back.metadata["units"][1]["clock_offset_s"] == rec.metadata["units"][1]["clock_offset_s"]
    np.testing.assert_array_equal(back.streams[1].accel, rec.streams[1].accel)
    np.testing.assert_array_equal(back.truth.zero_velocity["truth"], rec.truth.zero_velocity["truth"])
    assert back.streams[0].sampling == "point"
    iv = simulate("static", 1, seed=3, duration_s=2.0, sampling="interval")
    path = write_recording(iv, tmp_path / "iv.h5")
    assert read_recording(path).primary.sampling == "interval"
    import h5py

    with h5py.File(path, "r+") as f:
        f["streams/imu0"].attrs["sampling"] = "averaged"
    with pytest.raises(DataError, match="iv.h5.*unknown sampling 'averaged'"):
        read_recording(path)


def test_interval_sampling_gives_each_samples_mean_over_its_own_interval():
    """Cross-check of :func:`interval_imu` (Gauss-Legendre on 2 ms pieces) against
    a plain trapezoid of the point samples on a 0.05 ms grid, over irregular
    60-400 Hz intervals through toe-off, swing and the heel-strike ringing."""
    motion = FootMotion(track(), Gait())
    edges = 11.0 + np.cumsum(np.random.default_rng(2).uniform(1 / 400, 1 / 60, 120))  # about 1.3 s: a stride
    got = interval_imu(motion, edges[1:], edges[:-1])
    for k in range(0, 119, 5):
        tt = np.linspace(edges[k], edges[k + 1], 401)
        d = ideal_imu(motion, tt)
        for key in ("gyro", "accel"):
            ref = np.trapezoid(d[key], tt, axis=0) / (tt[-1] - tt[0])
            # the 2 ms pieces' error, largest where the attitude bumps start (a jump of
            # angular jerk): at most 1.5e-4 rad/s and 4e-5 m/s² measured here
            np.testing.assert_allclose(got[key][k], ref, atol=3e-4)
    # the foot moves fast here: the means are not the point samples at the stamps
    point = ideal_imu(motion, edges[1:])
    assert np.abs(got["accel"] - point["accel"]).max() > 5.0


def test_simulated_interval_means_and_default_point_samples():
    pt = simulate("corridor", 1, seed=4, ideal=True, timing=None, rate_hz=60.0)
    iv = simulate("corridor", 1, seed=4, ideal=True, timing=None, rate_hz=60.0, sampling="interval")
    assert pt.primary.sampling == "point" and iv.primary.sampling == "interval"
    assert iv.metadata["sampling"] == "interval"
    np.testing.assert_array_equal(pt.primary.t, iv.primary.t)
    np.testing.assert_array_equal(pt.truth.position, iv.truth.position)
    np.testing.assert_array_equal(pt.primary.mag, iv.primary.mag)
    # the stream holds interval_imu's means of the same walk (the walk is the
    # generator's first draw), in the sensor frame
    s = iv.primary
    unit = iv.metadata["units"][0]
    motion = FootMotion(corridor(), Gait(), np.random.default_rng(4))
    k = np.arange(1, s.n_samples, 97)
    ref = interval_imu(motion, s.t[k], s.t[k - 1], unit["lever_arm"])
    R = quat_to_matrix(np.array(unit["mounting_true"]))  # sensor → body
    np.testing.assert_allclose(s.gyro[k] @ R.T, ref["gyro"], atol=1e-12)
    np.testing.assert_allclose(s.accel[k] @ R.T, ref["accel"], atol=1e-10)
    with pytest.raises(ConfigError, match="sampling"):
        simulate("corridor", 1, sampling="average")


def test_bump_is_c1_at_an_asymmetric_centre_and_c2_at_its_ends():
    """What :func:`bump`'s docstring says: the second derivative jumps at the centre
    from -6/left² to -6/right², and the bump meets zero with zero slope and curvature."""
    e = 1e-4
    f = lambda x: bump(np.asarray(x, float), 0.5, 0.2, 0.4)
    d2 = lambda x0: (f([x0 + e]) - 2 * f([x0]) + f([x0 - e]))[0] / e**2
    d1 = lambda x0: (f([x0 + e]) - f([x0 - e]))[0] / (2 * e)
    assert d2(0.5 - 2 * e) == pytest.approx(-6 / 0.2**2, rel=1e-3)
    assert d2(0.5 + 2 * e) == pytest.approx(-6 / 0.4**2, rel=1e-3)
    for step in (1e-4, 1e-6):  # both one-sided slopes vanish at the centre: C¹ there
        assert abs(f([0.5])[0] - f([0.5 - step])[0]) / step < 100 * step
        assert abs(f([0.5 + step])[0] - f([0.5])[0]) / step < 100 * step
    for end in (0.3, 0.9):
        assert abs(d1(end)) < 1e-4 and abs(d2(end)) < 0.5  # against -37.5 and -150 inside


def test_synchronous_array_shares_sample_instants():
    rec = simulate("corridor", 3, seed=1, synchronous=True)
    for s in rec.streams[1:]:
        np.testing.assert_array_equal(s.t, rec.primary.t)


def test_bad_settings_raise_config_errors():
    with pytest.raises(ConfigError, match="scenario"):
        simulate("moon", 1)
    with pytest.raises(ConfigError, match="degraded"):
        simulate("track", 2, degraded=3)
    with pytest.raises(ConfigError, match="2x1"):
        simulate("track", 3, bracket="2x1")
    with pytest.raises(ConfigError, match="swing"):
        dataclasses.replace(Gait(), flat_fraction=0.8)


def test_allan_deviation_recovers_configured_arw_and_bias_instability():
    """footnav's own Allan-deviation tool on an 8-hour static recording (10 Hz keeps it
    small: σ(τ ≥ 1 s) of white noise does not depend on the rate) returns the
    configured ARW/VRW and bias instability within 10 % on every axis."""
    from footnav.eval.allan import allan_deviation, fit_noise_terms
    from footnav.sensors import sensor_model

    fs = 10.0
    rec = simulate("static", 1, seed=0, timing=None, rate_hz=fs, duration_s=8 * 3600.0,
                   errors=UnitErrors(quantize=False))
    model = sensor_model("yei-3space")
    s = rec.primary
    for x, white, bias in ((s.gyro, model.gyro_arw, model.gyro_bias_instability),
                           (s.accel, model.accel_vrw, model.accel_bias_instability)):
        taus, adev = allan_deviation(x, fs)
        for axis in range(3):
            terms = fit_noise_terms(taus, adev[:, axis], n_samples=len(x), fs=fs)
            assert terms.white == pytest.approx(white, rel=0.10)
            assert terms.bias_instability == pytest.approx(bias, rel=0.10)


def test_quantisation_adds_its_white_noise():
    """With the LSB rounding on, the white-noise term grows to √(N² + lsb²/(12 fs))."""
    from footnav.eval.allan import allan_deviation, fit_noise_terms
    from footnav.sensors import sensor_model

    fs = 63.0
    rec = simulate("static", 1, seed=1, timing=None, rate_hz=fs, duration_s=1800.0)
    model, lsb = sensor_model("yei-3space"), UnitErrors().accel_lsb
    taus, adev = allan_deviation(rec.primary.accel[:, 0], fs)
    terms = fit_noise_terms(taus, adev, n_samples=rec.primary.n_samples, fs=fs, tau_range=(0.05, 20.0))
    expected = np.sqrt(model.accel_vrw**2 + lsb**2 / (12 * fs))
    assert terms.white == pytest.approx(expected, rel=0.05)
    assert terms.white > 1.03 * model.accel_vrw


def test_magnetometer_hard_soft_iron_and_indoor_disturbances():
    outdoor = simulate("track", 1, seed=4, ideal=True, timing=None)
    indoor = simulate("corridor", 1, seed=4, ideal=True, timing=None)
    norm = lambda r: np.linalg.norm(r.primary.mag, axis=1)  # noqa: E731
    assert np.ptp(norm(outdoor)) < 1e-9  # clean outdoor field: constant norm
    assert np.ptp(norm(indoor)) > 0.05  # dipoles beside the corridor disturb it
    real = simulate("track", 1, seed=4, timing=None)
    u = real.metadata["units"][0]["mag"]
    assert np.linalg.norm(u["hard_iron"]) > 0 and np.array(u["soft_iron"]).shape == (3, 3)
    # at rest the reading is soft-iron × field + hard-iron (+ noise, LSB rounding)
    still = real.truth.zero_velocity["truth"]
    R = quat_to_matrix(np.array(real.metadata["units"][0]["mounting_true"]))
    expected = (R.T @ np.array([0.23, 0.05, 0.42])) @ np.array(u["soft_iron"]).T + u["hard_iron"]
    np.testing.assert_allclose(real.primary.mag[still][:200].mean(axis=0), expected, atol=2e-3)
