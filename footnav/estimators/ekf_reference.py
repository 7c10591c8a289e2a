"""The readable reference backend of :class:`footnav.estimators.ekf.ZuptEKF`: one
``filterpy.kalman.KalmanFilter`` ``predict`` / ``update`` per sample with that
step's ``F, Q, H, R``, in plain Python and numpy (mechanisation, ``F``, ``Q`` and the
measurement models written again here with :mod:`footnav.rotations`, independently
of the compiled kernel). It is the "straightforward per-sample loop" the benchmark
compares the numba backend with, and the cross-check of the numba kernel (same
signature and outputs as :func:`footnav.estimators.ekf_kernel.run_filter`).

The filter's ``x`` is the 15-dim error state (plus cloned positions with revisits); after each sample's updates the
correction ``x`` is injected into the nominal state and ``x`` reset to zero. The
RTS pass (one pass over the whole walk) uses
:func:`footnav.estimators.rts.smooth_segment_reference` (filterpy's
``rts_smoother`` assumes the error is predicted as ``F x``, which an error-state
filter that resets ``x`` does not do; see :mod:`footnav.estimators.rts`).
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter

from footnav.estimators.rts import smooth_segment_reference
from footnav.rotations import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix, skew


def strapdown_step_neutral(p, v, q, dt, g):
    """The step over a gap whose motion is unknown: attitude and velocity kept."""
    return p + v * dt, v.copy(), q.copy(), quat_to_matrix(q), np.array([0.0, 0.0, -g])


def strapdown_step(p, v, q, gyro_k, accel_k, bg, ba, dt, g, pyshoe_position=False):
    """One step of :mod:`footnav.estimators.strapdown`'s mechanisation (sample held)."""
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec((gyro_k - bg) * dt)))
    R = quat_to_matrix(q_new)
    f_n = R @ (accel_k - ba)
    a = f_n + np.array([0.0, 0.0, g])
    v_new = v + a * dt
    return p + (v_new if pyshoe_position else v) * dt + 0.5 * dt * dt * a, v_new, q_new, R, f_n


def strapdown_step_trapezoid(p, v, q, gyro_prev, gyro_k, accel_prev, accel_k, bg, ba, dt, g):
    """The trapezoidal step: rotation vector of a linearly varying rate (mean plus
    coning term), mean navigation-frame acceleration, mean velocity."""
    w0, w1 = gyro_prev - bg, gyro_k - bg
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(0.5 * (w0 + w1) * dt + np.cross(w0, w1) * dt * dt / 12.0)))
    R = quat_to_matrix(q_new)
    f_n = 0.5 * (quat_to_matrix(q) @ (accel_prev - ba) + R @ (accel_k - ba))
    v_new = v + (f_n + np.array([0.0, 0.0, g])) * dt
    return p + 0.5 * (v + v_new) * dt, v_new, q_new, R, f_n


def strapdown_step_quadratic(p, v, q, v_prev, q_prev, gyros, accels, bg, ba, h1, h, g):
    """The quadratic step: samples ``k-2, k-1, k`` weighted as a quadratic's
    integral over the last interval, plus the coning term."""
    w = np.array([-h**3 / (6 * h1 * (h + h1)), h * (h + 3 * h1) / (6 * h1), h * (2 * h + 3 * h1) / (6 * (h + h1))])
    om = np.asarray(gyros) - bg
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(w @ om + np.cross(om[1], om[2]) * h * h / 12.0)))
    R = quat_to_matrix(q_new)
    f = np.array([quat_to_matrix(qq) @ (a - ba) for qq, a in zip((q_prev, q, q_new), accels)])
    dv = w @ f
    v_new = v + dv + np.array([0.0, 0.0, g * h])
    return p + w @ np.array([v_prev, v, v_new]), v_new, q_new, R, dv / h


