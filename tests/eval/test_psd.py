"""Welch PSD with the thesis's and scipy's settings: known answers on white noise and
sinusoids, Parseval, and the density ↔ ARW conversions (thesis eq. 2.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from footnav.errors import ConfigError, DataError
from footnav.eval.allan import allan_deviation, fit_noise_terms
from footnav.eval.psd import arw_eq22, noise_density_from_psd, to_db, to_deg_per_h_sq_per_hz, welch_psd
from tests.eval.noise_synth import white_noise


def test_thesis_settings_frequency_grid():
    f, pxx = welch_psd(np.random.default_rng(0).normal(size=5000), 200.0, "thesis")
    assert f.size == 1024 // 2 + 1  # 1024-point FFT
    assert f[1] == pytest.approx(200.0 / 1024)
    f2, _ = welch_psd(np.random.default_rng(0).normal(size=5000), 200.0, "default")
    assert f2.size == 256 // 2 + 1


@pytest.mark.parametrize("settings", ["thesis", "default"])
def test_white_noise_density_recovered(settings):
    rng = np.random.default_rng(1)
    fs, density = 100.0, 3e-3
    x = white_noise(rng, 200_000, fs, density, shape=(3,))
    f, pxx = welch_psd(x, fs, settings)
    assert pxx.shape == (f.size, 3)
    # One-sided density of white noise: 2 N² everywhere.
    band = (f > 1) & (f < 45)
    np.testing.assert_allclose(pxx[band].mean(axis=0), 2 * density**2, rtol=0.03)
    np.testing.assert_allclose(noise_density_from_psd(f, pxx), density, rtol=0.03)


def test_psd_and_allan_agree_on_white_noise_density():
    rng = np.random.default_rng(2)
    fs, density = 200.0, 1e-3
    x = white_noise(rng, 300_000, fs, density)
    f, pxx = welch_psd(x, fs)
    taus, adev = allan_deviation(x, fs)
    terms = fit_noise_terms(taus, adev, n_samples=x.size, fs=fs)
    assert noise_density_from_psd(f, pxx) == pytest.approx(terms.white, rel=0.04)


@pytest.mark.parametrize("settings", ["thesis", "default"])
def test_parseval_and_sinusoid_power(settings):
    fs, n = 200.0, 100_000
    t = np.arange(n) / fs
    amp, f0 = 0.5, 12.5
    rng = np.random.default_rng(3)
    noise = rng.normal(0, 0.01, n)
    x = amp * np.sin(2 * np.pi * f0 * t) + noise
    f, pxx = welch_psd(x, fs, settings)
    df = f[1] - f[0]
    assert np.sum(pxx) * df == pytest.approx(np.var(x), rel=0.03)
    near = np.abs(f - f0) < 2.0
    assert np.sum(pxx[near]) * df == pytest.approx(amp**2 / 2, rel=0.03)
    assert f[np.argmax(pxx)] == pytest.approx(f0, abs=df)


def test_eq22_unit_conversion():
    # A gyro of 0.45 °/√h ARW (YEI 3-Space, thesis Table 1) has two-sided density
    # (0.45 · 60)² (°/h)²/Hz: eq. 2.2 gives back 0.45.
    two_sided = (0.45 * 60.0) ** 2
    assert arw_eq22(two_sided) == pytest.approx(0.45)
    # Same in SI: N rad/√s = 0.45/60 °/√s.
    n_si = math.radians(0.45 / 60.0)
    assert arw_eq22(to_deg_per_h_sq_per_hz(n_si**2)) == pytest.approx(0.45)
    assert to_db(np.array([1e-7]))[0] == pytest.approx(-70.0)


def test_bad_input():
    with pytest.raises(ConfigError, match="unknown PSD settings"):
        welch_psd(np.zeros(1000), 100.0, "matlab")
    with pytest.raises(DataError, match="at least 500"):
        welch_psd(np.zeros(100), 100.0, "thesis")
    x = np.zeros(1000)
    x[12] = np.inf
    with pytest.raises(DataError, match="sample 12"):
        welch_psd(x, 100.0)
