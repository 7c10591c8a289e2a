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


@njit(cache=True, inline="always")
def _expmap_into(wx, wy, wz, E):
    """Rodrigues' formula for the rotation vector (wx, wy, wz) into 3×3 ``E``."""
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-18:
        a = 1.0
        b = 0.5
    else:
        th = np.sqrt(th2)
        a = np.sin(th) / th
        b = (1.0 - np.cos(th)) / th2
    E[0, 0] = 1.0 - b * (wy * wy + wz * wz)
    E[0, 1] = -a * wz + b * wx * wy
    E[0, 2] = a * wy + b * wx * wz
    E[1, 0] = a * wz + b * wx * wy
    E[1, 1] = 1.0 - b * (wx * wx + wz * wz)
    E[1, 2] = -a * wx + b * wy * wz
    E[2, 0] = -a * wy + b * wx * wz
    E[2, 1] = a * wx + b * wy * wz
    E[2, 2] = 1.0 - b * (wx * wx + wy * wy)


@njit(cache=True, inline="always")
def _right_multiply(R, E, T):
    """R ← R E (T is scratch)."""
    for i in range(3):
        for j in range(3):
            T[i, j] = R[i, 0] * E[0, j] + R[i, 1] * E[1, j] + R[i, 2] * E[2, j]
    for i in range(3):
        for j in range(3):
            R[i, j] = T[i, j]


@njit(cache=True, inline="always")
def _left_multiply(E, R, T):
    """R ← E R (T is scratch)."""
    for i in range(3):
        for j in range(3):
            T[i, j] = E[i, 0] * R[0, j] + E[i, 1] * R[1, j] + E[i, 2] * R[2, j]
    for i in range(3):
        for j in range(3):
            R[i, j] = T[i, j]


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
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    v = np.zeros(3)
    p = np.zeros(3)
    a = np.empty(3)
    for k in range(n):
        if stance[k]:
            v[:] = 0.0
            fx = R[0, 0] * accel[k, 0] + R[0, 1] * accel[k, 1] + R[0, 2] * accel[k, 2]
            fy = R[1, 0] * accel[k, 0] + R[1, 1] * accel[k, 1] + R[1, 2] * accel[k, 2]
            fz = R[2, 0] * accel[k, 0] + R[2, 1] * accel[k, 1] + R[2, 2] * accel[k, 2]
            nf = np.sqrt(fx * fx + fy * fy + fz * fz)
            if nf > 0.0:
                # rotation taking the measured "up" (f/|f|) towards (0, 0, -1): axis f × down
                fx, fy, fz = fx / nf, fy / nf, fz / nf
                _expmap_into(-tilt_gain * fy, tilt_gain * fx, 0.0, E)
                _left_multiply(E, R, T)
        Rs[k] = R
        vs[k] = v
        ps[k] = p
        if k + 1 < n:
            dt = t[k + 1] - t[k]
            for i in range(3):
                a[i] = R[i, 0] * accel[k, 0] + R[i, 1] * accel[k, 1] + R[i, 2] * accel[k, 2]
            a[2] += g
            for i in range(3):
                p[i] += v[i] * dt + 0.5 * a[i] * dt * dt
                v[i] += a[i] * dt
            _expmap_into(gyro[k, 0] * dt, gyro[k, 1] * dt, gyro[k, 2] * dt, E)
            _right_multiply(R, E, T)
            if k % 256 == 255:
                R[:, :] = _orthonormalise(R)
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
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    R = np.empty((3, 3))
    v = np.empty(3)
    p = np.empty(3)
    a = np.empty(3)
    f = np.empty(3)
    for i in range(K - 1):
        R[:, :] = R0[i]
        v[:] = v0[i]
        p[:] = p0[i]
        for k in range(kf[i], kf[i + 1]):
            Rs[k] = R
            vs[k] = v
            ps[k] = p
            dt = t[k + 1] - t[k]
            for j in range(3):
                f[j] = accel[k, j] - ba[i, j]
            for j in range(3):
                a[j] = R[j, 0] * f[0] + R[j, 1] * f[1] + R[j, 2] * f[2]
            a[2] += g
            for j in range(3):
                p[j] += v[j] * dt + 0.5 * a[j] * dt * dt
                v[j] += a[j] * dt
            _expmap_into((gyro[k, 0] - bg[i, 0]) * dt, (gyro[k, 1] - bg[i, 1]) * dt, (gyro[k, 2] - bg[i, 2]) * dt, E)
            _right_multiply(R, E, T)
        Re[i] = R
        ve[i] = v
        pe[i] = p
    last = kf[K - 1]
    Rs[last] = R0[K - 1]
    vs[last] = v0[K - 1]
    ps[last] = p0[K - 1]
    return Rs, vs, ps, Re, ve, pe
