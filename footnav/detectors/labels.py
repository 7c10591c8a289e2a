"""Pseudo-detectors that replay stance flags: labels stored with a recording, or
flags computed elsewhere (:class:`GivenStance`).

``LabelDetector(label="vicon_opt")`` uses ``recording.truth.zero_velocity[label]``
(pyshoe-vicon carries ``vicon_opt``, ``shoe_opt``, ... the authors' optimal labels),
so a filter can run on reference stances: the detector-independent part of its
error. Estimators call :meth:`prepare` with the recording first, which returns a
copy bound to the labels; :meth:`detect` then checks the stream length.

Statistic: 0 in a labelled stance, 1 elsewhere (dimensionless); stance where it is
below ``threshold`` (default 0.5), so ``--threshold`` has no useful effect here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.data.model import ImuStream
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, DataError


@dataclass
class _ReplayedFlags(ZeroVelocityDetector):
    """Stance flags bound before :meth:`detect` (by a subclass), checked against
    the stream's length. Statistic: 0 in stance, 1 elsewhere; stance below
    ``threshold`` (0.5)."""

    threshold: float = 0.5
    _flags: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    _source: str = field(default="", init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = self.threshold
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 < t <= 1:
            raise ConfigError(f"{self.name}: threshold is on the 0/1 statistic and must be in (0, 1], got {t!r}")

    def _unbound(self) -> str:  # pragma: no cover - each subclass says how to bind
        raise NotImplementedError

    def _what(self) -> str:  # pragma: no cover
        raise NotImplementedError

    def _checked_flags(self, stream: ImuStream) -> np.ndarray:
        if self._flags is None:
            raise ConfigError(self._unbound())
        if self._flags.shape[0] != stream.n_samples:
            raise DataError(
                f"{self._what()} have {self._flags.shape[0]} samples, stream {stream.name!r} has {stream.n_samples}",
                path=self._source or None,
            )
        return self._flags

    def statistic(self, stream: ImuStream) -> np.ndarray:
        return np.where(self._checked_flags(stream), 0.0, 1.0)

    def detect(self, stream: ImuStream) -> np.ndarray:
        return self.statistic(stream) < self.threshold


@dataclass
class LabelDetector(_ReplayedFlags):
    """Stance flags from ``recording.truth.zero_velocity[label]``.

    Parameters
    ----------
    label: name of the label set (``"vicon_opt"``, ``"shoe_opt"``, ``"truth"``...).
    threshold: on the 0/1 statistic; default 0.5.
    """

    name: ClassVar[str] = "labels"
    label: str = "vicon_opt"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.label, str) or not self.label:
            raise ConfigError(f"labels: label must be the name of a label set, got {self.label!r}")

    def prepare(self, recording) -> "LabelDetector":
        truth = recording.truth
        available = sorted(truth.zero_velocity) if truth is not None else []
        if self.label not in available:
            raise ConfigError(
                f"labels: recording {recording.name!r} has no zero-velocity labels {self.label!r}; "
                f"available: {', '.join(available) or 'none'}"
            )
        bound = copy.copy(self)
        bound._flags = np.asarray(truth.zero_velocity[self.label], bool)
        bound._source = recording.source.path or recording.name
        return bound

    def _unbound(self) -> str:
        return "labels: no labels bound; call prepare(recording) first (estimators do)"

    def _what(self) -> str:
        return f"labels {self.label!r}"


@dataclass
class GivenStance(_ReplayedFlags):
    """Stance flags computed elsewhere, replayed: ``GivenStance.of(flags)``.

    The graph smoother's stance selection re-solves a walk with candidate flags
    through it. The flags are a result, not a parameter (``get_params`` leaves them
    out, so a trajectory's settings stay small); :meth:`detect` checks the length.
    Statistic: 0 in stance, 1 elsewhere; ``threshold`` 0.5.
    """

    name: ClassVar[str] = "given"

    @classmethod
    def of(cls, flags) -> "GivenStance":
        det = cls()
        det._flags = np.asarray(flags, bool).copy()
        return det

    def _unbound(self) -> str:
        return "given: no flags; build it with GivenStance.of(flags)"

    def _what(self) -> str:
        return "given stance flags"


__all__ = ["GivenStance", "LabelDetector"]
