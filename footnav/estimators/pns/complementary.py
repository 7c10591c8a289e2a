"""The adaptive-gain quaternion complementary filter (Calusdian/Bachmann;
Johnson 2016 §III.B), one numba loop over the samples.

Per sample k (``dt = t_k - t_{k-1}``):

1. Gyro propagation (3.11), exact for the interval's mean rate
   ``ω̄ = (ω_{k-1} + ω_k)/2`` held constant:
   ``q ← q ⊗ exp(ω̄ dt / 2)`` (``rate_product="right"``: body-frame rates on a
   body → NED quaternion, the correct reading), or ``q ← exp(ω̄ dt / 2) ⊗ q``
   (``"left"``: the 4×4 matrix Ω(ω) of (3.12) taken literally, ``q̇ = ½ Ω q``,
   which is ``½ (0, ω) ⊗ q``).
2. FQA attitude ``q_F`` of the sample (:mod:`.fqa`), sign-flipped into ``q``'s
   hemisphere. Without a magnetometer (yaw-free variant) ``q_F`` takes the current
   heading of ``q``, so only roll and pitch are corrected and the heading comes from
   the gyro alone.
3. Blend with the adaptive gain ``k = k_s`` when the complementary-filter flag
   says stance (metric below its own threshold), else ``k_d``:
   ``q ← normalise(q + α (q_F − q))`` with ``α = min(k dt, 1)``
   (``blend="ode"``: the discretised ``q̇ = ½ q ⊗ (0, ω) + k (q_F − q)``, k in 1/s) or
   ``α = min(k, 1)`` (``blend="per-sample"``: k is the weight of the FQA in every
   sample, k = 1 replaces the attitude by the FQA).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from footnav.estimators.pns.fqa import fqa_sample, qmul

BLENDS = {"ode": 0, "per-sample": 1}
RATE_PRODUCTS = {"right": 0, "left": 1}


@njit(cache=True)
def _rotvec_quat(rx, ry, rz, out):
    a = np.sqrt(rx * rx + ry * ry + rz * rz)
    h = 0.5 * a
    if a > 1e-8:
        k = np.sin(h) / a
    else:
        k = 0.5 - a * a / 48.0
    out[0] = np.cos(h)
    out[1] = rx * k
    out[2] = ry * k
    out[3] = rz * k


@njit(cache=True)
def attitude_loop(t, gyro, accel, mag, use_mag, nx, ny, cf_stance, k_s, k_d, q0,
                  blend, rate_product, order):
    """(N, 4) body → NED attitude; see the module docstring. ``mag`` is ignored
    unless ``use_mag``; ``cf_stance`` (N,) bool selects ``k_s``."""
    n = t.shape[0]
    out = np.empty((n, 4))
    q = q0.copy()
    out[0] = q
    dq = np.empty(4)
    tmp = np.empty(4)
    qf = np.empty(4)
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        h = 0.5 * dt
        _rotvec_quat((gyro[k - 1, 0] + gyro[k, 0]) * h, (gyro[k - 1, 1] + gyro[k, 1]) * h,
                     (gyro[k - 1, 2] + gyro[k, 2]) * h, dq)
        if rate_product == 0:
            qmul(q, dq, tmp)
        else:
            qmul(dq, q, tmp)
        q[:] = tmp
        gain = k_s if cf_stance[k] else k_d
        alpha = gain * dt if blend == 0 else gain
        if alpha > 1.0:
            alpha = 1.0
        if alpha > 0.0:
            # current heading (ZYX yaw) for the yaw-free variant
            w, x, y, z = q[0], q[1], q[2], q[3]
            r00 = 1.0 - 2.0 * (y * y + z * z)
            r10 = 2.0 * (x * y + w * z)
            rr = np.sqrt(r00 * r00 + r10 * r10)
            cy, sy = (r00 / rr, r10 / rr) if rr > 1e-12 else (1.0, 0.0)
            if use_mag:
                fqa_sample(accel[k, 0], accel[k, 1], accel[k, 2], mag[k, 0], mag[k, 1], mag[k, 2],
                           True, nx, ny, cy, sy, order, qf)
            else:
                fqa_sample(accel[k, 0], accel[k, 1], accel[k, 2], 0.0, 0.0, 0.0,
                           False, nx, ny, cy, sy, order, qf)
            d = q[0] * qf[0] + q[1] * qf[1] + q[2] * qf[2] + q[3] * qf[3]
            sgn = -1.0 if d < 0.0 else 1.0
            s2 = 0.0
            for i in range(4):
                q[i] = q[i] + alpha * (sgn * qf[i] - q[i])
                s2 += q[i] * q[i]
            nrm = np.sqrt(s2)
            for i in range(4):
                q[i] /= nrm
        out[k] = q
    return out
