"""Inertial zero-velocity detectors: vectorised statistics against naive per-window
loops, known answers, pyshoe's published labels, and bad settings."""

from __future__ import annotations

import glob

import numpy as np
import pytest

from footnav.data.model import ImuStream
from footnav.detectors import make_detector
from footnav.detectors.inertial import AMVD, ARED, MBGTD, SHOE
from footnav.errors import ConfigError, DataError
from tests.conftest import require_dataset


def _stream(n=203, seed=1):
    rng = np.random.default_rng(seed)
    accel = np.array([0.3, -0.2, -9.7]) + rng.normal(0, 0.5, (n, 3))
    gyro = rng.normal(0, 0.3, (n, 3))
    return ImuStream("imu0", np.arange(n) / 200.0, gyro, accel)


def _windows(n, W, mode):
    """[lo, hi) of each sample's window, written the plain way."""
    out = []
    for k in range(n):
        if mode == "block":
            lo = (k // W) * W
            hi = min(lo + W, n)
        else:
            lo = max(0, min(k - (W - 1) // 2, n - W))
            hi = lo + W
        out.append((lo, hi))
    return out


def _naive_shoe(s, W, mode, sa, sw, g):
    out = []
    for lo, hi in _windows(s.n_samples, W, mode):
        a, w = s.accel[lo:hi], s.gyro[lo:hi]
        u = a.mean(axis=0) / np.linalg.norm(a.mean(axis=0))
        t = sum(np.sum((ai - g * u) ** 2) / sa**2 + np.sum(wi**2) / sw**2 for ai, wi in zip(a, w))
        out.append(t / (hi - lo))
    return np.array(out)


@pytest.mark.parametrize("mode", ["sliding", "block"])
@pytest.mark.parametrize("W", [1, 3, 5, 8])
def test_window_statistics_match_naive_loops(mode, W):
    s = _stream()
    shoe = SHOE(window=W, mode=mode, accel_sigma=0.02, gyro_sigma=0.01, gravity=9.8)
    np.testing.assert_allclose(shoe.statistic(s), _naive_shoe(s, W, mode, 0.02, 0.01, 9.8), rtol=1e-9)
    wins = _windows(s.n_samples, W, mode)
    ared = [np.mean(np.sum(s.gyro[lo:hi] ** 2, axis=1)) for lo, hi in wins]
    amvd = [np.mean(np.sum((s.accel[lo:hi] - s.accel[lo:hi].mean(0)) ** 2, axis=1)) for lo, hi in wins]
    np.testing.assert_allclose(ARED(window=W, mode=mode).statistic(s), ared, rtol=1e-9)
    np.testing.assert_allclose(AMVD(window=W, mode=mode).statistic(s), amvd, rtol=1e-7, atol=1e-9)


def test_mbgtd_matches_naive_definition():
    s = _stream(n=40)
    W = 5
    a = s.accel
    want = []
    for k in range(s.n_samples - W + 1):
        x = a[k:k + W]
        best = -np.inf
        for ia in range(W - 1):
            for ib in range(ia + 1, W):
                tot = sum(np.linalg.norm(x[i] - x[j]) for i in range(ia + 1) for j in range(ib, W))
                best = max(best, tot / ((ib - ia) * (W - ib + 1)))
        want.append(best)
    got = MBGTD(window=W).statistic(s)
    np.testing.assert_allclose(got[: len(want)], want, rtol=1e-10)
    assert np.all(got[len(want):] == want[-1])


def test_shoe_is_zero_at_perfect_rest_and_scales_with_noise():
    n = 50
    f = np.array([0.0, 0.6, -9.78])
    g = float(np.linalg.norm(f))
    s = ImuStream("imu0", np.arange(n) / 100.0, np.zeros((n, 3)), np.tile(f, (n, 1)))
    assert np.allclose(SHOE(gravity=g).statistic(s), 0.0, atol=1e-6)
    # a constant rate ω on every axis: T = 3 ω² / σ_ω² exactly
    s2 = ImuStream("imu0", s.t, np.full((n, 3), 0.01), s.accel)
    np.testing.assert_allclose(SHOE(gravity=g, gyro_sigma=0.001).statistic(s2), 3 * 0.01**2 / 0.001**2, rtol=1e-6)
    assert SHOE(gravity=g, threshold=1.0).detect(s).all()
    assert not SHOE(gravity=g, gyro_sigma=0.001, threshold=100.0).detect(s2).any()


def test_registry_and_bad_settings():
    assert isinstance(make_detector("shoe", threshold=3e6), SHOE)
    for name, cls in (("ared", ARED), ("amvd", AMVD), ("mbgtd", MBGTD)):
        assert isinstance(make_detector(name), cls)
    with pytest.raises(ConfigError):
        SHOE(window=0)
    with pytest.raises(ConfigError):
        SHOE(mode="overlapping")
    with pytest.raises(ConfigError):
        ARED(threshold=-1.0)
    with pytest.raises(ConfigError):
        SHOE().set_params(window=2.5)
    with pytest.raises(DataError):
        SHOE(window=5).statistic(_stream(n=3))
    bad = _stream(n=20)
    accel = bad.accel.copy()
    accel[7, 1] = np.nan
    with pytest.raises(DataError, match="sample 7"):
        SHOE().statistic(ImuStream("imu0", bad.t, bad.gyro, accel))


@pytest.mark.parametrize("trial", [0, 17, 33])
def test_block_detectors_reproduce_pyshoe_labels(trial):
    """pyshoe-vicon's ``zv_<det>_opt`` are its detectors at ``G_<det>_opt`` in
    blocks of W = 5 with σ_a = 0.00098, σ_ω = 8.7266e-5, g = 9.8029: reproduced
    sample for sample (MBGTD: up to the last window, which pyshoe pads as stance)."""
    from footnav.data import load_recording

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(sorted(glob.glob(str(d / "*.mat")))[trial])
    s = rec.primary
    n_full = s.n_samples // 5 * 5
    for name in ("shoe", "ared", "amvd", "mbgtd"):
        det = make_detector(name, threshold=rec.metadata[f"G_{name}_opt"], window=5, mode="block")
        got = det.detect(s)
        want = rec.truth.zero_velocity[f"{name}_opt"]
        stop = s.n_samples - 5 if name == "mbgtd" else n_full
        assert np.array_equal(got[:stop], want[:stop]), name
        assert 0.05 < got.mean() < 0.95
