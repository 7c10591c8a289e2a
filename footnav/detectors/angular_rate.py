"""The thesis's angular-rate gait-phase detector (Johnson 2016, eqs. 3.13/3.14).

Metric, from the gyro in **rad/s** (interpretation: the thesis labels its
thresholds deg/s, but its swing values of 1-5 and its 0.1-0.5 working range only
make sense in rad/s and (rad/s)²):

* ``metric="xy"``  (3.13): ``w_xy  = sqrt(wx² + wy²)``      [rad/s]
* ``metric="xyz"`` (3.14): ``w_xyz = wx² + wy² + wz²``      [(rad/s)²]

A sample is "below" when the metric is under ``threshold``. The phase starts as
the first sample's side and changes only after ``n_consecutive`` consecutive
samples on the other side (hysteresis, the thesis's "samples above/below
threshold required to change gait phase"): the flag flips on the N-th such
sample, so a detected transition lags the crossing by ``n_consecutive - 1``
samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from footnav.data.model import ImuStream, intervals
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, DataError

METRICS = ("xyz", "xy")


@njit(cache=True)
def hysteresis(below: np.ndarray, n_consecutive: int) -> np.ndarray:
    """Phase flags (True = below/stance) from per-sample ``below`` flags: the
    state starts at ``below[0]`` and flips on the ``n_consecutive``-th consecutive
    sample that disagrees with it."""
    n = below.shape[0]
    out = np.empty(n, dtype=np.bool_)
    if n == 0:
        return out
    state = below[0]
    count = 0
    for k in range(n):
        if below[k] != state:
            count += 1
            if count >= n_consecutive:
                state = below[k]
                count = 0
        else:
            count = 0
        out[k] = state
    return out


@njit(cache=True)
def _metric(g, squared_xyz):
    n = g.shape[0]
    out = np.empty(n)
    for k in range(n):
        if squared_xyz:
            out[k] = g[k, 0] * g[k, 0] + g[k, 1] * g[k, 1] + g[k, 2] * g[k, 2]
        else:
            out[k] = np.sqrt(g[k, 0] * g[k, 0] + g[k, 1] * g[k, 1])
    return out


def angular_rate_metric(gyro: np.ndarray, metric: str = "xyz") -> np.ndarray:
    """(N,) metric (3.14) ``"xyz"`` in (rad/s)² or (3.13) ``"xy"`` in rad/s from an
    (N, 3) gyro in rad/s."""
    if metric not in METRICS:
        raise ConfigError(f"angular-rate metric must be one of {METRICS}, got {metric!r}")
    g = np.ascontiguousarray(np.asarray(gyro, float).reshape(-1, 3))
    return _metric(g, metric == "xyz")


@dataclass
class AngularRateDetector(ZeroVelocityDetector):
    """Stance when the angular-rate metric stays below ``threshold``.

    Parameters
    ----------
    threshold: gait threshold in the metric's unit ((rad/s)² for ``"xyz"``,
        rad/s for ``"xy"``); the thesis's foot value is 0.35.
    n_consecutive: samples on the other side of the threshold needed to change
        phase (thesis: 3-5).
    metric: ``"xyz"`` squared 3-D sum (3.14, best on the foot) or ``"xy"`` 2-D norm
        (3.13, shin, back, chest).

    After :meth:`run`: ``metric_``, ``stance_``, ``stance_intervals_`` and
    ``swing_intervals_`` ((K, 2) [start, stop) sample indices).
    """

    name: ClassVar[str] = "angular-rate"

    threshold: float = 0.35
    n_consecutive: int = 5
    metric: str = "xyz"

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise ConfigError(f"angular-rate metric must be one of {METRICS}, got {self.metric!r}")
        try:
            self.threshold = float(self.threshold)
        except (TypeError, ValueError):
            raise ConfigError(f"angular-rate threshold must be a number, got {self.threshold!r}") from None
        if not np.isfinite(self.threshold) or self.threshold <= 0:
            raise ConfigError(f"angular-rate threshold must be positive, got {self.threshold}")
        if int(self.n_consecutive) != self.n_consecutive or self.n_consecutive < 1:
            raise ConfigError(f"n_consecutive must be a positive integer, got {self.n_consecutive!r}")
        self.n_consecutive = int(self.n_consecutive)

    def statistic(self, stream: ImuStream) -> np.ndarray:
        finite = np.isfinite(np.add.reduce(stream.gyro, axis=None))  # fast path
        bad = None if finite else ~np.isfinite(stream.gyro).all(axis=1)
        if bad is not None and bad.any():
            raise DataError(f"stream {stream.name!r}: gyro is not finite", sample=int(np.flatnonzero(bad)[0]))
        return angular_rate_metric(stream.gyro, self.metric)

    def detect(self, stream: ImuStream) -> np.ndarray:
        below = self.statistic(stream) < self.threshold
        return hysteresis(below, self.n_consecutive)

    def run(self, stream: ImuStream):
        super().run(stream)
        self.stance_intervals_ = intervals(self.stance_)
        self.swing_intervals_ = intervals(~self.stance_)
        return self
