"""Fusion strategies: invariants, noise estimates, lever arms, fault handling, and
the distributed virtual IMU."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.arrays.fusion import (
    AverageFusion,
    RobustFusion,
    WeightedFusion,
    body_array,
    make_fusion,
    saturated,
)
from footnav.data.simulate import simulate
from footnav.errors import ConfigError, DataError
from footnav.sensors import sensor_model


@pytest.fixture(scope="module")
def array4():
    # one logger for the bracket: all units on one time base
    return simulate("track", 4, degraded=1, seed=7, synchronous=True)


@pytest.fixture(scope="module")
def ideal4():
    return simulate("corridor", 4, seed=3, synchronous=True, ideal=True, timing=None, rate_hz=100.0)


def test_make_fusion_returns_the_named_strategy_and_rejects_unknown():
    assert isinstance(make_fusion("average"), AverageFusion)
    assert isinstance(make_fusion("weighted"), WeightedFusion)
    assert isinstance(make_fusion("robust", window_s=2.0), RobustFusion)
    assert make_fusion("distributed").name == "distributed"
    with pytest.raises(ConfigError, match="unknown fusion"):
        make_fusion("median-of-means")
    with pytest.raises(ConfigError):
        make_fusion("robust", inconsistency=0.5)


def test_average_of_ideal_units_is_the_ideal_imu_at_the_centroid():
    """Specific force is affine in position on a rigid body: the mean of four ideal
    units equals one ideal unit at the centroid of their lever arms (the same walk:
    the simulated motion depends on the seed only)."""
    from footnav.data.simulate import Bracket

    kw = dict(seed=3, synchronous=True, ideal=True, timing=None, rate_hz=100.0)
    four = simulate("corridor", 4, bracket=Bracket("2x2", mounting_error_deg=0.0), **kw)
    one = simulate("corridor", 1, bracket=Bracket("1x1", mounting_error_deg=0.0), **kw)
    fused = make_fusion("average").fuse(four).primary
    assert fused.name == "fused"
    np.testing.assert_allclose(fused.lever_arm, one.primary.lever_arm, atol=1e-12)
    np.testing.assert_allclose(fused.gyro, one.primary.gyro, atol=1e-9)
    np.testing.assert_allclose(fused.accel, one.primary.accel, atol=1e-6)
    # while a single corner unit differs by the lever-arm terms (metres per s²)
    corner = body_array(four).accel[0]
    assert np.max(np.abs(corner - one.primary.accel)) > 0.5


def test_fusion_keeps_time_base_and_truth(array4):
    out = make_fusion("weighted").fuse(array4)
    np.testing.assert_array_equal(out.primary.t, array4.primary.t)
    assert out.truth is array4.truth
    assert out.metadata["fusion"]["strategy"] == "weighted"
    assert out.metadata["units"] == array4.metadata["units"]


def test_weighted_fusion_estimates_per_unit_noise_from_stance(array4):
    f = make_fusion("weighted")
    f.fuse(array4)
    m = sensor_model("yei-3space")
    fs = array4.primary.measured_rate_hz
    lsb_g, lsb_a = np.deg2rad(1 / 15), 9.80665 / 1024
    expect_g = np.sqrt((m.gyro_arw**2) * fs + lsb_g**2 / 12)
    expect_a = np.sqrt((m.accel_vrw**2) * fs + lsb_a**2 / 12)
    np.testing.assert_allclose(f.noise_["gyro"][:3], expect_g, rtol=0.15)
    np.testing.assert_allclose(f.noise_["accel"][:3], expect_a, rtol=0.15)
    # the degraded unit (× 5 noise) is recognised and weighted ≈ 1/25 of a good one
    assert f.noise_["gyro"][3] > 3.5 * f.noise_["gyro"][:3].max()
    assert f.weights_["gyro"][3] < 0.1 * f.weights_["gyro"][:3].min()
    assert f.weights_["accel"].sum() == pytest.approx(1.0)


def test_weighted_fusion_beats_average_on_stance_noise(array4):
    still = array4.truth.zero_velocity["truth"]
    noise = {}
    for name in ("average", "weighted"):
        g = make_fusion(name).fuse(array4).primary.gyro
        iv = np.flatnonzero(still)
        noise[name] = np.std(np.diff(g[iv], axis=0)[np.diff(iv) == 1])
    single = np.std(np.diff(array4.primary.gyro[np.flatnonzero(still)], axis=0)[np.diff(np.flatnonzero(still)) == 1])
    assert noise["weighted"] < noise["average"]
    assert noise["weighted"] < single / np.sqrt(2.5)  # three good units count
    assert noise["average"] > single  # the thesis's effect: one poor unit spoils the plain mean


def test_fusion_rotates_members_into_the_body_frame(ideal4):
    arr = body_array(ideal4)
    # every member measures the same body rate once its mounting is applied
    # (nominal mountings, so only the bracket's 1° errors remain)
    spread = np.max(np.abs(arr.gyro - arr.gyro.mean(axis=0)), axis=(0, 2))
    assert np.percentile(spread, 99) < 0.06 * np.percentile(np.abs(arr.gyro).max(axis=(0, 2)), 99)


def test_robust_fusion_drops_a_failing_unit():
    rec = simulate("corridor", 4, seed=5, synchronous=True)
    s = rec.streams[2]
    gyro = s.gyro.copy()
    n = len(gyro)
    gyro[n // 3: n // 2] += np.random.default_rng(0).normal(0, 0.5, (n // 2 - n // 3, 3))  # a faulty stretch
    bad = rec.with_streams([*rec.streams[:2], dataclasses.replace(s, gyro=gyro), rec.streams[3]])
    f = make_fusion("robust")
    out = f.fuse(bad).primary
    w = f.sample_weights_["gyro"]
    seg = slice(n // 3 + 350, n // 2 - 350)  # whole 5-s windows inside the fault
    assert np.max(w[2, seg] / w[:, seg].sum(axis=0)) < 0.1  # down-weighted to < 1/3 of a good unit while faulty
    assert np.median(w[2, : n // 4] / w[:, : n // 4].sum(axis=0)) > 0.2  # trusted elsewhere
    clean = make_fusion("weighted").fuse(rec).primary.gyro
    avg_bad = make_fusion("average").fuse(bad).primary.gyro
    err_robust = np.sqrt(np.mean((out.gyro[seg] - clean[seg]) ** 2))
    err_avg = np.sqrt(np.mean((avg_bad[seg] - clean[seg]) ** 2))
    assert err_robust < 0.25 * err_avg


def test_robust_fusion_ignores_saturated_samples():
    x = np.zeros((3, 50, 3))
    x[:, :, 0] = np.sin(np.linspace(0, 6, 50)) * 10
    x[1, :, 0] = np.clip(x[1, :, 0], -5, 5)
    sat = saturated(x)
    assert sat[1].sum() > 10 and not sat[0].any() and not sat[2].any()


def test_fusion_refuses_unaligned_arrays():
    rec = simulate("corridor", 2, seed=1)  # two loggers, two clocks
    with pytest.raises(DataError, match="align"):
        make_fusion("average").fuse(rec)


def test_fusion_of_one_stream_is_identity(array4):
    one = array4.with_streams(array4.streams[:1])
    assert make_fusion("weighted").fuse(one) is one


def test_distributed_virtual_imu_of_co_located_units():
    rec = simulate("track", 3, seed=2, synchronous=True, timing=None, rate_hz=63.0)
    out = make_fusion("distributed", gyro_from="imu0", accel_from=1, mag_from="imu2").fuse(rec)
    v = out.primary
    assert out.metadata["fusion"] == {"strategy": "distributed", "gyro": "imu0", "accel": "imu1", "mag": "imu2",
                                      "attitude": "pns"}
    np.testing.assert_array_equal(v.gyro, rec.streams[0].gyro)
    # unit 1's accelerometer, through the two units' NED attitudes, lands in unit 0's
    # frame: in stance (attitudes agree best) it matches unit 0's own accelerometer
    still = rec.truth.zero_velocity["truth"]
    d = np.linalg.norm(v.accel[still] - rec.streams[0].accel[still], axis=1)
    assert np.median(d) < 0.35
    # with gyro and accelerometer on one unit it is that unit
    same = make_fusion("distributed", gyro_from=0, accel_from=0, mag_from=0).fuse(rec).primary
    np.testing.assert_allclose(same.accel, rec.streams[0].accel, atol=1e-9)
    with pytest.raises(ConfigError, match="not a stream"):
        make_fusion("distributed", accel_from="back").fuse(rec)
