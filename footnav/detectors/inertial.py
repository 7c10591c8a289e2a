"""Classical inertial zero-velocity detectors: SHOE (GLRT), ARED, AMVD, MBGTD.

Each detector computes a per-sample test statistic from a window of ``window``
samples and flags stance where the statistic is **below** ``threshold``. Two window
modes are offered for the window-mean statistics:

* ``"sliding"``: a window centred on every sample (Skog et al. 2010); near the ends
  the window is truncated to the available samples.
* ``"block"``: non-overlapping blocks of ``window`` samples, each block's value
  assigned to all of its samples — the variant of the pyshoe evaluation
  (Wagstaff, Peretroukhin, Kelly 2020), whose per-trial optimal thresholds
  (``G_<det>_opt``) refer to it. A trailing partial block is evaluated over its
  own samples.

Statistics (``a_i`` specific force m/s², ``ω_i`` angular rate rad/s, ``ā`` the
window-mean specific force, ``W`` the window length):

* SHOE (stance hypothesis optimal estimator, a GLRT), dimensionless:
  ``T = 1/W Σ_i [ |a_i - g ā/|ā||² / σ_a² + |ω_i|² / σ_ω² ]``.
* ARED (angular-rate energy), (rad/s)²: ``T = 1/W Σ_i |ω_i|²``.
* AMVD (acceleration moving variance), (m/s²)²: ``T = 1/W Σ_i |a_i - ā|²``.
* MBGTD (memory-based graph-theoretic detector, the pyshoe formulation), m/s²:
  for a window of ``W`` samples starting at each sample, the largest over split
  points ``a < b`` of ``Σ_{i≤a, j≥b} |a_i - a_j| / ((b - a)(W - b + 1))``.

All are vectorised with cumulative sums or strided views; none loops per sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.data.model import ImuStream
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, DataError
from footnav.sensors import check_gravity

WINDOW_MODES = ("sliding", "block")

#: pyshoe's detector noise for the MicroStrain units of the pyshoe-vicon data.
PYSHOE_ACCEL_SIGMA = 0.00098  # m/s²
PYSHOE_GYRO_SIGMA = 8.7266463e-5  # rad/s (0.005 °/s)
PYSHOE_GRAVITY = 9.8029  # m/s²


def window_sums(x: np.ndarray, window: int, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample sums of ``x`` (N, ...) over each sample's window and the window's
    sample count, (N, ...) and (N,). ``mode`` is ``"sliding"`` (centred) or ``"block"``."""
    x = np.asarray(x, float)
    n = x.shape[0]
    csum = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    idx = np.arange(n)
    if mode == "sliding":
        lo = np.clip(idx - (window - 1) // 2, 0, n)
        hi = np.clip(lo + window, 0, n)
        lo = np.maximum(hi - window, 0)
    else:
        lo = (idx // window) * window
        hi = np.minimum(lo + window, n)
    count = (hi - lo).astype(float)
    return csum[hi] - csum[lo], count


def _check_stream(stream: ImuStream, window: int) -> None:
    if stream.n_samples < window:
        raise DataError(
            f"stream {stream.name!r} has {stream.n_samples} samples, fewer than the detector window of {window}"
        )
    if not (np.all(np.isfinite(stream.accel)) and np.all(np.isfinite(stream.gyro))):
        bad = int(np.flatnonzero((~np.isfinite(np.hstack([stream.accel, stream.gyro]))).any(axis=1))[0])
        raise DataError(f"stream {stream.name!r} has a non-finite IMU value", sample=bad)


@dataclass
class _WindowDetector(ZeroVelocityDetector):
    """Common parameter checks and ``detect``: stance where ``statistic < threshold``."""

    threshold: float = 1.0
    window: int = 5
    mode: str = "sliding"

    def __post_init__(self) -> None:
        if int(self.window) != self.window or self.window < 1:
            raise ConfigError(f"{self.name}: window must be a positive number of samples, got {self.window!r}")
        self.window = int(self.window)
        if self.mode not in WINDOW_MODES:
            raise ConfigError(f"{self.name}: mode must be one of {WINDOW_MODES}, got {self.mode!r}")
        if not np.isfinite(self.threshold) or self.threshold <= 0:
            raise ConfigError(f"{self.name}: threshold must be a positive number, got {self.threshold!r}")

    def detect(self, stream: ImuStream) -> np.ndarray:
        return self.statistic(stream) < self.threshold


@dataclass
class SHOE(_WindowDetector):
    """SHOE / GLRT detector (Skog, Händel, Nilsson, Rantakokko 2010).

    Parameters
    ----------
    threshold: γ, dimensionless (statistic is a likelihood ratio normalised by the
        noise variances). With the default σ values below, walking stances lie
        around 1e4-1e6 and swings above 1e8. Default 1e8: the best single
        threshold over the per-trial optima of the pyshoe evaluation
        (docs/results/stance-pipeline.md).
    window: W, samples (5 at 200 Hz = 25 ms).
    mode: ``"sliding"`` (centred window per sample) or ``"block"`` (pyshoe).
    accel_sigma: σ_a, accelerometer white noise per sample, m/s².
    gyro_sigma: σ_ω, gyroscope white noise per sample, rad/s.
    gravity: g, m/s².

    The defaults for σ_a, σ_ω and g are pyshoe's values for its MicroStrain units.
    """

    name: ClassVar[str] = "shoe"
    threshold: float = 1e8
    window: int = 5
    mode: str = "sliding"
    accel_sigma: float = PYSHOE_ACCEL_SIGMA
    gyro_sigma: float = PYSHOE_GYRO_SIGMA
    gravity: float = PYSHOE_GRAVITY

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("accel_sigma", "gyro_sigma"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"shoe: {key} must be positive, got {getattr(self, key)!r}")
        check_gravity("shoe", self.gravity)

    def statistic(self, stream: ImuStream) -> np.ndarray:
        _check_stream(stream, self.window)
        a, w = stream.accel, stream.gyro
        sum_a, count = window_sums(a, self.window, self.mode)
        sum_aa, _ = window_sums(np.einsum("ij,ij->i", a, a), self.window, self.mode)
        sum_ww, _ = window_sums(np.einsum("ij,ij->i", w, w), self.window, self.mode)
        # Σ|a_i - g u|² with u = ā/|ā|:  Σ|a_i|² - 2 g |Σ a_i| + W g²
        acc_term = sum_aa - 2.0 * self.gravity * np.linalg.norm(sum_a, axis=1) + count * self.gravity**2
        acc_term = np.maximum(acc_term, 0.0)
        return (acc_term / self.accel_sigma**2 + sum_ww / self.gyro_sigma**2) / count


@dataclass
class ARED(_WindowDetector):
    """Angular-rate energy detector.

    Parameters
    ----------
    threshold: (rad/s)², mean squared angular rate over the window; 0.02 ≈ an RMS
        rate of 0.14 rad/s (8 °/s). Default 0.05.
    window: samples. mode: ``"sliding"`` or ``"block"`` (pyshoe).
    """

    name: ClassVar[str] = "ared"
    threshold: float = 0.05
    window: int = 5
    mode: str = "sliding"

    def statistic(self, stream: ImuStream) -> np.ndarray:
        _check_stream(stream, self.window)
        w = stream.gyro
        sum_ww, count = window_sums(np.einsum("ij,ij->i", w, w), self.window, self.mode)
        return sum_ww / count


@dataclass
class AMVD(_WindowDetector):
    """Acceleration moving-variance detector.

    Parameters
    ----------
    threshold: (m/s²)², the window's total variance of specific force
        ``1/W Σ|a_i - ā|²``. Default 0.05 (an RMS wobble of 0.22 m/s²).
    window: samples. mode: ``"sliding"`` or ``"block"`` (pyshoe).
    """

    name: ClassVar[str] = "amvd"
    threshold: float = 0.05
    window: int = 5
    mode: str = "sliding"

    def statistic(self, stream: ImuStream) -> np.ndarray:
        _check_stream(stream, self.window)
        a = stream.accel
        sum_a, count = window_sums(a, self.window, self.mode)
        sum_aa, _ = window_sums(np.einsum("ij,ij->i", a, a), self.window, self.mode)
        var = sum_aa / count - np.einsum("ij,ij->i", sum_a, sum_a) / count**2
        return np.maximum(var, 0.0)


@dataclass
class MBGTD(_WindowDetector):
    """Memory-based graph-theoretic detector (pyshoe's formulation).

    The window of ``window`` samples *starts* at each sample; the last
    ``window - 1`` samples repeat the last full window's value. ``mode`` is
    accepted for a uniform interface but MBGTD is always sliding.

    Parameters
    ----------
    threshold: m/s², the largest normalised between-group distance of specific
        force within the window (see module docstring). Default 0.3.
    window: samples.
    """

    name: ClassVar[str] = "mbgtd"
    threshold: float = 0.3
    window: int = 5
    mode: str = "sliding"

    def statistic(self, stream: ImuStream) -> np.ndarray:
        _check_stream(stream, self.window)
        W = self.window
        a = stream.accel
        n = a.shape[0]
        if W < 2:
            return np.zeros(n)
        win = np.lib.stride_tricks.sliding_window_view(a, W, axis=0)  # (M, 3, W)
        win = np.moveaxis(win, 1, 2)  # (M, W, 3)
        dist = np.linalg.norm(win[:, :, None, :] - win[:, None, :, :], axis=-1)  # (M, W, W)
        # S[m, a, b] = Σ_{i ≤ a, j ≥ b} D[m, i, j]: cumulative over i forward, j backward
        s = np.cumsum(dist, axis=1)
        s = np.flip(np.cumsum(np.flip(s, axis=2), axis=2), axis=2)
        best = np.full(win.shape[0], -np.inf)
        for ia in range(W - 1):  # loops over the W² split points, not samples
            for ib in range(ia + 1, W):
                best = np.maximum(best, s[:, ia, ib] / ((ib - ia) * (W - ib + 1)))
        out = np.empty(n)
        out[: best.shape[0]] = best
        out[best.shape[0]:] = best[-1]
        return out


__all__ = ["SHOE", "ARED", "AMVD", "MBGTD", "window_sums", "WINDOW_MODES"]
