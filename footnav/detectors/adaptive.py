"""SHOE with a threshold that follows the recording's motion.

One SHOE threshold cannot serve a walk and a crawl. The statistic of a stance is
about the same in both (sensor noise, 1e4-1e6), but a swing's is not: ~1e10 in a
walk or a run, ~1e8 in a crawl or a shuffle. A walking threshold (1e8) then calls
most of a crawl a stance (docs/results/stance-pipeline.md).

:class:`AdaptiveSHOE` measures the swing level as the ``percentile`` (90th) of
log10 of the statistic and sets the threshold ``margin`` decades below it, but
never above ``threshold`` (the walking value): ``γ = min(threshold, 10^(P90 −
margin))``, and never below ``floor`` (1e5, under every stance level seen; a
recording at rest has no swing level). When ``γ`` comes out above ``snap`` ×
``threshold``, the motion is a walk after all and ``γ = threshold`` exactly, so brisk recordings keep the
walking threshold unchanged. :meth:`applied_threshold` gives the value used; an
estimator that re-detects with raised thresholds at a run (the graph smoother's
gap fill) leaves a lowered one alone.

Defaults: ``margin`` 2.2 decades and ``snap`` 0.3, chosen by two-fold
cross-validation over one dataset's trials, with the constraint that brisk walks
keep the walking threshold (larger margins lower it there too); the figures, and
that the choice is single-dataset, are in docs/results/stance-pipeline.md. A
leave-one-dataset-out check with the graph smoother over four datasets keeps
both 2.2 and the walking threshold (docs/results/graph-defaults.md).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.data.model import ImuStream
from footnav.detectors.inertial import SHOE
from footnav.errors import ConfigError


@dataclass
class AdaptiveSHOE(SHOE):
    """SHOE whose threshold is lowered for gentle motion (module docstring).

    Parameters (besides SHOE's): ``threshold`` is the walking threshold and the
    upper bound; ``margin`` decades below the statistic's ``percentile``;
    ``snap``: a computed threshold above ``snap × threshold`` becomes
    ``threshold``; ``floor``: the lowest threshold (a recording that never moves
    has no swing level to follow). After :meth:`run`, ``threshold_`` is the value
    applied.
    """

    name: ClassVar[str] = "shoe-adaptive"
    margin: float = 2.2
    percentile: float = 90.0
    snap: float = 0.3
    floor: float = 1e5
    fixed_sensors: tuple = ()
    _fixed: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.margin) and self.margin > 0):
            raise ConfigError(f"shoe-adaptive: margin must be a positive number of decades, got {self.margin!r}")
        if not 0 < self.percentile < 100:
            raise ConfigError(f"shoe-adaptive: percentile must be in (0, 100), got {self.percentile!r}")
        if not 0 < self.snap <= 1:
            raise ConfigError(f"shoe-adaptive: snap must be in (0, 1], got {self.snap!r}")
        if not 0 < self.floor <= self.threshold:
            raise ConfigError(f"shoe-adaptive: floor must be in (0, threshold], got {self.floor!r}")
        if not isinstance(self.fixed_sensors, (list, tuple)) or not all(isinstance(x, str) for x in self.fixed_sensors):
            raise ConfigError(f"shoe-adaptive: fixed_sensors must be a list of sensor model names, got {self.fixed_sensors!r}")
        self.fixed_sensors = tuple(self.fixed_sensors)

    def prepare(self, recording) -> "AdaptiveSHOE":
        """A copy for ``recording``: one whose sensor model (``metadata["sensor_model"]``)
        is in ``fixed_sensors`` keeps ``threshold`` without adapting."""
        bound = copy.copy(self)
        bound._fixed = str(recording.metadata.get("sensor_model", "")) in self.fixed_sensors
        return bound

    def statistic(self, stream: ImuStream) -> np.ndarray:
        """SHOE's statistic, computed once per stream: :meth:`detect`,
        :meth:`applied_threshold` and an estimator's gap fill all need it. The
        cache holds the last stream's arrays (by identity) and the SHOE settings;
        the returned array is read-only."""
        key = (self.window, self.mode, self.accel_sigma, self.gyro_sigma, self.gravity)
        cache = self.__dict__.get("_statistic_cache")
        if cache is not None and cache[0] is stream.gyro and cache[1] is stream.accel and cache[2] == key:
            return cache[3]
        stat = super().statistic(stream)
        stat.flags.writeable = False
        self._statistic_cache = (stream.gyro, stream.accel, key, stat)
        return stat

    def __getstate__(self):
        # copies and pickles (clone, Dask) carry the settings, not the cache
        state = dict(self.__dict__)
        state.pop("_statistic_cache", None)
        return state

    def threshold_for(self, statistic: np.ndarray) -> float:
        """The threshold applied to a recording with this statistic."""
        if self._fixed:
            return float(self.threshold)
        level = float(np.percentile(np.log10(np.maximum(np.asarray(statistic, float), 1.0)), self.percentile))
        gamma = min(float(self.threshold), 10.0 ** (level - self.margin))
        return float(self.threshold) if gamma >= self.snap * self.threshold else max(gamma, float(self.floor))

    def applied_threshold(self, stream: ImuStream) -> float:
        return self.threshold_for(self.statistic(stream))

    def detect(self, stream: ImuStream) -> np.ndarray:
        stat = self.statistic(stream)
        return stat < self.threshold_for(stat)

    def run(self, stream: ImuStream):
        super().run(stream)
        self.threshold_ = self.threshold_for(self.metric_)
        return self


__all__ = ["AdaptiveSHOE"]
