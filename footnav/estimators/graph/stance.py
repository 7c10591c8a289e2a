"""The smoother's own stance model: how much to trust each zero-velocity keyframe.

Detected stances (even a detector's optimal labels) include real foot motion: the
foot rolls over heel and toe, and at a run it barely stops. Tight zero-velocity and
no-rotation factors over such samples distort a smoother (a filter tolerates them
because it forgets). So:

* **ZUPT sigma** per stance keyframe grows with the local angular rate, as a point
  on a foot rolling about a contact ``lever`` metres away moves at ``lever·|ω|``:
  ``σ_v = sqrt(σ_0² + (lever·|ω̄|)²)`` with ``|ω̄|`` the mean gyro norm over
  ``±half_window`` samples; the factor is Huber-robust (outliers count linearly).
* **No motion** (identity ``BetweenFactorPose3``) only over the longest run of
  *still* keyframes of a stance: mean gyro norm below ``still_gyro`` rad/s and
  specific-force norm within ``still_accel`` m/s² of gravity.

Which stance flags to trust at all (gap fill, rejection of contradicted stances)
is the shared stance pipeline's job (:mod:`footnav.detectors.stance_pipeline`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from footnav.detectors.stance_pipeline import moving_mean, still_samples
from footnav.estimators.graph.keyframes import Keyframes


@dataclass(frozen=True)
class StanceModel:
    zupt_sigma: np.ndarray  # (K,) σ_v of each keyframe's ZUPT, nan in swing
    still_pairs: np.ndarray  # (P, 2) keyframe positions (into Keyframes.index) joined by no-motion
    still: np.ndarray  # (K,) bool, keyframe counts as still


def stance_model(
    kfs: Keyframes,
    gyro: np.ndarray,
    accel: np.ndarray,
    gravity: float,
    sigma0: float,
    lever: float,
    still_gyro: float,
    still_accel: float,
    half_window: int,
) -> StanceModel:
    idx = kfs.index
    sig = np.full(kfs.n, np.nan)
    ins = kfs.in_stance
    if lever:
        wn = moving_mean(np.linalg.norm(gyro, axis=1), half_window)
        sig[ins] = np.sqrt(sigma0**2 + (lever * wn[idx[ins]]) ** 2)
    else:
        sig[ins] = sigma0
    still = ins & still_samples(gyro, accel, gravity, still_gyro, still_accel, half_window)[idx]
    pairs = []
    for sid in range(len(kfs.stances)):
        pos = np.flatnonzero(kfs.stance_id == sid)
        if len(pos) < 2:
            continue
        flags = still[pos]
        # longest run of consecutive still keyframes
        best, best_len, run_start = None, 0, None
        for j, f in enumerate(np.append(flags, False)):
            if f and run_start is None:
                run_start = j
            elif not f and run_start is not None:
                if j - run_start > best_len:
                    best, best_len = (run_start, j - 1), j - run_start
                run_start = None
        if best is not None and best_len >= 2:
            pairs.append((pos[best[0]], pos[best[1]]))
    return StanceModel(zupt_sigma=sig, still_pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2), still=still)
