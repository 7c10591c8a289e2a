"""What the foot did over a timestamp gap it was not seen in, for the estimators
that bridge gaps (the EKF and the graph, alike).

A gap's motion is *told* by the two samples bounding it when the gap is on the
real clock and their mean rate does not turn the foot far: their mean, held over
the gap, is then the estimate (the trapezoid rule). It is *unknown* when the gap
was joined (longer than ``JOIN_GAP_S``, so its length on the integration clock is
not its own) or when that mean rate would turn the foot past :data:`MAX_GAP_TURN`
(a gap covering most of a swing, whose rotation goes out and back): the
estimators then keep the foot's attitude and velocity over it (no rotation, no
acceleration). Holding a swing's rate over a second invents a turn of several
radians, which a smoother can meet by flipping the heading of the rest of the walk.
"""

from __future__ import annotations

import numpy as np

#: rad; a gap over which the bounding samples' mean rate would turn the foot
#: further than this is unknown (a foot pitches through about ±1 rad in a stride)
MAX_GAP_TURN = 0.5 * np.pi


def unknown_gaps(gyro: np.ndarray, sample, dt, joined) -> np.ndarray:
    """(G,) bool: which of the gaps after samples ``sample`` (``dt`` (G,) their
    intervals on the integration clock, s; ``gyro`` rad/s, raw: a bias is far below
    the rates this tests) have an unknown motion: the ``joined`` ones and those
    whose bounding samples' mean rate turns the foot by more than
    :data:`MAX_GAP_TURN` over the gap."""
    sample = np.asarray(sample, np.int64)
    rate = 0.5 * (gyro[sample] + gyro[sample + 1])
    turn = np.linalg.norm(rate, axis=1) * np.asarray(dt, float)
    return np.asarray(joined, bool) | (turn > MAX_GAP_TURN)


__all__ = ["MAX_GAP_TURN", "unknown_gaps"]
