"""Aligning an estimated path to a truth path before measuring errors.

An estimate lives in NED with its origin at its first sample and a heading that
started from an arbitrary (usually zero) yaw; truth lives in a right-handed, z-down
frame with arbitrary horizontal axes. Both frames share the vertical, so the only
freedom between them is a **rotation about the vertical plus a translation**. Two
ways of fixing it are used:

* :func:`align_yaw_translation`: the least-squares (Umeyama 1991, without scale,
  restricted to the horizontal plane) rotation and translation over the whole path.
  With centred horizontal points ``a_i = e_i - ē`` (estimate) and ``b_i = g_i - ḡ``
  (truth), the cross-covariance ``H = Σ a_i b_iᵀ`` has the SVD ``H = U S Vᵀ`` and the
  best proper rotation is ``R = V diag(1, det(V Uᵀ)) Uᵀ``, ``t = ḡ - R ē``; the
  vertical offset is the mean height difference.
* :func:`align_first_distance`: the pyshoe evaluation's alignment: both paths
  shifted to start at the origin, then the estimate turned about the vertical so
  that its sample just before the first one at least ``distance_m`` (0.8 m,
  horizontally) from the start points the same way as the truth's sample of the
  same index (the authors' index: their distance array starts at the second sample).

Both return a :class:`YawTransform`, applied with :meth:`YawTransform.apply`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from footnav.errors import DataError


@dataclass(frozen=True)
class YawTransform:
    """``x ↦ R(yaw) x + translation`` with ``R`` a rotation about the z axis.

    Attributes
    ----------
    yaw: rotation angle about the vertical, rad (positive turns x towards y).
    translation: (3,) offset added after the rotation, m.
    """

    yaw: float
    translation: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) rotation matrix about z."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform (N, 2) or (N, 3) points (2-D points get the horizontal part)."""
        p = np.asarray(points, dtype=float)
        d = p.shape[-1]
        return p @ self.matrix[:d, :d].T + np.asarray(self.translation)[:d]


def _as_points(arr, name: str, dims: tuple[int, ...] = (2, 3)) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.ndim != 2 or a.shape[1] not in dims:
        raise DataError(f"{name} has shape {a.shape}, expected N×2 or N×3 positions")
    if not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
        raise DataError(f"{name} is not finite", sample=bad)
    return a


def _paired(est, true) -> tuple[np.ndarray, np.ndarray]:
    e = _as_points(est, "estimated path")
    g = _as_points(true, "truth path")
    if len(e) != len(g):
        raise DataError(f"estimate has {len(e)} samples but truth has {len(g)}; pass samples of the same times")
    if len(e) == 0:
        raise DataError("cannot align empty paths")
    return e, g


def _pad3(a: np.ndarray) -> np.ndarray:
    return a if a.shape[1] == 3 else np.column_stack([a, np.zeros(len(a))])


def align_yaw_translation(est, true) -> YawTransform:
    """Least-squares rotation about the vertical plus translation taking ``est`` onto
    ``true`` (Umeyama without scale, horizontal plane; see the module docstring).

    ``est``, ``true``: (N, 2|3) positions of the same N instants, m. When both are
    3-D the vertical offset is their mean height difference, else 0.
    """
    e, g = _paired(est, true)
    eh, gh = e[:, :2], g[:, :2]
    em, gm = eh.mean(axis=0), gh.mean(axis=0)
    H = (eh - em).T @ (gh - gm)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    R = Vt.T @ D @ U.T
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    th = gm - R @ em
    dz = float(np.mean(g[:, 2] - e[:, 2])) if e.shape[1] == 3 and g.shape[1] == 3 else 0.0
    return YawTransform(yaw=yaw, translation=np.array([th[0], th[1], dz]))


def first_index_beyond(path, distance_m: float) -> int | None:
    """Index of the first sample at least ``distance_m`` horizontally from the first
    sample of ``path`` (N, 2|3); None when the path never gets that far."""
    p = _as_points(path, "path")
    r = np.linalg.norm(p[:, :2] - p[0, :2], axis=1)
    hit = np.flatnonzero(r >= distance_m)
    return int(hit[0]) if len(hit) else None


def align_first_distance(est, true, distance_m: float = 0.8) -> YawTransform:
    """The pyshoe evaluation's alignment of ``est`` onto ``true`` (see module doc).

    The transform moves the estimate's first sample onto the truth's first sample
    and turns it about the vertical so that the estimate's sample just before its
    first one at least ``distance_m`` from the start (the pyshoe authors' index)
    points in the direction of the truth's sample of the same index. If the
    estimate never gets ``distance_m`` away, its farthest sample is used (the
    authors fall back on sample 300); if it never moves, only the translation is
    applied.
    """
    e, g = _paired(est, true)
    e0, g0 = _pad3(e)[0], _pad3(g)[0]
    idx = first_index_beyond(e, distance_m)
    if idx is not None:
        idx = max(idx - 1, 1)
    else:
        r = np.linalg.norm(e[:, :2] - e[0, :2], axis=1)
        idx = int(np.argmax(r))
    de = e[idx, :2] - e[0, :2]
    dg = g[idx, :2] - g[0, :2]
    if np.linalg.norm(de) == 0.0 or np.linalg.norm(dg) == 0.0:
        yaw = 0.0
    else:
        yaw = float(np.arctan2(dg[1], dg[0]) - np.arctan2(de[1], de[0]))
    yaw = float(np.arctan2(np.sin(yaw), np.cos(yaw)))
    R = YawTransform(yaw, np.zeros(3)).matrix
    return YawTransform(yaw=yaw, translation=g0 - R @ e0)


__all__ = ["YawTransform", "align_yaw_translation", "align_first_distance", "first_index_beyond"]
