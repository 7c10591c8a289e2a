"""Gyro samples beyond what the device reports faithfully: a looser rotation model there.

Near its range a MEMS gyro stops reporting the rate: the output flattens (a hard
clip) or piles up below the extreme (pyshoe-vicon's 3DM-GX3-25, which piles up near
−8.9 rad/s on y and tops out at 9.2-9.8 rad/s). A swing's peak pitch rate reaches
it, and the rotation lost there has a heading part whenever the foot is rolled or
yawed. Nothing observes heading at the next stance, so the path bends stride by
stride: on pyshoe-vicon the graph's heading error grows by a median 0.16 °/s on
the 20 trials with 10 or more samples beyond 9 rad/s, against −0.01 °/s on the 9
trials without.

The tilt part of the lost rotation is observable (gravity at the next stance).
When the IMU factor of each keyframe interval that holds such a sample lets the
rotation about *that sensor axis* be off (its gyro density × ``scale``, the other
axes as before), the smoother finds the rotation that restores the tilt, and with it
the heading part, since both are the same rotation about the same axis. An
isotropic loosening cannot do this: its cheapest correction is a pure tilt.

Measured on pyshoe-vicon (40 trials, pyshoe-style median / mean / ATE median, m),
trust limit × scale, against 0.0524 / 0.093 / 0.0647 without:

=========  ======================  ======================  ======================  ======================
limit      scale 10                scale 30                scale 50                scale 100
=========  ======================  ======================  ======================  ======================
7.0 rad/s  0.0517 / 0.088 / 0.062  0.0496 / 0.086 / 0.061  0.0465 / 0.075 / 0.062  0.0449 / 0.078 / 0.062
8.0 rad/s  0.0517 / 0.089 / 0.061  0.0483 / 0.082 / 0.060  0.0451 / 0.073 / 0.061  0.0455 / 0.071 / 0.062
8.5 rad/s  0.0513 / 0.088 / 0.061  0.0463 / 0.078 / 0.060  0.0442 / 0.066 / 0.060  0.0431 / 0.066 / 0.060
9.0 rad/s  0.0512 / 0.087 / 0.061  0.0459 / 0.072 / 0.060  0.0431 / 0.067 / 0.060  0.0437 / 0.072 / 0.060
9.2 rad/s  0.0524 / 0.089 / 0.064  0.0508 / 0.085 / 0.065  0.0471 / 0.086 / 0.065  0.0461 / 0.088 / 0.065
=========  ======================  ======================  ======================  ======================

The default (9 rad/s, × 50) was chosen on these trials. Chosen on a random half and
scored on the other half, it gives a held-out median of 0.0440 m (200 halvings,
5-95 %: 0.0431-0.0463 m). Trials without a sample beyond the limit are unchanged.
A rate-proportional model instead (density² + (s·Δθ)²/T on every interval, a
scale-factor error) did not help (s = 1 %: 0.0494 m but ATE 0.068 m; llio-own
worse). llio-own's 3DM-GX5-25 clips hard at 8.55 rad/s, and loosening there made
its walks worse (limit 8.5, scale 30: exp 38 0.92 → 3.06 m, exp 35 0.27 → 0.27 m,
exp 43 1.31 → 1.03 m), so that sensor model has no trust limit and its walks are
unchanged.
"""

from __future__ import annotations

import numpy as np


def axes_beyond(gyro: np.ndarray, kf: np.ndarray, limit: float) -> np.ndarray:
    """(K-1, 3) bool: keyframe interval ``[kf[i], kf[i+1])`` holds a sample whose
    rate on that axis exceeds ``limit`` (rad/s) in magnitude."""
    beyond = np.abs(np.asarray(gyro, float)) > limit
    count = np.concatenate([np.zeros((1, 3), np.int64), np.cumsum(beyond, axis=0)])
    kf = np.asarray(kf, np.int64)
    return (count[kf[1:]] - count[kf[:-1]]) > 0


def array_axes_beyond(gyros, rotations, kf: np.ndarray, limit: float) -> list[np.ndarray]:
    """Per array member, (K-1, 3) bool: the interval holds a sample beyond ``limit``
    on that sensor axis *in any member* (each member's axes carried into the others'
    frames by the mountings ``rotations``, sensor → body, to the nearest axis).

    Co-located units clip together: a member whose scale factor keeps it just under
    the limit still saw the same foot swing, and left tight it would overrule the
    loosened members with the rotation the clipping lost."""
    own = [axes_beyond(g, kf, limit) for g in gyros]
    out = []
    for Ru in rotations:
        acc = np.zeros_like(own[0])
        for Rv, ax in zip(rotations, own):
            M = np.abs(np.asarray(Ru).T @ np.asarray(Rv))  # v's sensor axes in u's sensor frame
            to = np.argmax(M, axis=0)  # v axis j → u axis to[j]
            for j in range(3):
                acc[:, to[j]] |= ax[:, j]
        out.append(acc)
    return out


def loosen_beyond_limit(pims: list, gyro: np.ndarray, kf: np.ndarray, limit: float, scale: float, preintegrate_with,
                        axes: np.ndarray | None = None) -> int:
    """Replace, in place, the preintegrated measurement of every interval that holds
    a sample beyond ``limit`` (or flagged in ``axes``, (K-1, 3), when given: an
    array's joint flags, :func:`array_axes_beyond`) by one whose gyro density on the
    affected axes is multiplied by ``scale``; ``preintegrate_with(axis_scale, i)``
    preintegrates interval ``i`` with that (3,) density multiplier. Returns how many
    intervals were loosened."""
    axes = axes_beyond(gyro, kf, limit) if axes is None else axes
    hit = np.flatnonzero(axes.any(axis=1))
    for i in hit:
        pims[i] = preintegrate_with(np.where(axes[i], scale, 1.0), int(i))
    return len(hit)


__all__ = ["array_axes_beyond", "axes_beyond", "loosen_beyond_limit"]