def strapdown_step_increment(p, v, q, gyro_1, gyro_0, accel_1, accel_0, bg, ba, h1, h, g):
    """The increment step for interval means: each mean held over its own interval,
    ``J(θ) = I + (1 - cos θ)/θ² Θ + (θ - sin θ)/θ³ Θ²`` and ``K(θ) = ½ I + (θ - sin θ)/θ³ Θ
    + (θ²/2 - 1 + cos θ)/θ⁴ Θ²`` (``Θ = [θ×]``) for the rotation during it, plus the
    coning and sculling terms of the slopes between the two intervals' means."""
    w, f = gyro_0 - bg, accel_0 - ba
    ok = h1 > 0 and 0.125 * h1 <= h <= 8.0 * h1
    beta = (gyro_0 - gyro_1) / (0.5 * (h + h1)) if ok else np.zeros(3)
    delta = (accel_0 - accel_1) / (0.5 * (h + h1)) if ok else np.zeros(3)
    c = h**3 / 12.0
    theta = w * h
    th = np.linalg.norm(theta)
    T = skew(theta)
    if th > 0.2:
        J = np.eye(3) + (1 - np.cos(th)) / th**2 * T + (th - np.sin(th)) / th**3 * T @ T
        K = 0.5 * np.eye(3) + (th - np.sin(th)) / th**3 * T + (th**2 / 2 - 1 + np.cos(th)) / th**4 * T @ T
    else:  # Taylor series of the matrix exponential's integrals, to θ⁶
        J = np.eye(3) + T / 2 + T @ T / 6
        K = 0.5 * np.eye(3) + T / 6 + T @ T / 24
        Tn = T @ T
        for n in range(1, 4):
            sgn = (-th**2) ** n
            J += sgn * (T / math.factorial(2 * n + 2) + Tn / math.factorial(2 * n + 3))
            K += sgn * (T / math.factorial(2 * n + 3) + Tn / math.factorial(2 * n + 4))
    R0 = quat_to_matrix(q)
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(theta + c * np.cross(w, beta))))
    dv = R0 @ (J @ f * h + c * (np.cross(w, delta) - np.cross(beta, f)))
    dp = R0 @ (K @ f * h * h - c * delta)
    gn = np.array([0.0, 0.0, g])
    return p + v * h + dp + 0.5 * gn * h * h, v + dv + gn * h, q_new, quat_to_matrix(q_new), dv / h


def transition(R, f_n, dt, noise, gscale=np.ones(3), qv_add=0.0, qa_add=0.0):
    """``Φ = I + Δt A`` and ``Q`` of the error state (δp, δv, δθ, δb_a, δb_g); the
    attitude block of ``Q`` is ``n_ω² Δt R diag(gscale) Rᵀ`` (trust-limit
    inflation on body axes), ``qv_add`` widens velocity and ``qa_add`` tilt (not heading)."""
    F = np.eye(15)
    F[0:3, 3:6] += dt * np.eye(3)
    F[3:6, 6:9] = -dt * skew(f_n)
    F[3:6, 9:12] = -dt * R
    F[6:9, 12:15] = -dt * R
    Q = np.diag(np.repeat(np.asarray(noise) * dt, 3))
    Q = np.pad(Q, ((3, 0), (3, 0)))
    Q[6:9, 6:9] = noise[1] * dt * (R * np.asarray(gscale)) @ R.T
    Q[3:6, 3:6] += qv_add * np.eye(3)
    Q[6:9, 6:9] += qa_add * np.diag([1.0, 1.0, 0.0])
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


def _passes_gate(anc_gate, nis, cum_k) -> bool:
    """The anchors' and revisits' shared gate: ``anc_gate`` = [gate, slack, drift per
    metre, distance at the last applied update, 1 after a rejection]. Rejected when
    ``nis > gate`` (gate > 0), but never two rejections in a row; updates the state."""
    if anc_gate[0] > 0 and anc_gate[4] == 0 and nis > anc_gate[0]:
        anc_gate[4] = 1.0
        return False
    anc_gate[3] = cum_k
    anc_gate[4] = 0.0
    return True


