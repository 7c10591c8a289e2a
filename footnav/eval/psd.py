"""Welch power spectral density of static sensor data, and white-noise density from it.

Two settings are offered:

* ``"thesis"``: the thesis's (Johnson 2016, sensor characterisation): a 500-sample
  triangular window, 250 samples overlap, 1024-point FFT.
* ``"default"``: scipy's defaults (256-sample Hann window, 128 overlap, FFT of the
  segment length).

Densities are **one-sided** (scipy's default for real data): ``∫₀^{fs/2} S₁ df`` is
the variance. footnav's noise density N (unit/√Hz, :mod:`footnav.sensors`; the
Allan angle/velocity random walk, σ(τ) = N/√τ; a white signal of per-sample
standard deviation s has N = s/√fs) is the root of the *two-sided* density, so
``N = √(S₁ / 2)``.

Thesis eq. (2.2), ``ARW[°/√h] = (1/60) √(PSD[(°/h)²/Hz])``, is the same statement
with the unit conversion spelt out: °/h/√Hz = °/(h·√Hz) = (1/3600)·°/√s =
(1/60)·°/√h. It must be applied to the two-sided density; applied to a one-sided
one (MATLAB's ``pwelch`` default) it reads √2 too high. :func:`arw_eq22` evaluates
the equation literally on a density of the caller's choosing.
"""

from __future__ import annotations

import math

import numpy as np

from footnav.errors import ConfigError, DataError

SETTINGS = {
    "thesis": {"window": "triang", "nperseg": 500, "noverlap": 250, "nfft": 1024},
    "default": {},
}


def welch_psd(x, fs: float, settings: str = "thesis") -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD of ``x`` ((N,) or (N, C), unit u) sampled at ``fs`` Hz.

    Returns ``(f, psd)``: (F,) frequencies in Hz and (F,) or (F, C) densities in
    u²/Hz. The mean of each segment is removed (scipy's ``detrend="constant"``).
    """
    from scipy.signal import welch

    if settings not in SETTINGS:
        raise ConfigError(f"unknown PSD settings {settings!r}; use one of {', '.join(SETTINGS)}")
    arr = np.asarray(x, dtype=float)
    if arr.ndim not in (1, 2):
        raise DataError(f"welch_psd expects (N,) or (N, C) samples, got shape {arr.shape}")
    opts = dict(SETTINGS[settings])
    n = arr.shape[0]
    need = opts.get("nperseg", 256)
    if n < need:
        raise DataError(f"the {settings!r} PSD needs at least {need} samples, got {n}")
    if not np.all(np.isfinite(arr)):
        first = int(np.flatnonzero(~np.isfinite(arr).reshape(n, -1).all(axis=1))[0])
        raise DataError("non-finite value in the samples for the PSD", sample=first)
    f, pxx = welch(arr, fs=fs, axis=0, **opts)
    return f, pxx


def noise_density_from_psd(f, psd, band: tuple[float, float] | None = None) -> np.ndarray | float:
    """White-noise density N (u/√Hz) from a one-sided PSD: ``√(median S₁ / 2)``.

    ``band``: (lo, hi) Hz over which the spectrum is flat; default from 10 % to 40 %
    of the highest frequency (clear of the DC bin, of bias instability's 1/f rise and
    of an anti-aliasing roll-off near Nyquist). The median resists spurs.
    """
    f = np.asarray(f, dtype=float)
    psd = np.asarray(psd, dtype=float)
    lo, hi = band if band is not None else (0.1 * f[-1], 0.4 * f[-1])
    sel = (f >= lo) & (f <= hi)
    if not sel.any():
        raise DataError(f"no PSD bins between {lo:g} and {hi:g} Hz")
    dens = np.sqrt(np.median(psd[sel], axis=0) / 2.0)
    return float(dens) if np.ndim(dens) == 0 else dens


def arw_eq22(psd_deg_per_h_sq_per_hz) -> np.ndarray | float:
    """Thesis eq. (2.2) literally: ARW [°/√h] = √(PSD [(°/h)²/Hz]) / 60."""
    val = np.sqrt(np.asarray(psd_deg_per_h_sq_per_hz, dtype=float)) / 60.0
    return float(val) if val.ndim == 0 else val


def to_deg_per_h_sq_per_hz(psd_rad_s_sq_per_hz):
    """(rad/s)²/Hz → (°/h)²/Hz."""
    return np.asarray(psd_rad_s_sq_per_hz, dtype=float) * (math.degrees(1.0) * 3600.0) ** 2


def to_db(psd) -> np.ndarray:
    """10·log10 of a density (the thesis quotes gyro noise near −70 dB)."""
    return 10.0 * np.log10(np.maximum(np.asarray(psd, dtype=float), np.finfo(float).tiny))


__all__ = ["SETTINGS", "arw_eq22", "noise_density_from_psd", "to_db", "to_deg_per_h_sq_per_hz", "welch_psd"]
