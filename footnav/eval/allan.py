"""Overlapping Allan deviation and the IEEE Std 952 noise terms read off it.

Stable API (the simulator and ``footnav characterize`` rely on it):

* :func:`allan_deviation` ``(x, fs, taus=None) -> (taus, adev)``
* :func:`fit_noise_terms` ``(taus, adev, n_samples=None, fs=None, method="lsq") -> NoiseTerms``

Definitions. ``x`` is a rate signal (gyro rad/s or accelerometer m/s²) sampled at
``fs``. With the integrated signal ``θ_k = Σ_{j<k} x_j / fs`` and a cluster time
``τ = m / fs``, the overlapping Allan variance is

    σ²(τ) = 1 / (2 τ² (N − 2m)) · Σ_{k=0}^{N−2m−1} (θ_{k+2m} − 2 θ_{k+m} + θ_k)²,

i.e. half the mean squared difference of adjacent averages over every start
sample. One cumulative sum, then one pass of a numba kernel per τ and channel: O(N)
per τ without temporaries (``benchmarks/bench_allan.py``).

The model of the noise terms (IEEE Std 952-1997 Annex C, two-sided PSDs):

    σ²(τ) = N²/τ + (2 ln 2/π) B² + K² τ/3

* ``N`` white noise on the rate: angle / velocity random walk, unit/√Hz
  (rad/s/√Hz = rad/√s; m/s²/√Hz = m/s/√s). Read on the slope −½ line at τ = 1 s.
  For white samples of standard deviation s at rate fs, ``N = s / √fs``
  (the convention of :mod:`footnav.sensors`).
* ``B`` bias instability, unit (rad/s, m/s²): the flat floor of σ is 0.664 B
  (√(2 ln 2/π) = 0.6643), so ``B = floor / 0.664`` (the fitted constant term, or
  the curve's minimum with ``method="slope"``).
* ``K`` rate random walk, unit/√s (rad/s/√s; m/s²/√s): the slope +½ line read at
  τ = 3 s.

:func:`fit_noise_terms` fits this model to the curve by weighted non-negative least
squares (default), or reads each term graphically where its own slope dominates
(``method="slope"``): the line of slope −½ through the points whose local log-log
slope is within 0.1 of −½, the minimum / 0.664, and the line of slope +½ through the
point whose slope is closest to +½ right of the minimum. Under the model every other
term only adds variance, so each graphical reading is an upper bound that is tight
where its term dominates; the minimum of a noisy curve scatters, which is why the
least-squares fit is the default.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from footnav.errors import DataError

BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)  # 0.6643
"""Floor of σ(τ) for bias instability B: σ_min = 0.664 · B."""


def default_taus(n_samples: int, fs: float, per_decade: int = 20) -> np.ndarray:
    """Log-spaced cluster times m/fs, m = 1 .. (n_samples − 1) // 2, about
    ``per_decade`` per decade, rounded to unique whole samples."""
    m_max = (n_samples - 1) // 2
    if m_max < 1:
        return np.zeros(0)
    count = max(2, int(per_decade * math.log10(m_max)) + 1)
    m = np.unique(np.round(np.logspace(0, math.log10(m_max), count)))
    return m.astype(np.int64) / float(fs)


def allan_deviation(x, fs: float, taus=None) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of ``x`` at cluster times ``taus``.

    Parameters
    ----------
    x: (N,) or (N, C) rate samples (any unit u); columns are analysed independently.
    fs: sample rate, Hz (the samples must be evenly spaced).
    taus: cluster times in s; rounded to whole samples (m = round(τ·fs) ≥ 1) and
        de-duplicated; τ with 2m ≥ N are dropped. Default: :func:`default_taus`
        (about 20 per decade from 1/fs up to N/(2 fs)).

    Returns
    -------
    (taus, adev): (M,) the cluster times actually used (m/fs), and (M,) or (M, C)
    the Allan deviation in u (same shape convention as ``x``).
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim not in (1, 2):
        raise DataError(f"allan_deviation expects (N,) or (N, C) samples, got shape {arr.shape}")
    if not (fs > 0 and math.isfinite(fs)):
        raise DataError(f"sample rate must be positive and finite, got {fs}")
    n = arr.shape[0]
    if n < 3:
        raise DataError(f"Allan deviation needs at least 3 samples, got {n}")
    bad = ~np.isfinite(arr)
    if bad.any():
        first = int(np.flatnonzero(bad.reshape(n, -1).any(axis=1))[0])
        raise DataError("non-finite value in the samples for the Allan deviation", sample=first)
    if taus is None:
        m = np.round(default_taus(n, fs) * fs).astype(np.int64)
    else:
        m = np.unique(np.round(np.asarray(taus, dtype=float) * fs).astype(np.int64))
    m = m[(m >= 1) & (2 * m < n)]
    col = arr.reshape(n, -1)
    # θ relative to a mean-removed signal: the Allan variance ignores a constant,
    # and removing it keeps the cumulative sum small (better rounding).
    theta = np.concatenate([np.zeros((1, col.shape[1])), np.cumsum(col - col.mean(axis=0), axis=0)]) / fs
    adev = np.sqrt(_avar_kernel(np.ascontiguousarray(theta.T), m, float(fs)).T)
    return m / float(fs), (adev[:, 0] if arr.ndim == 1 else adev)


@njit(cache=True)
def _avar_kernel(theta: np.ndarray, m: np.ndarray, fs: float) -> np.ndarray:
    """(C, M) overlapping Allan variances from (C, N+1) integrated signals: one pass
    per column and cluster size, no temporaries."""
    n_cols, n1 = theta.shape
    out = np.empty((n_cols, m.size))
    for c in range(n_cols):
        th = theta[c]
        for i in range(m.size):
            mi = m[i]
            count = n1 - 2 * mi
            acc = 0.0
            for k in range(count):
                d = th[k + 2 * mi] - 2.0 * th[k + mi] + th[k]
                acc += d * d
            tau = mi / fs
            out[c, i] = acc / (2.0 * tau * tau * count)
    return out


@dataclass(frozen=True)
class NoiseTerms:
    """Noise terms of one Allan-deviation curve (units: see the module docstring).

    ``white`` N (unit/√Hz), ``bias_instability`` B (unit), ``rate_random_walk`` K
    (unit/√s; 0 when the curve shows none), ``tau_min`` the cluster time of the
    measured floor (s), ``adev_min`` that floor (unit), ``method`` how they were read.
    """

    white: float
    bias_instability: float
    rate_random_walk: float
    tau_min: float
    adev_min: float
    method: str

    def to_dict(self) -> dict:
        return asdict(self)

    def model_adev(self, taus) -> np.ndarray:
        """σ(τ) of the three-term model with these values (for plotting)."""
        taus = np.asarray(taus, dtype=float)
        floor = BIAS_INSTABILITY_FACTOR * self.bias_instability
        return np.sqrt(self.white**2 / taus + floor**2 + self.rate_random_walk**2 * taus / 3.0)


def _local_slopes(taus: np.ndarray, adev: np.ndarray) -> np.ndarray:
    """d log σ / d log τ, central differences smoothed over 3 points."""
    s = np.gradient(np.log(adev), np.log(taus))
    if s.size >= 3:
        s = np.convolve(np.pad(s, 1, mode="edge"), np.ones(3) / 3.0, mode="valid")
    return s


def _fit_lsq(taus: np.ndarray, adev: np.ndarray, weights: np.ndarray) -> tuple[float, float, float]:
    """Non-negative weighted least squares of σ² = N²/τ + (0.664 B)² + K² τ/3 in
    relative terms: residual (model − σ²)/model, weight ∝ √clusters. Dividing by the
    measured σ² instead would favour points that happen to scatter low, so the
    scale is iterated from the data to the model (three reweightings)."""
    from scipy.optimize import nnls

    a2 = adev**2
    basis = np.stack([1.0 / taus, np.ones_like(taus), taus / 3.0], axis=1)
    scale = a2
    for _ in range(4):
        coef, _ = nnls(basis / scale[:, None] * weights[:, None], a2 / scale * weights)
        model = basis @ coef
        if not np.all(model > 0):
            break
        scale = model
    n2, floor2, k2 = coef
    return math.sqrt(n2), math.sqrt(floor2) / BIAS_INSTABILITY_FACTOR, math.sqrt(k2)


def _fit_slope(taus: np.ndarray, adev: np.ndarray) -> tuple[float, float, float]:
    """Classic graphical reading: slope −½ line, floor / 0.664, slope +½ line."""
    slopes = _local_slopes(taus, adev)
    i_min = int(np.argmin(adev))
    left = np.arange(0, max(i_min, 1))
    # First run of points whose slope is within 0.1 of −½; σ·√τ is an upper bound
    # of N under the model, so the smallest reading in that run is the tightest.
    near = left[np.abs(slopes[left] + 0.5) < 0.1]
    if near.size:
        run_end = np.flatnonzero(np.diff(near) > 1)
        near = near[: run_end[0] + 1] if run_end.size else near
        white = float(np.min(adev[near] * np.sqrt(taus[near])))
    else:
        i_w = int(left[np.argmin(np.abs(slopes[left] + 0.5))])
        white = float(adev[i_w] * math.sqrt(taus[i_w]))
    rrw = 0.0
    right = np.arange(i_min + 1, taus.size)
    if right.size:
        i_k = int(right[np.argmin(np.abs(slopes[right] - 0.5))])
        if slopes[i_k] > 0.25:
            rrw = float(adev[i_k] * math.sqrt(3.0 / taus[i_k]))
    return white, float(adev[i_min] / BIAS_INSTABILITY_FACTOR), rrw


def fit_noise_terms(taus, adev, n_samples: int | None = None, fs: float | None = None,
                    method: str = "lsq", min_clusters: int = 9,
                    tau_range: tuple[float, float] | None = None) -> NoiseTerms:
    """Angle/velocity random walk N, bias instability B and rate random walk K.

    Parameters
    ----------
    taus, adev: (M,) as returned by :func:`allan_deviation` for one channel.
    n_samples, fs: length and rate of the data. When given, cluster times with
        fewer than ``min_clusters`` non-overlapping clusters (τ > N/(fs·min_clusters))
        are ignored (their estimates scatter too much), and the least-squares
        weights follow the number of clusters N/m.
    method: ``"lsq"`` (default): the three-term model above fitted to all usable
        points by non-negative least squares on relative residuals; N is then the
        slope −½ line at τ = 1 s, 0.664 B the flat level and K the slope +½ line at
        τ = 3 s of the fitted curve. Averaging over the whole curve makes B far less
        noisy than a single minimum (``tests/eval/test_allan.py`` holds it within 10 % on
        synthetic flicker noise).
        ``"slope"``: the graphical reading described in the module docstring.
    tau_range: only use cluster times within (lo, hi) s, e.g. to skip the
        anti-aliasing filter's region at the shortest τ.
    """
    taus = np.asarray(taus, dtype=float)
    adev = np.asarray(adev, dtype=float)
    if taus.ndim != 1 or adev.shape != taus.shape:
        raise DataError(f"fit_noise_terms expects two (M,) arrays, got {taus.shape} and {adev.shape}")
    if method not in ("lsq", "slope"):
        raise DataError(f"unknown noise-fit method {method!r}; use 'lsq' or 'slope'")
    keep = np.isfinite(adev) & (adev > 0) & (taus > 0)
    if n_samples is not None and fs is not None:
        keep &= taus <= n_samples / (fs * min_clusters)
    if tau_range is not None:
        keep &= (taus >= tau_range[0]) & (taus <= tau_range[1])
    taus, adev = taus[keep], adev[keep]
    if taus.size < 3:
        raise DataError("too few usable cluster times to fit noise terms (record longer data)")
    if method == "lsq":
        if n_samples is not None and fs is not None:
            weights = np.sqrt(n_samples / (taus * fs))
        else:
            weights = 1.0 / np.sqrt(taus / taus[0])
        white, bias, rrw = _fit_lsq(taus, adev, weights)
    else:
        white, bias, rrw = _fit_slope(taus, adev)
    i_min = int(np.argmin(adev))
    return NoiseTerms(
        white=white,
        bias_instability=bias,
        rate_random_walk=rrw,
        tau_min=float(taus[i_min]),
        adev_min=float(adev[i_min]),
        method=method,
    )


__all__ = ["BIAS_INSTABILITY_FACTOR", "NoiseTerms", "allan_deviation", "default_taus", "fit_noise_terms"]
