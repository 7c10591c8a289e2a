"""Numba strapdown kernels shared by initialisation and per-sample reconstruction.

Mechanisation per sample k → k+1 (NED, flat earth, the same first-order scheme as
GTSAM's preintegration, so a reconstructed segment ends where its factor predicts):

    a_n   = R_k (f_k - b_a) + g_n
    p_k+1 = p_k + v_k Δt + ½ a_n Δt²
    v_k+1 = v_k + a_n Δt
    R_k+1 = R_k Exp((ω_k - b_g) Δt)

with ``g_n = (0, 0, g)`` and Δt = t_k+1 - t_k.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _expmap(w):
    th = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    K = np.zeros((3, 3))
    K[0, 1] = -w[2]
    K[0, 2] = w[1]
    K[1, 0] = w[2]
    K[1, 2] = -w[0]
    K[2, 0] = -w[1]
    K[2, 1] = w[0]
    if th < 1e-9:
        return np.eye(3) + K + 0.5 * (K @ K)
    a = np.sin(th) / th
    b = (1.0 - np.cos(th)) / (th * th)
    return np.eye(3) + a * K + b * (K @ K)


@njit(cache=True)
def _orthonormalise(R):
    u, s, vt = np.linalg.svd(R)
    return u @ vt


@njit(cache=True)
def zupt_dead_reckoning(t, gyro, accel, stance, R0, g, tilt_gain):
    """Strapdown with the velocity reset to zero and the tilt pulled towards the
    measured gravity direction (gain ``tilt_gain`` per stance sample) in stance.

    Returns per-sample (N, 3, 3) attitude, (N, 3) velocity, (N, 3) position."""
    n = t.shape[0]
    Rs = np.empty((n, 3, 3))
    vs = np.zeros((n, 3))
    ps = np.zeros((n, 3))
    R = R0.copy()
    v = np.zeros(3)
    p = np.zeros(3)
    gn = np.array([0.0, 0.0, g])
    down = np.array([0.0, 0.0, -1.0])
    for k in range(n):
        if stance[k]:
            v[:] = 0.0
            f = R @ accel[k]
            nf = np.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
            if nf > 0.0:
                f = f / nf
                err = np.array([f[1] * down[2] - f[2] * down[1], f[2] * down[0] - f[0] * down[2], f[0] * down[1] - f[1] * down[0]])
                R = _expmap(tilt_gain * err) @ R
        Rs[k] = R
        vs[k] = v
        ps[k] = p
        if k + 1 < n:
            dt = t[k + 1] - t[k]
            a = R @ accel[k] + gn
            p = p + v * dt + 0.5 * a * dt * dt
            v = v + a * dt
            R = R @ _expmap(gyro[k] * dt)
            if k % 64 == 0:
                R = _orthonormalise(R)
    return Rs, vs, ps


@njit(cache=True)
def integrate_segments(t, gyro, accel, kf, R0, v0, p0, bg, ba, g):
    """Integrate from every keyframe ``kf[i]`` (state R0[i], v0[i], p0[i], biases
    bg[i], ba[i]) up to the next keyframe.

    Returns per-sample attitude, velocity, position (samples ``kf[i]..kf[i+1]-1`` from
    segment i; the last sample is keyframe state itself) and the predicted state at
    each segment's end (K-1 rows) for blending."""
    n = t.shape[0]
    K = kf.shape[0]
    Rs = np.empty((n, 3, 3))
    vs = np.empty((n, 3))
    ps = np.empty((n, 3))
    Re = np.empty((K - 1, 3, 3))
    ve = np.empty((K - 1, 3))
    pe = np.empty((K - 1, 3))
    gn = np.array([0.0, 0.0, g])
    for i in range(K - 1):
        R = R0[i].copy()
        v = v0[i].copy()
        p = p0[i].copy()
        for k in range(kf[i], kf[i + 1]):
            Rs[k] = R
            vs[k] = v
            ps[k] = p
            dt = t[k + 1] - t[k]
            a = R @ (accel[k] - ba[i]) + gn
            p = p + v * dt + 0.5 * a * dt * dt
            v = v + a * dt
            R = R @ _expmap((gyro[k] - bg[i]) * dt)
        Re[i] = R
        ve[i] = v
        pe[i] = p
    last = kf[K - 1]
    Rs[last] = R0[K - 1]
    vs[last] = v0[K - 1]
    ps[last] = p0[K - 1]
    return Rs, vs, ps, Re, ve, pe
