"""The stance pipeline: everything between a recording and the stance flags an
estimator trusts, as one component the filter and the smoother share.

Steps, each switched off by ``None``/``0``/``False``:

1. **desaturation** (:class:`~footnav.preprocessing.GyroDesaturation`): restore gyro
   peaks clipped at the sensor's range, on every stream, before anything else;
2. **detection**: a nested :class:`~footnav.detectors.base.ZeroVelocityDetector`;
3. **gap fill** (:func:`fill_missed_stances`): look again, with raised thresholds,
   inside swings much longer than the typical one (missed stances at a run);
4. **merging** (:func:`merge_short_swings`): swings shorter than ``merge_swing``
   seconds between two stances become stance (chatter inside a rolling stance);
5. **trust limit** (:func:`beyond_trust_limit`): a per-sample, per-axis mask of gyro
   samples beyond the rate the device reports faithfully. The graph loosens the
   rotation of the IMU factors over those samples; a filter inflates its gyro
   process noise there by the same ``trust_scale`` (a density multiplier);
6. **rejection** (:class:`StanceRejection`): after an estimate, stance samples whose
   estimated velocity contradicts zero by more than ``sigma`` standard deviations
   lose their zero-velocity update, except the last one of a stance that keeps
   two swings from joining into one far longer than usual (:func:`protect_stances`).
   The smoother applies it between solves on each ZUPT's solved speed over its σ;
   a filter's equivalent is an innovation gate on the ZUPT, ``νᵀ S⁻¹ ν >``
   :meth:`StanceRejection.chi2_gate` (3 degrees of freedom).

Interface for an estimator::

    pipe = StancePipeline(...).prepare(recording, sensor)   # bound copy
    recording = pipe.desaturate(recording)                   # step 1
    result = pipe.run(recording.primary)                     # steps 2-5
    result.stance_, result.trust_mask_, result.notes_
    pipe.rejection                                           # step 6, or None
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass
from typing import ClassVar

from footnav.base import Algorithm
from footnav.data.model import intervals
from footnav.errors import ConfigError


def inner_swings(stance: np.ndarray) -> np.ndarray:
    """(G, 2) sample intervals of the swings between two stances (not the
    samples before the first stance or after the last)."""
    gaps = intervals(~np.asarray(stance, bool))
    return gaps[(gaps[:, 0] > 0) & (gaps[:, 1] < len(stance))]


def fill_missed_stances(stance: np.ndarray, statistic: np.ndarray, threshold: float, gap_ratio: float,
                        factor: float = 10.0, rounds: int = 2, max_fraction: float = 0.5) -> np.ndarray:
    """Look again, with a ``factor`` × higher threshold, inside every swing longer
    than ``gap_ratio`` × the median swing: at a run the busy, short stances stay
    above a threshold that suits walking, and a missed stance shows as a swing of
    two strides. Repeated ``rounds`` times (×factor each). ``gap_ratio <= 0`` off.

    A swing whose samples would turn to stance for more than ``max_fraction`` of
    its length is left alone: a missed stance at a run is a short dip between two
    bursts, whereas a slow movement (crawling, shuffling, a foot dragged) keeps
    the statistic low throughout, and filling it would call the whole movement a
    stance (docs/results/stance-pipeline.md)."""
    stance = np.asarray(stance, bool).copy()
    if gap_ratio <= 0 or not stance.any():
        return stance
    stat = np.asarray(statistic, float)
    thr = float(threshold)
    for _ in range(rounds):
        thr *= factor
        inner = inner_swings(stance)
        if len(inner) < 3:
            break
        lengths = inner[:, 1] - inner[:, 0]
        long = inner[lengths > gap_ratio * np.median(lengths)]
        if not len(long):
            break
        for s, e in long:
            candidate = stat[s:e] < thr
            if candidate.mean() <= max_fraction:
                stance[s:e] |= candidate
    return stance


def merge_short_swings(stance: np.ndarray, max_gap: int) -> np.ndarray:
    """``stance`` with every swing of fewer than ``max_gap`` samples between two
    stances turned into stance."""
    out = np.asarray(stance, bool).copy()
    if max_gap <= 0:
        return out
    inner = inner_swings(out)
    for a, b in inner[inner[:, 1] - inner[:, 0] < max_gap]:
        out[a:b] = True
    return out


def typical_swing(stances: np.ndarray) -> float:
    """Length-weighted median of the swings between ``stances`` ((S, 2) sample
    intervals), samples: the swing a typical swing *sample* is in, so a few
    fragments of stance chattering inside a slow movement do not make it short."""
    lengths = np.sort(stances[1:, 0] - stances[:-1, 1])
    if not len(lengths):
        return 0.0
    c = np.cumsum(lengths)
    return float(lengths[np.searchsorted(c, c[-1] / 2)])


def protect_stances(drop, active, normalised_speed, stance_id: np.ndarray, stances: np.ndarray, ratio: float) -> list:
    """The zero-velocity updates ``drop`` minus those that keep a stance alive.

    Rejection drops the updates whose estimated speed is improbable. When it would
    drop *every* remaining update of a stance whose two neighbouring swings would
    then form one swing longer than ``ratio`` × :func:`typical_swing`, the stance is
    real but moving (a run's brief, rolling stance; the first estimate distorted it
    because a stride nearby was poorly constrained): its most consistent update,
    the lowest ``normalised_speed`` (speed over σ, by update), is kept. A false
    stance inside a swing splits that swing, so dropping it leaves a swing of
    ordinary length and it is dropped as before. ``ratio <= 0`` keeps ``drop``.

    ``drop``, ``active``: identifiers of updates (the graph's keyframe positions, a
    filter's sample indices) to drop and still in use; ``stance_id``: indexable by
    identifier, the stance (row of ``stances``) each belongs to, -1 in swing;
    ``stances``: (S, 2) sample intervals.
    """
    if ratio <= 0 or not len(drop) or len(stances) < 3:
        return list(drop)
    limit = ratio * typical_swing(stances)
    dropped = set(drop)
    keep = set()
    for sid in sorted({int(stance_id[k]) for k in drop}):
        if sid <= 0 or sid >= len(stances) - 1:
            continue  # the first and last stances have a swing on one side only
        members = [k for k in active if stance_id[k] == sid]
        if not all(k in dropped for k in members):
            continue
        if stances[sid + 1, 0] - stances[sid - 1, 1] > limit:
            keep.add(min(members, key=lambda k: normalised_speed[k]))
    return [k for k in drop if k not in keep]


@dataclass
class StanceRejection(Algorithm):
    """Rejection of stances the motion contradicts (module docstring, step 6).

    Parameters
    ----------
    sigma: a zero-velocity update whose estimated speed exceeds this many of its
        σ is dropped (4: a 4σ speed is improbable for a foot at rest, while the
        rolling part of a real stance stays below it).
    rounds: the smoother re-solves and re-tests at most this many times.
    keep_ratio: a stance that would lose every update keeps its most consistent
        one when its neighbouring swings would otherwise join into one longer than
        this multiple of the typical swing (:func:`protect_stances`; 0 disables:
        a run's brief stances are real, and a double stride is unconstrained).
    """

    name: ClassVar[str] = "stance-rejection"
    sigma: float = 4.0
    rounds: int = 1
    keep_ratio: float = 2.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise ConfigError(f"{self.name}: sigma must be > 0 (None turns rejection off), got {self.sigma!r}")
        if isinstance(self.rounds, bool) or int(self.rounds) != self.rounds or self.rounds < 1:
            raise ConfigError(f"{self.name}: rounds must be an integer >= 1, got {self.rounds!r}")
        if not self.keep_ratio >= 0:
            raise ConfigError(f"{self.name}: keep_ratio must be >= 0, got {self.keep_ratio!r}")

    def chi2_gate(self) -> float:
        """The equivalent gate on a 3-D innovation's ``νᵀ S⁻¹ ν`` (σ²)."""
        return float(self.sigma) ** 2

    def select(self, normalised_speed, active, stance_id: np.ndarray, stances: np.ndarray) -> list:
        """The updates in ``active`` to drop: speed over σ (``normalised_speed``,
        by identifier) above ``sigma``, minus those that keep a stance alive."""
        drop = [k for k in active if normalised_speed[k] > self.sigma]
        return protect_stances(drop, active, normalised_speed, stance_id, stances, self.keep_ratio)
