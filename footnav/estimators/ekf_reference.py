"""The readable reference backend of :class:`footnav.estimators.ekf.ZuptEKF`: one
``filterpy.kalman.KalmanFilter`` ``predict`` / ``update`` per sample with that
step's ``F, Q, H, R``, in plain Python and numpy (mechanisation, ``F``, ``Q`` and the
measurement models written again here with :mod:`footnav.rotations`, independently
of the compiled kernel). It is the "straightforward per-sample loop" the benchmark
compares the numba backend with, and the cross-check of the numba kernel (same
signature and outputs as :func:`footnav.estimators.ekf_kernel.run_filter`).

The filter's ``x`` is the 15-dim error state; after each sample's updates the
correction ``x`` is injected into the nominal state and ``x`` reset to zero. The
RTS pass uses :func:`footnav.estimators.rts.smooth_segment_reference` (filterpy's
``rts_smoother`` assumes the error is predicted as ``F x``, which an error-state
filter that resets ``x`` does not do; see :mod:`footnav.estimators.rts`).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from footnav.estimators.rts import smooth_segment_reference
from footnav.rotations import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix, skew


def strapdown_step(p, v, q, gyro_k, accel_k, bg, ba, dt, g, pyshoe_position=False):
    """One step of :mod:`footnav.estimators.strapdown`'s mechanisation."""
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec((gyro_k - bg) * dt)))
    R = quat_to_matrix(q_new)
    f_n = R @ (accel_k - ba)
    a = f_n + np.array([0.0, 0.0, g])
    v_new = v + a * dt
    return p + (v_new if pyshoe_position else v) * dt + 0.5 * dt * dt * a, v_new, q_new, R, f_n


def transition(R, f_n, dt, noise):
    """``Φ = I + Δt A`` and ``Q`` of the error state (δp, δv, δθ, δb_a, δb_g)."""
    F = np.eye(15)
    F[0:3, 3:6] += dt * np.eye(3)
    F[3:6, 6:9] = -dt * skew(f_n)
    F[3:6, 9:12] = -dt * R
    F[6:9, 12:15] = -dt * R
    Q = np.diag(np.repeat(np.asarray(noise) * dt, 3))
    Q = np.pad(Q, ((3, 0), (3, 0)))
    return F, Q


def zupt_measurement(v, gyro_k, bg, zupt_var, zaru, zaru_var):
    """ZUPT ``y = -v`` on δv (and ZARU ``y = ω - b_g`` on δb_g)."""
    H = np.zeros((3, 15))
    H[:, 3:6] = np.eye(3)
    y, r = -v, [zupt_var] * 3
    if zaru:
        Hz = np.zeros((3, 15))
        Hz[:, 12:15] = np.eye(3)
        H, y, r = np.vstack([H, Hz]), np.concatenate([y, gyro_k - bg]), r + [zaru_var] * 3
    return y, H, np.diag(r)


def mag_measurement(q, mag_b, heading_ref, dip_ref, dip_tol, mag_var):
    """Heading of the horizontal field against ``heading_ref``; gated by dip."""
    m = quat_to_matrix(q) @ mag_b
    h2 = m[0] ** 2 + m[1] ** 2
    H = np.zeros((1, 15))
    if h2 < 1e-6 or abs(np.arctan2(m[2], np.sqrt(h2)) - dip_ref) > dip_tol:
        return False, np.zeros(1), H, np.full((1, 1), mag_var)
    d = heading_ref - np.arctan2(m[1], m[0])
    H[0, 6:9] = [-m[0] * m[2] / h2, -m[1] * m[2] / h2, 1.0]
    return True, np.array([np.arctan2(np.sin(d), np.cos(d))]), H, np.full((1, 1), mag_var)


def apply_correction(p, v, q, ba, bg, e, n_active):
    """Inject the error estimate ``e`` into the nominal state, in place."""
    p += e[0:3]
    v += e[3:6]
    q[:] = quat_normalize(quat_multiply(quat_from_rotvec(e[6:9]), q))
    if n_active > 9:
        ba += e[9:12]
        bg += e[12:15]


def run_filter(gyro, accel, dt, zv, mag, mag_sched, q0, P0, noise, g, zupt_var, zaru, zaru_var,
               heading_ref, dip_ref, dip_tol, mag_var, n_active, smooth, cut_stance, max_seg, pyshoe_position):
    n = gyro.shape[0]
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    quat = np.zeros((n, 4))
    ba = np.zeros((n, 3))
    bg = np.zeros((n, 3))
    pos_cov = np.zeros((n, 3, 3))
    bias_var = np.zeros((n, 6))
    quat[0] = q0

    kf = KalmanFilter(dim_x=15, dim_z=3)
    kf.x = np.zeros(15)
    kf.P = P0.copy()
    segment = {"P": [kf.P.copy()], "Pp": [None], "Phi": [None], "dx": [np.zeros(15)], "start": 0}
    run = 1 if zv[0] else 0

    def close_segment(stop):
        errors, covs = smooth_segment_reference(segment["P"], segment["Pp"], segment["Phi"], segment["dx"], n_active)
        for j, k in enumerate(range(segment["start"], stop + 1)):
            apply_correction(pos[k], vel[k], quat[k], ba[k], bg[k], errors[j], n_active)
            pos_cov[k] = covs[j, 0:3, 0:3]
            bias_var[k] = np.diag(covs[j])[9:15]
        segment.update(P=[], Pp=[], Phi=[], dx=[], start=stop + 1)

    if not smooth:
        pos_cov[0] = kf.P[0:3, 0:3]
        bias_var[0] = np.diag(kf.P)[9:15]
    for k in range(1, n):
        p, v, q, R, f_n = strapdown_step(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k], accel[k],
                                         bg[k - 1], ba[k - 1], dt[k], g, pyshoe_position)
        b_a, b_g = ba[k - 1].copy(), bg[k - 1].copy()
        F, Q = transition(R, f_n, dt[k], noise)
        kf.predict(F=F, Q=Q)
        P_pred = kf.P.copy()
        if zv[k]:
            y, H, Rm = zupt_measurement(v, gyro[k], b_g, zupt_var, zaru, zaru_var)
            kf.dim_z = y.shape[0]
            kf.update(y, R=Rm, H=H)
        if mag_sched[k]:
            ok, y, H, Rm = mag_measurement(q, mag[k], heading_ref, dip_ref, dip_tol, mag_var)
            if ok:
                kf.dim_z = 1
                kf.update(y, R=Rm, H=H)
        dx = kf.x.copy()
        apply_correction(p, v, q, b_a, b_g, dx, n_active)
        kf.x = np.zeros(15)
        pos[k], vel[k], quat[k], ba[k], bg[k] = p, v, q, b_a, b_g
        run = run + 1 if zv[k] else 0
        if smooth:
            for key, val in (("P", kf.P.copy()), ("Pp", P_pred), ("Phi", F), ("dx", dx)):
                segment[key].append(val)
            stance_end = zv[k] and run >= cut_stance and (k + 1 == n or not zv[k + 1])
            if stance_end or len(segment["P"]) == max_seg or k + 1 == n:
                close_segment(k)
        else:
            pos_cov[k] = kf.P[0:3, 0:3]
            bias_var[k] = np.diag(kf.P)[9:15]
    if smooth and segment["start"] < n:
        pos_cov[segment["start"]:] = segment["P"][0][0:3, 0:3]
    return pos, vel, quat, ba, bg, pos_cov, bias_var
