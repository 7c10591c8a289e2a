"""The pyshoe authors' 9-state filter and their error, written again for the tests
from their published description (Wagstaff, Peretroukhin, Kelly; pyshoe's INS and
its evaluation), deliberately independent of footnav: a per-sample numpy loop with
scipy rotations, the fixed period ``T``, their noise, initialisation and error.

* state: position, velocity (NED-like, z down, ``+g`` on z), attitude error;
  roll/pitch from the mean of the first 20 accelerometer samples, heading 0;
* propagation with the sample held over ``T``: ``R ← R exp([ω T]×)``,
  ``v ← v + T a``, ``p ← p + T v_new + ½ T² a`` with ``a = R f + [0, 0, g]``;
  covariance with the previous attitude, ``Q = diag(0.5² (m/s²)², (0.5°)²)`` per sample;
* ZUPT ``v = 0`` with σ 0.01 m/s, attitude corrected by ``R ← (I + [δ]×) R`` and
  re-orthonormalised;
* error: both paths from the origin, the estimate turned about z so that its
  sample just before the first 0.8 m from the start points like the truth's
  same sample; mean over samples of ``sqrt((dx² + dy²) / 2)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

G_PYSHOE = 9.8029


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def authors_filter(accel, gyro, zv, period=1.0 / 200.0, g=G_PYSHOE):
    """(N, 3) positions, z down, of the authors' filter on ``accel`` (m/s²), ``gyro``
    (rad/s), zero-velocity flags ``zv``."""
    n = len(accel)
    a0 = accel[:20].mean(axis=0)
    roll, pitch = np.arctan2(-a0[1], -a0[2]), np.arctan2(a0[0], np.hypot(a0[1], a0[2]))
    R = Rotation.from_euler("xyz", [roll, pitch, 0.0]).as_matrix()
    p, v = np.zeros(3), np.zeros(3)
    P = np.diag([1e-10] * 6 + [np.radians(0.1) ** 2] * 3)
    Q = np.diag([0.25] * 3 + [np.radians(0.5) ** 2] * 3)
    H = np.zeros((3, 9))
    H[:, 3:6] = np.eye(3)
    Rz = 1e-4 * np.eye(3)
    T = period
    out = np.zeros((n, 3))
    for k in range(1, n):
        R_prev = R
        R = R @ Rotation.from_rotvec(gyro[k] * T).as_matrix()
        a = R @ accel[k] + np.array([0.0, 0.0, g])
        v = v + T * a
        p = p + T * v + 0.5 * T * T * a
        F = np.eye(9)
        F[0:3, 3:6] = T * np.eye(3)
        F[3:6, 6:9] = -T * _skew(R_prev @ accel[k])
        Gm = np.zeros((9, 6))
        Gm[3:6, 0:3] = T * R_prev
        Gm[6:9, 3:6] = -T * R_prev
        P = F @ P @ F.T + Gm @ Q @ Gm.T
        P = 0.5 * (P + P.T)
        if zv[k]:
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rz)
            dx = K @ (-v)
            p, v = p + dx[0:3], v + dx[3:6]
            U, _, Vt = np.linalg.svd((np.eye(3) + _skew(dx[6:9])) @ R)
            R = U @ Vt
            P = (np.eye(9) - K @ H) @ P
            P = 0.5 * (P + P.T)
        out[k] = p
    return out


def authors_error(est, true, distance_m=0.8):
    """The authors' 2-D error of positions ``est`` against ``true`` (N, 3), m."""
    e, t = est - est[0], true - true[0]
    d = np.hypot(np.cumsum(np.diff(e[:, 0])), np.cumsum(np.diff(e[:, 1])))
    i = int(np.flatnonzero(d >= distance_m)[0]) if d.max() >= distance_m else 300
    a = np.arctan2(t[i, 1], t[i, 0]) - np.arctan2(e[i, 1], e[i, 0])
    c, s = np.cos(a), np.sin(a)
    xy = e[:, :2] @ np.array([[c, -s], [s, c]]).T
    return float(np.mean(np.sqrt(np.mean((xy - t[:, :2]) ** 2, axis=1))))
