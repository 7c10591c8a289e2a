"""Timestamp gaps cut into a walk.

:func:`gaps_in_stance` removes samples inside long true stances: the foot is still
there, so an estimator that bridges the gap (footnav's EKF joins or bridges gaps
longer than its limit) has an exactly known interval to bridge. Used by the EKF's
timing test and by ``benchmarks/ekf_timing.py``. :func:`drop_samples` cuts any
stretch out of a recording, real or simulated, truth included (a logger that lost
samples mid-swing: ``benchmarks/graph_gaps.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from footnav.data.model import Recording, intervals
from footnav.errors import DataError

#: s after a stance's first sample where a gap starts; s of stance kept beyond the longest gap
GAP_OFFSET_S = 0.1
GAP_MARGIN_S = 0.2


def gaps_in_stance(rec: Recording, seconds=(0.12, 0.2), label: str = "truth") -> Recording:
    """``rec`` with one gap of each of ``seconds`` (s) cut into walking stances of
    ``rec.truth.zero_velocity[label]`` (not the rest at either end), at one and two
    thirds of the walk, each ``GAP_OFFSET_S`` after the stance starts; the truth
    positions and labels are cut with the samples."""
    if rec.truth is None or label not in rec.truth.zero_velocity:
        raise DataError(f"gaps_in_stance needs the recording's true stance labels {label!r}")
    zv = rec.truth.zero_velocity[label]
    t = rec.primary.t
    keep = np.ones(len(t), bool)
    longest = max(seconds)
    long = [a for a, b in intervals(zv)[1:-1] if t[b - 1] - t[a] > longest + GAP_MARGIN_S]
    if len(long) < len(seconds):
        raise DataError(f"the walk has {len(long)} stance(s) longer than {longest + GAP_MARGIN_S:.2f} s, "
                        f"{len(seconds)} needed for the gaps")
    starts = [long[(i + 1) * len(long) // (len(seconds) + 1)] for i in range(len(seconds))]
    for a, dur in zip(starts, seconds):
        keep &= ~((t > t[a] + GAP_OFFSET_S) & (t < t[a] + GAP_OFFSET_S + dur))
    s = rec.primary
    stream = dataclasses.replace(s, t=s.t[keep], gyro=s.gyro[keep], accel=s.accel[keep],
                                 mag=None if s.mag is None else s.mag[keep])
    truth = dataclasses.replace(rec.truth, position=rec.truth.position[keep], position_t=rec.truth.position_t[keep],
                                zero_velocity={label: zv[keep]}, step_events=None)
    return dataclasses.replace(rec, streams=(stream,), truth=truth)


def drop_samples(rec: Recording, start: int, stop: int, shift_s: float = 0.0) -> Recording:
    """``rec`` without the primary stream's samples ``start..stop-1`` and with the
    stamps from ``stop`` on ``shift_s`` s later (a clock jump beside the loss). The
    truth loses the same samples when it is per sample (its positions, stance
    labels, validity); footprints on lost samples are dropped and the others
    re-indexed; step events are dropped (they would straddle the gap). Truth
    positions on their own clock keep their samples, those from ``stop`` on shifted."""
    if len(rec.streams) != 1:
        raise DataError(f"drop_samples takes a single-stream recording, got {len(rec.streams)} streams")
    s = rec.primary
    n = s.n_samples
    if not 0 < start < stop < n:
        raise DataError(f"drop_samples needs 0 < start < stop < {n}, got {start}, {stop}")
    keep = np.ones(n, bool)
    keep[start:stop] = False
    t = s.t.copy()
    t[stop:] += shift_s
    stream = dataclasses.replace(s, t=t[keep], gyro=s.gyro[keep], accel=s.accel[keep],
                                 mag=None if s.mag is None else s.mag[keep])
    truth = rec.truth
    if truth is not None:
        changes = {"step_events": None, "zero_velocity": {k: v[keep] for k, v in truth.zero_velocity.items()}}
        if truth.position is not None and len(truth.position) == n:
            changes.update(position=truth.position[keep], position_t=t[keep])
            if truth.position_valid is not None:
                changes["position_valid"] = truth.position_valid[keep]
        elif truth.position is not None:  # on its own clock: shifted with the samples after the loss
            changes["position_t"] = np.where(truth.position_t >= s.t[stop], truth.position_t + shift_s, truth.position_t)
        if truth.footprint_indices is not None:
            fi = np.asarray(truth.footprint_indices, np.int64)
            ok = keep[fi]
            changes.update(footprint_indices=(np.cumsum(keep) - 1)[fi[ok]], footprints=truth.footprints[ok])
        truth = dataclasses.replace(truth, **changes)
    return dataclasses.replace(rec, streams=(stream,), truth=truth)


__all__ = ["drop_samples", "gaps_in_stance"]
