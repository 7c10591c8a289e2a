"""Scalar quaternion kernels (numba) for per-sample loops: the same operations,
names and conventions as the vectorised :mod:`footnav.rotations` (``(w, x, y, z)``,
Hamilton, body → NED, ``v_n = R(q) v_b``), on single (4,) quaternions and (3,)
vectors so that compiled filters and smoothers need no array broadcasting.
tests/test_rotations.py checks each against its vectorised twin.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def quat_multiply(p, q):
    """Hamilton product ``p ⊗ q`` of two (4,) quaternions."""
    out = np.empty(4)
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    return out


@njit(cache=True)
def quat_from_rotvec(rv):
    """Rotation vector (3,) rad → unit quaternion (4,)."""
    angle = np.sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2])
    out = np.empty(4)
    out[0] = np.cos(0.5 * angle)
    if angle > 1e-12:
        k = np.sin(0.5 * angle) / angle
    else:
        k = 0.5 - angle * angle / 48.0
    out[1] = rv[0] * k
    out[2] = rv[1] * k
    out[3] = rv[2] * k
    return out


@njit(cache=True)
def quat_normalize(q):
    """(4,) quaternion scaled to unit norm."""
    return q / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit(cache=True)
def quat_to_matrix(q):
    """(4,) unit quaternion → (3, 3) rotation matrix ``R`` with ``v_n = R v_b``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


__all__ = ["quat_from_rotvec", "quat_multiply", "quat_normalize", "quat_to_matrix"]
