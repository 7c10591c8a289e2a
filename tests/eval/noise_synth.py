"""Synthetic sensor noise with Allan-deviation curves known in closed form (test helper).

* White rate noise of density N (unit/√Hz): samples of standard deviation N·√fs;
  σ(τ) = N/√τ.
* Bias instability B as flicker (1/f) noise. Derivation of its Allan floor: with a
  one-sided PSD S₁(f) = h/f, the Allan variance is
      σ²(τ) = 2 ∫₀^∞ S₁(f) sin⁴(πfτ)/(πfτ)² df = 2h ∫₀^∞ sin⁴x / x³ dx = 2h ln 2
  (x = πfτ; the integral is ln 2, checked numerically in test_allan), independent
  of τ: the flat floor. IEEE Std 952 writes that floor (2 ln 2/π)·B², so h = B²/π.
  Synthesis shapes the FFT of unit white noise (one-sided PSD 2/fs) by
  √(h·fs/(2f)); the lowest frequency is then 1/T (record length T), which lowers
  the floor by ∫₀^{πτ/T} sin⁴x/x³ dx ≈ (πτ/T)²/2 of ln 2 — under 0.1 % for τ < T/100.
* Rate random walk K (unit/√s): cumulative sum of white steps of std K/√fs;
  σ(τ) = K·√(τ/3).
"""

from __future__ import annotations

import numpy as np


def white_noise(rng: np.random.Generator, n: int, fs: float, density: float, shape=()) -> np.ndarray:
    return rng.normal(0.0, density * np.sqrt(fs), (n, *shape))


def flicker_noise(rng: np.random.Generator, n: int, fs: float, bias_instability: float) -> np.ndarray:
    """(n,) flicker noise whose Allan floor is 0.664 · bias_instability."""
    h = bias_instability**2 / np.pi
    spectrum = np.fft.rfft(rng.normal(0.0, 1.0, n))
    f = np.fft.rfftfreq(n, 1.0 / fs)
    gain = np.zeros_like(f)
    gain[1:] = np.sqrt(h * fs / (2.0 * f[1:]))
    return np.fft.irfft(spectrum * gain, n)


def rate_random_walk(rng: np.random.Generator, n: int, fs: float, k: float) -> np.ndarray:
    return np.cumsum(rng.normal(0.0, k / np.sqrt(fs), n))
