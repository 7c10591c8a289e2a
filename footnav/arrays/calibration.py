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


def relative_scale_misalignment(x: np.ndarray, iterations: int = 2,
                                use: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each member's scale-factor and misalignment relative to the array consensus.

    ``x``: (M, N, 3) samples of one sensor type, every member in the body frame on
    one time base (accelerometers with their lever arms compensated). Model: member
    ``i`` reads ``x_i = K_i x + b_i + noise`` with ``K_i = I + small``; the
    consensus ``c = Σ w_i (A_i x_i + d_i)`` is fitted by least squares per member
    (``A_i`` (3, 3), offset ``d_i``: a relative bias, fitted so that it does not
    bias ``A_i``), starting from the per-axis median of the members (one poor unit
    cannot drag it), then from the weighted mean of the corrected members, with
    ``w_i ∝ 1/σ_i²`` from the three-cornered hat of the corrected members (two
    members: equal weights). The gauge is pinned so that ``Σ w_i A_i⁻¹ = I``: the
    corrected members read ``K̄ x``, ``K̄ = Σ w_i K_i`` the weighted mean scale and
    misalignment, so each good unit's own errors shrink to the array mean's (about
    ``1/√M`` of one unit's), and a poor unit's are removed.

    ``use``: (N,) samples to fit on (default all; leave out samples near a
    sensor's range: a clipped sample does not follow the linear model).

    Returns ``(A, d, sigma)``: (M, 3, 3) corrections (``x_i ← A_i x_i``), (M, 3)
    relative offsets (not applied: biases stay each unit's own) and (M,) each
    corrected member's own error σ per sample over the walk (the three-cornered
    hat; with two members the difference's σ / √2 for both).
    """
    x = np.asarray(x, float)
    M, N, _ = x.shape
    if M < 2 or N < 20:
        raise DataError(f"relative calibration needs two or more members and 20 samples, got {M} × {N}")
    if use is not None:
        use = np.asarray(use, bool)
        if use.sum() < 20:
            raise DataError(f"relative calibration needs 20 usable samples, got {int(use.sum())}")
        x = x[:, use]
        N = x.shape[1]
    cons = np.median(x, axis=0) if M > 2 else x.mean(axis=0)
    X = np.concatenate([x, np.ones((M, N, 1))], axis=2)
    w = np.full(M, 1.0 / M)
    A = np.repeat(np.eye(3)[None], M, axis=0)
    d = np.zeros((M, 3))
    sigma = np.ones(M)
    for _ in range(max(1, iterations) + 1):
        for i in range(M):
            coef, *_ = np.linalg.lstsq(X[i], cons, rcond=None)
            A[i], d[i] = coef[:3].T, coef[3]
        G = np.einsum("m,mij->ij", w, np.linalg.inv(A))
        A = np.einsum("ij,mjk->mik", G, A)
        d = d @ G.T
        y = np.einsum("mij,mnj->mni", A, x) + d[:, None, :]
        sigma = _member_sigma(y)
        w = 1.0 / sigma**2
        w /= w.sum()
        cons = np.einsum("m,mni->ni", w, y)
    return A, d, sigma


def _member_sigma(y: np.ndarray) -> np.ndarray:
    """(M,) each member's own error σ per sample (averaged over axes) from the
    variances of pairwise differences (three-cornered hat; two members: split equally)."""
    M = y.shape[0]
    y = y - y.mean(axis=1, keepdims=True)
    pairs = [(i, j) for i in range(M) for j in range(i + 1, M)]
    v = np.array([np.mean((y[i] - y[j]) ** 2) for i, j in pairs])
    if M == 2:
        return np.full(2, np.sqrt(v[0] / 2))
    rows = np.zeros((len(pairs), M))
    for p, (i, j) in enumerate(pairs):
        rows[p, [i, j]] = 1.0
    var, *_ = np.linalg.lstsq(rows, v, rcond=None)
    floor = 1e-4 * max(float(np.max(var)), 1e-30)
    return np.sqrt(np.maximum(var, floor))


__all__ += ["relative_scale_misalignment"]
