"""Relative orientation of array members from their gyros (no bracket drawing needed).

All units on one rigid bracket see the same angular velocity, each in its own
frame: ``ω_ref = R_i ω_i + (b_ref − R_i b_i) + noise`` (lever arms do not enter
angular rate). ``R_i`` (sensor ``i`` → reference sensor) is the least-squares
rotation of Wahba's problem, solved with the SVD (Kabsch):

    H = Σ_k w_k ω_i,k ω_ref,kᵀ,   H = U S Vᵀ,   R_i = V diag(1, 1, det(V Uᵀ)) Uᵀ.

The relative bias is re-estimated as the mean residual and the rotation solved
again on bias-corrected vectors (``iterations`` times). Only samples where the
reference turns faster than ``min_rate`` rad/s are used (where the bias matters
least and the geometry is well conditioned). The streams must share one time base
(align them first with :mod:`footnav.arrays.align`).

Results: ``rotations_`` (quaternions sensor i → reference sensor), ``mountings_``
(sensor i → body: the reference's mounting composed with ``rotations_``),
``residual_rad_s_`` RMS residual per unit, ``condition_`` the ratio of the
smallest to largest singular value of ``H`` (near 0: motion about one axis only,
the rotation about that axis is poorly determined).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from footnav.arrays.fusion import require_common_time_base
from footnav.base import Algorithm
from footnav.data.model import Recording
from footnav.errors import DataError
from footnav.rotations import matrix_to_quat, quat_multiply


def kabsch(a: np.ndarray, b: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Rotation R minimising Σ w ‖b − R a‖² for (N, 3) ``a``, ``b``."""
    w = np.ones(len(a)) if w is None else np.asarray(w, float)
    H = (a * w[:, None]).T @ b
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


@dataclass
class RelativeCalibration(Algorithm):
    """Estimate each member's orientation relative to the reference (first) stream."""

    min_rate: float = 0.5
    iterations: int = 3

    def fit(self, recording: Recording) -> "RelativeCalibration":
        require_common_time_base(recording)
        ref = recording.primary.gyro
        use = np.linalg.norm(ref, axis=1) > self.min_rate
        if use.sum() < 10:
            raise DataError(f"only {int(use.sum())} samples turn faster than {self.min_rate} rad/s: "
                            "cannot calibrate the array's orientation", path=recording.source.path or None)
        rots, mounts, resid, cond, bias = [], [], [], [], []
        for s in recording.streams:
            b = np.zeros(3)
            for _ in range(max(1, self.iterations)):
                R = kabsch(s.gyro[use], ref[use] - b)
                b = np.mean(ref - s.gyro @ R.T, axis=0)
            H = s.gyro[use].T @ (ref[use] - b)
            sv = np.linalg.svd(H, compute_uv=False)
            q = matrix_to_quat(R)
            rots.append(q)
            mounts.append(quat_multiply(recording.primary.mounting, q))
            resid.append(float(np.sqrt(np.mean(np.sum((ref[use] - b - s.gyro[use] @ R.T) ** 2, axis=1)))))
            cond.append(float(sv[-1] / sv[0]))
            bias.append(b)
        self.rotations_ = rots
        self.mountings_ = mounts
        self.residual_rad_s_ = resid
        self.condition_ = cond
        self.relative_gyro_bias_ = bias
        return self

    def transform(self, recording: Recording) -> Recording:
        """The recording with each stream's ``mounting`` replaced by the estimate."""
        if not hasattr(self, "mountings_"):
            raise DataError("RelativeCalibration.transform before fit")
        streams = [dataclasses.replace(s, mounting=m) for s, m in zip(recording.streams, self.mountings_)]
        meta = dict(recording.metadata)
        meta["relative_calibration"] = {
            "mountings": [m.tolist() for m in self.mountings_],
            "residual_rad_s": self.residual_rad_s_,
            "condition": self.condition_,
        }
        return dataclasses.replace(recording, streams=tuple(streams), metadata=meta)

    def fit_transform(self, recording: Recording) -> Recording:
        return self.fit(recording).transform(recording)


__all__ = ["RelativeCalibration", "kabsch"]
