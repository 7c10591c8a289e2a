"""Zero-velocity (stance) detectors share one interface.

A detector is an :class:`~footnav.base.Algorithm` with :meth:`detect`: an
:class:`~footnav.data.model.ImuStream` in, per-sample stance flags out. After
:meth:`run`, ``stance_`` holds the flags and ``metric_`` the test statistic (in the
detector's documented unit), so plots can show both.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from footnav.base import Algorithm
from footnav.data.model import ImuStream, intervals


class ZeroVelocityDetector(Algorithm):
    name: ClassVar[str] = ""

    def statistic(self, stream: ImuStream) -> np.ndarray:  # pragma: no cover - abstract
        """(N,) per-sample test statistic."""
        raise NotImplementedError

    def detect(self, stream: ImuStream) -> np.ndarray:  # pragma: no cover - abstract
        """(N,) bool, True in stance."""
        raise NotImplementedError

    def applied_threshold(self, stream: ImuStream):
        """The threshold :meth:`detect` compares the statistic with on ``stream``:
        ``threshold`` for most detectors, None for those without one; a detector
        that adapts it to the recording returns the adapted value."""
        return getattr(self, "threshold", None)

    def prepare(self, recording) -> "ZeroVelocityDetector":
        """A detector ready for ``recording``'s primary stream. Most detectors need
        nothing and return ``self``; one that uses the recording's labels (``labels``)
        returns a copy bound to them. Estimators call this before :meth:`detect`."""
        return self

    def run(self, stream: ImuStream):
        self.metric_ = self.statistic(stream)
        self.stance_ = self.detect(stream)
        return self

__all__ = ["ZeroVelocityDetector", "intervals"]
