"""Gyro samples beyond what the device reports faithfully: a looser rotation model there.

Near its range a MEMS gyro stops reporting the rate: the output flattens (a hard
clip) or piles up below the extreme. A swing's peak pitch rate reaches it, and the
rotation lost there has a heading part whenever the foot is rolled or yawed.
Nothing observes heading at the next stance, so the path bends stride by stride.

The tilt part of the lost rotation is observable (gravity at the next stance).
When the IMU factor of each keyframe interval that holds such a sample lets the
rotation about *that sensor axis* be off (its gyro density × ``scale``, the other
axes as before), the smoother finds the rotation that restores the tilt, and with it
the heading part, since both are the same rotation about the same axis. An
isotropic loosening cannot do this: its cheapest correction is a pure tilt.

Which samples are beyond the limit is the stance pipeline's trust mask
(:meth:`footnav.detectors.stance_pipeline.StancePipeline.trust_mask`); the limit
and scale defaults and the grid they were chosen from are in
docs/results/graph-smoother.md.
"""

from __future__ import annotations

import numpy as np


def axes_beyond(gyro: np.ndarray, kf: np.ndarray, limit: float) -> np.ndarray:
    """(K-1, 3) bool: keyframe interval ``[kf[i], kf[i+1])`` holds a sample whose
    rate on that axis exceeds ``limit`` (rad/s) in magnitude."""
    return axes_flagged(np.abs(np.asarray(gyro, float)) > limit, kf)


def axes_flagged(mask: np.ndarray, kf: np.ndarray) -> np.ndarray:
    """(K-1, 3) bool: keyframe interval ``[kf[i], kf[i+1])`` holds a sample flagged
    on that axis in the (N, 3) ``mask``."""
    beyond = np.asarray(mask, bool)
    count = np.concatenate([np.zeros((1, 3), np.int64), np.cumsum(beyond, axis=0)])
    kf = np.asarray(kf, np.int64)
    return (count[kf[1:]] - count[kf[:-1]]) > 0


def loosen_beyond_limit(pims: list, gyro: np.ndarray, kf: np.ndarray, limit: float, scale: float, preintegrate_with) -> int:
    """:func:`loosen_flagged` with the samples beyond ``limit`` (rad/s) flagged."""
    return loosen_flagged(pims, np.abs(np.asarray(gyro, float)) > limit, kf, scale, preintegrate_with)


def loosen_flagged(pims: list, mask: np.ndarray, kf: np.ndarray, scale: float, preintegrate_with) -> int:
    """Replace, in place, the preintegrated measurement of every interval that holds
    a sample flagged in ``mask`` ((N, 3) bool) by one whose gyro density on the
    flagged axes is multiplied by ``scale``; ``preintegrate_with(axis_scale, i)``
    preintegrates interval ``i`` with that (3,) density multiplier. Returns how many
    intervals were loosened."""
    axes = axes_flagged(mask, kf)
    hit = np.flatnonzero(axes.any(axis=1))
    for i in hit:
        pims[i] = preintegrate_with(np.where(axes[i], scale, 1.0), int(i))
    return len(hit)


__all__ = ["axes_beyond", "axes_flagged", "loosen_beyond_limit", "loosen_flagged"]