def run_filter(gyro, accel, dt, zv, mag, mag_sched, q0, P0, noise, g, zupt_var, zaru, zaru_var,
               heading_ref, dip_ref, dip_tol, mag_var, n_active, smooth, cut_stance, max_seg, pyshoe_position,
               order, gscale, qv_add, qa_add, gate, gate_allow, keep_after, anc_idx, anc_pos, anc_var, anc_gate,
               anc_cum, anc_status, anc_nis, rev_at, rev_rows, rev_var, tie_var, rev_status, rev_nis, act, bridge):
    """Same signature and outputs as the numba kernel; the smoother here is one
    RTS pass over the whole walk at once (every ``F, P, P⁻`` held in lists), the
    independent check of the kernel's segment-by-segment re-filtering. With
    revisits the state has ``D = 15 + 3 C`` entries, the last ``3 C`` cloned
    positions (constant; each tied to the position at its ``t1`` by a measurement
    ``p - c = 0`` of variance ``tie_var`` and measured against it at ``t2``)."""
    n = gyro.shape[0]
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    quat = np.zeros((n, 4))
    ba = np.zeros((n, 3))
    bg = np.zeros((n, 3))
    pos_cov = np.zeros((n, 3, 3))
    bias_var = np.zeros((n, 6))
    status = np.zeros(n, np.int8)
    status[0] = 1 if zv[0] else 0
    quat[0] = q0

    D = P0.shape[0]
    n_cl = (D - 15) // 3
    c_nom = np.zeros((n_cl, 3))
    kf = KalmanFilter(dim_x=D, dim_z=3)
    kf.x = np.zeros(D)
    kf.P = P0.copy()
    hist = {"P": [kf.P.copy()], "Pp": [None], "Phi": [None], "dx": [np.zeros(D)]}

    def wide(H):  # a measurement of the navigation states, clone columns zero
        return np.pad(H, ((0, 0), (0, D - 15)))

    def clone_rows(slot):  # p - c: -I on δp, +I on the clone
        H = np.zeros((3, D))
        H[:, 0:3] = -np.eye(3)
        H[:, 15 + 3 * slot:18 + 3 * slot] = np.eye(3)
        return H
    pos_cov[0] = kf.P[0:3, 0:3]
    bias_var[0] = np.diag(kf.P)[9:15]
    rejected, since = 0, 0.0
    for k in range(1, n):
        if bridge[k] == 2:
            p, v, q, R, f_n = strapdown_step_neutral(pos[k - 1], vel[k - 1], quat[k - 1], dt[k], g)
        elif bridge[k] == 0 and order == 2 and k >= 2 and 0.125 * dt[k - 1] <= dt[k] <= 8.0 * dt[k - 1]:
            p, v, q, R, f_n = strapdown_step_quadratic(pos[k - 1], vel[k - 1], quat[k - 1], vel[k - 2], quat[k - 2],
                                                       gyro[k - 2:k + 1], accel[k - 2:k + 1], bg[k - 1], ba[k - 1],
                                                       dt[k - 1], dt[k], g)
        elif order == 1 or bridge[k] == 1:
            p, v, q, R, f_n = strapdown_step_trapezoid(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k - 1], gyro[k],
                                                       accel[k - 1], accel[k], bg[k - 1], ba[k - 1], dt[k], g)
        elif order == 3:
            p, v, q, R, f_n = strapdown_step_increment(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k - 1], gyro[k],
                                                       accel[k - 1], accel[k], bg[k - 1], ba[k - 1], dt[k - 1], dt[k], g)
        else:
            p, v, q, R, f_n = strapdown_step(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k], accel[k],
                                             bg[k - 1], ba[k - 1], dt[k], g, pyshoe_position)
        b_a, b_g = ba[k - 1].copy(), bg[k - 1].copy()
        F, Q = transition(R, f_n, dt[k], noise, gscale[k], qv_add[k], qa_add[k])
        if D > 15:  # the clones are constant
            F = np.pad(F, ((0, D - 15), (0, D - 15)))
            F[15:, 15:] = np.eye(D - 15)
            Q = np.pad(Q, ((0, D - 15), (0, D - 15)))
        if anc_gate[5] > 0:  # with anchors: horizontal position random walk per metre walked
            Q = Q.copy()
            Q[0, 0] += anc_gate[5] ** 2 * (anc_cum[k] - anc_cum[k - 1])
            Q[1, 1] += anc_gate[5] ** 2 * (anc_cum[k] - anc_cum[k - 1])
        kf.predict(F=F, Q=Q)
        P_pred = kf.P.copy()
        since += dt[k]
        if zv[k]:
            S = kf.P[3:6, 3:6] + zupt_var * np.eye(3)
            nis = float(v @ np.linalg.solve(S, v))
            if gate > 0 and rejected < gate_allow[k] and (keep_after <= 0 or since < keep_after) and nis > gate:
                status[k] = 2
                rejected += 1
            else:
                status[k] = 1
                since = 0.0
                y, H, Rm = zupt_measurement(v, gyro[k], b_g, zupt_var, zaru[k], zaru_var[k])
                kf.dim_z = y.shape[0]
                kf.update(y, R=Rm, H=wide(H))
        else:
            rejected = 0
        if mag_sched[k]:
            ok, y, H, Rm = mag_measurement(q, mag[k], heading_ref, dip_ref, dip_tol, mag_var)
            if ok:
                kf.dim_z = 1
                kf.update(y, R=Rm, H=wide(H))
        a = int(anc_idx[k])
        if a >= 0:  # anchor: y = a - p̂ on δp (horizontal: 2 rows), chi-square gated
            dims = 2 if np.isnan(anc_pos[a][2]) else 3
            H = np.eye(3, D)[:dims]
            Rm = anc_var[a] * np.eye(dims)
            y = anc_pos[a][:dims] - p[:dims]
            nu = y - H @ kf.x
            slack = anc_gate[1] + anc_gate[2] * (anc_cum[k] - anc_gate[3])  # unmodelled drift, m
            nis = float(nu @ np.linalg.solve(H @ kf.P @ H.T + Rm + slack**2 * np.eye(dims), nu))
            anc_nis[a] = nis
            anc_status[a] = 1 if _passes_gate(anc_gate, nis, anc_cum[k]) else 2
            if anc_status[a] == 1:
                kf.dim_z = dims
                kf.update(y, R=Rm, H=H)
        r = int(rev_at[k, 1]) if D > 15 else -1
        while r >= 0:  # revisits: p(t2) - clone(t1) = 0, gated like an anchor, one after the other
            slot = int(rev_rows[r, 0])
            H = clone_rows(slot)
            y = p - c_nom[slot]
            nu = y - H @ kf.x
            loop = anc_cum[k] - anc_cum[int(rev_rows[r, 1])]
            slack = anc_gate[1] + anc_gate[2] * min(loop, anc_cum[k] - anc_gate[3])
            nis = float(nu @ np.linalg.solve(H @ kf.P @ H.T + (rev_var[r] + slack**2) * np.eye(3), nu))
            rev_nis[r] = nis
            rev_status[r] = 1 if _passes_gate(anc_gate, nis, anc_cum[k]) else 2
            if rev_status[r] == 1:
                kf.dim_z = 3
                kf.update(y, R=rev_var[r] * np.eye(3), H=H)
            r = int(rev_rows[r, 2])
        slot = int(rev_at[k, 0]) if D > 15 else -1
        if slot >= 0:  # clone the position at t1
            c_nom[slot] = p
            kf.dim_z = 3
            kf.update(np.zeros(3), R=tie_var * np.eye(3), H=clone_rows(slot))
        dx = kf.x.copy()
        for c in range(n_cl):
            c_nom[c] += dx[15 + 3 * c:18 + 3 * c]
        apply_correction(p, v, q, b_a, b_g, dx, n_active)
        kf.x = np.zeros(D)
        pos[k], vel[k], quat[k], ba[k], bg[k] = p, v, q, b_a, b_g
        pos_cov[k] = kf.P[0:3, 0:3]
        bias_var[k] = np.diag(kf.P)[9:15]
        if smooth:
            for key, val in (("P", kf.P.copy()), ("Pp", P_pred), ("Phi", F), ("dx", dx)):
                hist[key].append(val)
    if smooth:
        errors, covs = smooth_segment_reference(hist["P"], hist["Pp"], hist["Phi"], hist["dx"], n_active, act)
        for k in range(n):
            apply_correction(pos[k], vel[k], quat[k], ba[k], bg[k], errors[k], n_active)
            pos_cov[k] = covs[k, 0:3, 0:3]
            bias_var[k] = np.diag(covs[k])[9:15]
    return pos, vel, quat, ba, bg, pos_cov, bias_var, status
