"""Keyframe selection for the graph smoother, from per-sample stance flags.

A keyframe is a sample whose navigation state (pose, velocity) and biases are
variables of the factor graph. They are placed

* at the first and last sample of every stance (so a stance is bracketed),
* every ``stance_dt`` seconds inside a stance (each gets a zero-velocity factor),
* every ``swing_dt`` seconds (evenly spread) inside each swing,
* at the first and last sample of the recording,
* at the samples given as ``extra`` (the two ends of a bridged timestamp gap, so
  the gap is an interval of its own).

Between two consecutive keyframes the IMU samples are preintegrated into one factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from footnav.data.model import intervals


@dataclass(frozen=True)
class Keyframes:
    """Keyframe layout of one walk.

    Attributes
    ----------
    index: (K,) sorted unique sample indices of the keyframes (first 0, last N-1).
    stance_id: (K,) index into ``stances`` of the stance a keyframe lies in, -1 in swing.
    stances: (S, 2) [start, stop) sample intervals of the stances used.
    """

    index: np.ndarray
    stance_id: np.ndarray
    stances: np.ndarray

    @property
    def n(self) -> int:
        return int(self.index.shape[0])

    @property
    def in_stance(self) -> np.ndarray:
        return self.stance_id >= 0


def _even_points(a: int, b: int, step: int) -> np.ndarray:
    """Sample indices strictly between a and b, spread evenly, at most ``step`` apart."""
    gap = b - a
    if gap <= step:
        return np.zeros(0, dtype=np.int64)
    n = int(np.ceil(gap / step))
    return np.round(a + np.arange(1, n) * gap / n).astype(np.int64)


def select_keyframes(
    t: np.ndarray,
    stance: np.ndarray,
    stance_dt: float = 0.05,
    swing_dt: float = 0.15,
    min_stance_samples: int = 3,
    extra=(),
) -> Keyframes:
    """Keyframes for samples at times ``t`` with stance flags ``stance``, and at
    the sample indices ``extra``.

    Stances shorter than ``min_stance_samples`` are ignored (treated as swing).
    """
    t = np.asarray(t, float)
    n = t.shape[0]
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    st_step = max(1, int(round(stance_dt / dt)))
    sw_step = max(1, int(round(swing_dt / dt)))
    iv = intervals(stance)
    iv = iv[(iv[:, 1] - iv[:, 0]) >= min_stance_samples]
    pts = [np.array([0, n - 1], dtype=np.int64)]
    prev_end = 0
    for s, e in iv:
        last = e - 1
        pts.append(np.array([s, last], dtype=np.int64))
        pts.append(_even_points(s, last, st_step))
        pts.append(_even_points(prev_end, s, sw_step))
        prev_end = last
    pts.append(_even_points(prev_end, n - 1, sw_step))
    pts.append(np.asarray(extra, dtype=np.int64).reshape(-1))
    index = np.unique(np.concatenate(pts))
    # stance id per keyframe
    stance_id = np.full(index.shape[0], -1, dtype=np.int64)
    if len(iv):
        pos = np.searchsorted(iv[:, 0], index, side="right") - 1
        ok = (pos >= 0) & (index < iv[np.clip(pos, 0, None), 1])
        stance_id[ok] = pos[ok]
    return Keyframes(index=index, stance_id=stance_id, stances=iv)
