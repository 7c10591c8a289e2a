"""The numba backend of :class:`footnav.estimators.ekf.ZuptEKF`: the whole forward
filter (and, when asked, the segment-wise RTS smoother of
:mod:`footnav.estimators.rts`) in one compiled loop.

The math is documented on :class:`~footnav.estimators.ekf.ZuptEKF`; the filterpy
reference backend (:mod:`.ekf_reference`) implements the same
:func:`transition`, :func:`zupt_measurement` and :func:`mag_measurement` in numpy,
and the tests require both backends to agree.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from footnav.estimators.rts import apply_correction, link_step, smooth_segment
from footnav.rotations.kernels import quat_to_matrix
from footnav.estimators.strapdown import (strapdown_step, strapdown_step_increment, strapdown_step_neutral,
                                         strapdown_step_quadratic, strapdown_step_trapezoid)


@njit(cache=True)
def transition(R, f_n, dt, noise):
    """Error-state transition ``Φ`` (15, 15) and process noise ``Q`` (15, 15) over one
    step. ``noise = (accel density², gyro density², accel bias RW², gyro bias RW²)``
    in SI per-second units; order of the error state: δp, δv, δθ, δb_a, δb_g."""
    Phi = np.eye(15)
    Q = np.zeros((15, 15))
    for i in range(3):
        Phi[i, 3 + i] = dt
        Q[3 + i, 3 + i] = noise[0] * dt
        Q[6 + i, 6 + i] = noise[1] * dt
        Q[9 + i, 9 + i] = noise[2] * dt
        Q[12 + i, 12 + i] = noise[3] * dt
        for j in range(3):
            Phi[3 + i, 9 + j] = -dt * R[i, j]
            Phi[6 + i, 12 + j] = -dt * R[i, j]
    # δv̇ = -[f_n ×] δθ
    Phi[3, 7] = dt * f_n[2]
    Phi[3, 8] = -dt * f_n[1]
    Phi[4, 6] = -dt * f_n[2]
    Phi[4, 8] = dt * f_n[0]
    Phi[5, 6] = dt * f_n[1]
    Phi[5, 7] = -dt * f_n[0]
    return Phi, Q


@njit(cache=True)
def zupt_measurement(v, gyro_k, bg, zupt_var, zaru, zaru_var, dim=15):
    """Stance measurement: innovation ``y``, ``H`` (``dim`` columns) and ``R``. ZUPT: ``0 - v = δv``;
    with ``zaru``, also ``ω_meas - b_g = δb_g`` (the gyro reads its bias at rest)."""
    m = 6 if zaru else 3
    H = np.zeros((m, dim))
    Rm = np.zeros((m, m))
    y = np.zeros(m)
    for i in range(3):
        H[i, 3 + i] = 1.0
        Rm[i, i] = zupt_var
        y[i] = -v[i]
        if zaru:
            H[3 + i, 12 + i] = 1.0
            Rm[3 + i, 3 + i] = zaru_var
            y[3 + i] = gyro_k[i] - bg[i]
    return y, H, Rm


@njit(cache=True)
def mag_measurement(q, mag_b, heading_ref, dip_ref, dip_tol, mag_var, dim=15):
    """Heading measurement from a unit magnetometer vector ``mag_b`` (body frame).

    With ``m = R(q) m_b`` the field in NED and ``α = atan2(m_E, m_N)`` its
    horizontal direction, the true field points at ``heading_ref``: innovation
    ``y = wrap(heading_ref - α)``, ``H δθ = (-m_N m_D δθ_N - m_E m_D δθ_E)/h² + δθ_D``
    (``h`` the horizontal norm). Returns ``ok=False`` (no update) when the dip angle
    ``atan2(m_D, h)`` is more than ``dip_tol`` from ``dip_ref`` (a disturbed field)
    or the field is near vertical."""
    m = quat_to_matrix(q) @ mag_b
    h2 = m[0] * m[0] + m[1] * m[1]
    H = np.zeros((1, dim))
    Rm = np.full((1, 1), mag_var)
    y = np.zeros(1)
    if h2 < 1e-6:
        return False, y, H, Rm
    dip = np.arctan2(m[2], np.sqrt(h2))
    if abs(dip - dip_ref) > dip_tol:
        return False, y, H, Rm
    alpha = np.arctan2(m[1], m[0])
    d = heading_ref - alpha
    y[0] = np.arctan2(np.sin(d), np.cos(d))
    H[0, 6] = -m[0] * m[2] / h2
    H[0, 7] = -m[1] * m[2] / h2
    H[0, 8] = 1.0
    return True, y, H, Rm


@njit(cache=True)
def kalman_update(P, dx, y, H, Rm):
    """Kalman update of the accumulated correction ``dx`` and covariance ``P``
    (Joseph form), the same arithmetic as ``filterpy.kalman.KalmanFilter.update``.
    The textbook form, kept as the cross-check of :func:`fast_update` (tests)."""
    innov = y - H @ dx
    PHT = P @ H.T
    S = H @ PHT + Rm
    K = PHT @ np.linalg.inv(S)
    dx_new = dx + K @ innov
    IKH = np.eye(P.shape[0]) - K @ H
    P_new = IKH @ P @ IKH.T + K @ Rm @ K.T
    return P_new, dx_new


@njit(cache=True)
def fast_update(P, dx, y, H, Rm):
    """The same update as :func:`kalman_update` with ``P ← P - K (P Hᵀ)ᵀ``
    (algebraically equal to the Joseph form for the optimal gain), symmetrised;
    explicit loops over the m×15 ``H`` and a Cholesky solve for the gain instead
    of D×D products (D = 15, or more with cloned positions) and an inverse."""
    m = H.shape[0]
    D = P.shape[0]
    PHT = np.zeros((D, m))
    for j in range(D):
        for r in range(m):
            h = H[r, j]
            if h != 0.0:
                for i in range(D):
                    PHT[i, r] += P[i, j] * h
    S = Rm.copy()
    for r in range(m):
        for j in range(D):
            h = H[r, j]
            if h != 0.0:
                for c in range(m):
                    S[r, c] += h * PHT[j, c]
    # Cholesky S = L Lᵀ
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = S[i, j]
            for t in range(j):
                acc -= L[i, t] * L[j, t]
            if i == j:  # the same positivity guard as rts.right_solve_spd
                L[i, i] = np.sqrt(acc) if acc > 0.0 else 1e-300
            else:
                L[i, j] = acc / L[j, j]
    # K = PHT S⁻¹: solve S Kᵀ = PHTᵀ row by row of PHT
    K = np.zeros((D, m))
    z = np.zeros(m)
    for i in range(D):
        for r in range(m):
            acc = PHT[i, r]
            for t in range(r):
                acc -= L[r, t] * z[t]
            z[r] = acc / L[r, r]
        for r in range(m - 1, -1, -1):
            acc = z[r]
            for t in range(r + 1, m):
                acc -= L[t, r] * K[i, t]
            K[i, r] = acc / L[r, r]
    innov = y.copy()
    for r in range(m):
        for j in range(D):
            innov[r] -= H[r, j] * dx[j]
    dx_new = dx.copy()
    for i in range(D):
        for r in range(m):
            dx_new[i] += K[i, r] * innov[r]
    P_new = np.empty((D, D))
    for i in range(D):
        for j in range(i, D):
            acc = P[i, j]
            for r in range(m):
                acc -= K[i, r] * PHT[j, r]
            P_new[i, j] = acc
    for i in range(D):
        for j in range(i + 1, D):
            a = 0.5 * (P_new[i, j] + P[j, i] - _dot_row(K, PHT, j, i, m))
            P_new[i, j] = a
            P_new[j, i] = a
    return P_new, dx_new


@njit(cache=True)
def _dot_row(K, PHT, i, j, m):
    acc = 0.0
    for r in range(m):
        acc += K[i, r] * PHT[j, r]
    return acc


# Non-zero columns of each row of Φ (fixed structure, see :func:`transition`).
_PHI_COLS = np.array([
    [0, 3, -1, -1, -1, -1, -1], [1, 4, -1, -1, -1, -1, -1], [2, 5, -1, -1, -1, -1, -1],
    [3, 7, 8, 9, 10, 11, -1], [4, 6, 8, 9, 10, 11, -1], [5, 6, 7, 9, 10, 11, -1],
    [6, 12, 13, 14, -1, -1, -1], [7, 12, 13, 14, -1, -1, -1], [8, 12, 13, 14, -1, -1, -1],
    [9, -1, -1, -1, -1, -1, -1], [10, -1, -1, -1, -1, -1, -1], [11, -1, -1, -1, -1, -1, -1],
    [12, -1, -1, -1, -1, -1, -1], [13, -1, -1, -1, -1, -1, -1], [14, -1, -1, -1, -1, -1, -1],
], dtype=np.int64)


@njit(cache=True)
def predict_cov(P, Phi, Qd, cols):
    """``Φ P Φᵀ + Q`` using the fixed sparsity of ``Φ`` (``cols``: its non-zero
    columns per row, -1 padded; one row per state, clones included)."""
    D = P.shape[0]
    M = np.zeros((D, D))
    for i in range(D):
        for t in range(cols.shape[1]):
            j = cols[i, t]
            if j < 0:
                break
            f = Phi[i, j]
            for c in range(D):
                M[i, c] += f * P[j, c]
    out = Qd.copy()
    for i in range(D):
        for t in range(cols.shape[1]):
            j = cols[i, t]
            if j < 0:
                break
            f = Phi[i, j]
            for r in range(D):
                out[r, i] += M[r, j] * f
    return out


@njit(cache=True)
def shape_noise(Q, R, dt, noise, gscale, qv_add, qa_add):
    """Per-sample changes to ``Q`` in place: the gyro density on body axis ``i``
    scaled by ``√gscale[i]`` (``Q_θ = n_ω² Δt R diag(gscale) Rᵀ``, the trust-limit
    inflation), and ``qv_add`` added to the velocity variances and ``qa_add`` to the
    tilt variances (a bridged gap: nothing observes a heading loosened there, which
    a smoother would spend on misfit elsewhere; :mod:`footnav.preprocessing.gaps`)."""
    if gscale[0] != 1.0 or gscale[1] != 1.0 or gscale[2] != 1.0:
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for t in range(3):
                    acc += R[i, t] * gscale[t] * R[j, t]
                Q[6 + i, 6 + j] = noise[1] * dt * acc
    for i in range(3):
        Q[3 + i, 3 + i] += qv_add
    for i in range(2):
        Q[6 + i, 6 + i] += qa_add


@njit(cache=True)
def zupt_nis(P, v, zupt_var):
    """Normalised innovation squared ``yᵀ S⁻¹ y`` of the ZUPT alone (``y = -v``,
    ``S = P_vv + σ² I``), the chi-square (3 dof) statistic of the gate."""
    S = P[3:6, 3:6].copy()
    for i in range(3):
        S[i, i] += zupt_var
    Si = np.linalg.inv(S)
    acc = 0.0
    for i in range(3):
        for j in range(3):
            acc += v[i] * Si[i, j] * v[j]
    return acc


@njit(cache=True)
def gated_update(P, dx, y, H, Rm, nu, S, gate):
    """The update ``y = H δx + ν`` (``R = Rm``) unless its chi-square statistic
    ``nis = νᵀ S⁻¹ ν`` (``ν`` the innovation, ``S`` its covariance with any slack)
    exceeds ``gate > 0``. Returns ``(applied, nis, P, dx)``."""
    nis = nu @ np.linalg.solve(S, nu)
    if gate > 0.0 and nis > gate:
        return False, nis, P, dx
    P, dx = fast_update(P, dx, y, H, Rm)
    return True, nis, P, dx


@njit(cache=True)
def anchor_update(P, dx, p_nom, a_pos, a_var, gate, slack):
    """Anchor (known position in the filter's frame) update. ``a_pos`` (3,) with a
    NaN height for a horizontal anchor (then 2 rows): ``y = a - p̂ = δp + ν``,
    ``R = σ² I``. Returns ``(applied, nis, P, dx)``; with ``gate > 0`` the update is
    not applied when ``nis = νᵀ (H P Hᵀ + R + slack² I)⁻¹ ν > gate`` (chi-square,
    2 or 3 dof; ``ν = y - H dx``; ``slack`` m, the drift the filter's covariance
    does not model, :mod:`footnav.estimators.ekf_anchors`)."""
    m = 2 if np.isnan(a_pos[2]) else 3
    H = np.zeros((m, P.shape[0]))
    Rm = np.zeros((m, m))
    y = np.zeros(m)
    nu = np.zeros(m)
    S = np.zeros((m, m))
    for i in range(m):
        H[i, i] = 1.0
        Rm[i, i] = a_var
        y[i] = a_pos[i] - p_nom[i]
        nu[i] = y[i] - dx[i]
        for j in range(m):
            S[i, j] = P[i, j]
        S[i, i] += a_var + slack * slack
    return gated_update(P, dx, y, H, Rm, nu, S, gate)


@njit(cache=True)
def embed_transition(Phi, Qd, D):
    """``Φ`` and ``Q`` (15, 15) of the navigation states widened to ``D`` states:
    a cloned position is constant (``Φ = I``, ``Q = 0`` on its block)."""
    Phi_D = np.eye(D)
    Q_D = np.zeros((D, D))
    for i in range(15):
        for j in range(15):
            Phi_D[i, j] = Phi[i, j]
            Q_D[i, j] = Qd[i, j]
    return Phi_D, Q_D


@njit(cache=True)
def clone_update(P, dx, p_nom, c_nom, slot, var, gate, slack):
    """``p - c = 0``, the position against the clone in ``slot`` (states
    ``15 + 3 slot …``), ``R = var I``: ``y = p̂ - ĉ = -δp + δc + ν``. Used to tie
    a clone to the position (``var`` tiny, no gate) and for a revisit (chi-square
    gated like an anchor, :func:`anchor_update`). Returns ``(applied, nis, P, dx)``."""
    D = P.shape[0]
    o = 15 + 3 * slot
    H = np.zeros((3, D))
    Rm = np.zeros((3, 3))
    y = np.zeros(3)
    nu = np.zeros(3)
    S = np.zeros((3, 3))
    for i in range(3):
        H[i, i] = -1.0
        H[i, o + i] = 1.0
        Rm[i, i] = var
        y[i] = p_nom[i] - c_nom[i]
        nu[i] = y[i] + dx[i] - dx[o + i]
    for i in range(3):
        for j in range(3):
            S[i, j] = P[i, j] - P[i, o + j] - P[o + i, j] + P[o + i, o + j]
        S[i, i] += var + slack * slack
    return gated_update(P, dx, y, H, Rm, nu, S, gate)


@njit(cache=True)
def filter_step(k, pos, vel, quat, ba, bg, P, gyro, accel, dt, zv, mag, mag_sched, noise, g, zupt_var, zaru,
                zaru_var, heading_ref, dip_ref, dip_tol, mag_var, n_active, pyshoe_position, order, gscale,
                qv_add, qa_add, gate, gate_allow, keep_after, rejected_run, since, status, replay,
                anc_idx, anc_pos, anc_var, anc_gate, anc_cum, anc_status, anc_nis,
                cols, rev_at, rev_rows, rev_var, c_nom, tie_var, rev_status, rev_nis, bridge):
    """Predict sample ``k`` from ``k-1`` and apply its updates; writes the nominal
    state at ``k``. ``status[k]``: 0 no ZUPT, 1 applied, 2 rejected by the gate
    (with ``replay`` the stored decision is repeated); the gate may reject at most
    ``gate_allow[k]`` ZUPTs of one stance (``rejected_run`` counts them), after
    which the rest of that stance is applied, and none once ``since`` (s since the
    last applied ZUPT) reaches ``keep_after`` (> 0). Returns ``(P, P_pred, Φ, dx,
    rejected_run, since)``. ``anc_idx[k] >= 0``: anchor of that index (row of
    ``anc_pos`` / ``anc_var``) at sample ``k``, after the stance updates;
    ``anc_status`` 1 applied, 2 rejected by the gate (replayed like the ZUPTs),
    ``anc_nis`` its normalised innovation. ``anc_gate`` (5,): chi-square
    threshold, slack floor (m), slack per metre of path, and (state) the path
    length ``anc_cum`` (N,) at the last applied anchor and 1.0 when the previous
    anchor was rejected (the next is then applied ungated), and the drift
    density ``q`` (m/√m): the horizontal position variance grows by
    ``q² (anc_cum[k] - anc_cum[k-1])`` per step; the slack is
    ``floor + per_m × (anc_cum[k] - last)``.

    Revisits (stochastic cloning, :mod:`footnav.estimators.ekf_anchors`): ``P`` is
    ``D × D`` with ``D = 15 + 3 C`` (``C`` clone slots, ``c_nom`` (C, 3) their
    nominal positions, ``cols`` the sparsity of ``Φ`` for ``D`` states);
    ``rev_at[k] = (slot tied at k or -1, revisit row measured at k or -1)``;
    ``rev_rows[r] = (slot, sample of t1, next revisit measured at k or -1)``,
    ``rev_var[r]`` m²; the tie has
    variance ``tie_var``; a revisit's gate slack runs over the path since the last
    applied constraint, at most the loop's length; ``rev_status`` / ``rev_nis``
    as for the anchors.

    ``bridge[k]``: 0 the interval is integrated by ``order``; 1 it is a gap whose
    bounding samples tell the motion (trapezoid, their mean); 2 a gap whose motion
    is unknown (attitude and velocity kept, :mod:`footnav.preprocessing.gaps`)."""
    quad = bridge[k] == 0 and order == 2 and k >= 2 and 0.125 * dt[k - 1] <= dt[k] <= 8.0 * dt[k - 1]
    if bridge[k] == 2:
        p, v, q, R, f_n = strapdown_step_neutral(pos[k - 1], vel[k - 1], quat[k - 1], dt[k], g)
    elif quad:
        p, v, q, R, f_n = strapdown_step_quadratic(pos[k - 1], vel[k - 1], quat[k - 1], vel[k - 2], quat[k - 2],
                                                   gyro[k - 2], gyro[k - 1], gyro[k], accel[k - 2], accel[k - 1],
                                                   accel[k], bg[k - 1], ba[k - 1], dt[k - 1], dt[k], g)
    elif order == 1 or bridge[k] == 1:
        p, v, q, R, f_n = strapdown_step_trapezoid(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k - 1], gyro[k],
                                                   accel[k - 1], accel[k], bg[k - 1], ba[k - 1], dt[k], g)
    elif order == 3:  # interval means (ImuStream.sampling == "interval")
        p, v, q, R, f_n = strapdown_step_increment(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k - 1], gyro[k],
                                                   accel[k - 1], accel[k], bg[k - 1], ba[k - 1], dt[k - 1], dt[k], g)
    else:
        p, v, q, R, f_n = strapdown_step(pos[k - 1], vel[k - 1], quat[k - 1], gyro[k], accel[k],
                                         bg[k - 1], ba[k - 1], dt[k], g, pyshoe_position)
    b_a = ba[k - 1].copy()
    b_g = bg[k - 1].copy()
    Phi, Qd = transition(R, f_n, dt[k], noise)
    shape_noise(Qd, R, dt[k], noise, gscale[k], qv_add[k], qa_add[k])
    D = P.shape[0]
    if D > 15:
        Phi, Qd = embed_transition(Phi, Qd, D)
    P = predict_cov(P, Phi, Qd, cols)
    if anc_gate[5] > 0.0:  # with anchors: horizontal position random walk per metre walked
        dq = anc_gate[5] * anc_gate[5] * (anc_cum[k] - anc_cum[k - 1])
        P[0, 0] += dq
        P[1, 1] += dq
    P_pred = P
    dx = np.zeros(D)
    since += dt[k]
    if zv[k]:
        if replay:
            apply = status[k] == 1
        else:
            apply = True
            if (gate > 0.0 and rejected_run < gate_allow[k] and (keep_after <= 0.0 or since < keep_after)
                    and zupt_nis(P, v, zupt_var) > gate):
                apply = False
            if apply:
                status[k] = 1
            else:
                status[k] = 2
                rejected_run += 1
        if apply:
            since = 0.0
            y, H, Rm = zupt_measurement(v, gyro[k], b_g, zupt_var, zaru[k], zaru_var[k], D)
            P, dx = fast_update(P, dx, y, H, Rm)
    else:
        rejected_run = 0
    if mag_sched[k]:
        ok, y, H, Rm = mag_measurement(q, mag[k], heading_ref, dip_ref, dip_tol, mag_var, D)
        if ok:
            P, dx = fast_update(P, dx, y, H, Rm)
    a = anc_idx[k]
    if a >= 0:
        if replay:
            if anc_status[a] == 1:
                _ok, _nis, P, dx = anchor_update(P, dx, p, anc_pos[a], anc_var[a], 0.0, 0.0)
        else:
            slack = anc_gate[1] + anc_gate[2] * (anc_cum[k] - anc_gate[3])
            # right after a rejected anchor the gate is off: two anchors in a row
            # against the filter say the filter drifted, not that both are wrong
            g_on = anc_gate[0] if anc_gate[4] == 0.0 else 0.0
            ok, nis, P, dx = anchor_update(P, dx, p, anc_pos[a], anc_var[a], g_on, slack)
            anc_status[a] = 1 if ok else 2
            anc_gate[4] = 0.0 if ok else 1.0
            anc_nis[a] = nis
            if ok:
                anc_gate[3] = anc_cum[k]
    if D > 15:
        r = rev_at[k, 1]
        while r >= 0:
            slot = rev_rows[r, 0]
            if replay:
                if rev_status[r] == 1:
                    _ok, _nis, P, dx = clone_update(P, dx, p, c_nom[slot], slot, rev_var[r], 0.0, 0.0)
            else:
                loop = anc_cum[k] - anc_cum[rev_rows[r, 1]]
                slack = anc_gate[1] + anc_gate[2] * min(loop, anc_cum[k] - anc_gate[3])
                g_on = anc_gate[0] if anc_gate[4] == 0.0 else 0.0
                ok, nis, P, dx = clone_update(P, dx, p, c_nom[slot], slot, rev_var[r], g_on, slack)
                rev_status[r] = 1 if ok else 2
                anc_gate[4] = 0.0 if ok else 1.0
                rev_nis[r] = nis
                if ok:
                    anc_gate[3] = anc_cum[k]
            r = rev_rows[r, 2]
        slot = rev_at[k, 0]
        if slot >= 0:  # clone the position: the clone's nominal is p̂ now, then tied to it
            for i in range(3):
                c_nom[slot, i] = p[i]
            _ok, _nis, P, dx = clone_update(P, dx, p, c_nom[slot], slot, tie_var, 0.0, 0.0)
        for c in range(c_nom.shape[0]):
            for i in range(3):
                c_nom[c, i] += dx[15 + 3 * c + i]
    apply_correction(p, v, q, b_a, b_g, dx, n_active)
    pos[k] = p
    vel[k] = v
    quat[k] = q
    ba[k] = b_a
    bg[k] = b_g
    return P, P_pred, Phi, dx, rejected_run, since


@njit(cache=True)
def segment_ends(zv, cut_stance, max_seg):
    """Last sample of each smoothing segment: the end of every stance of at least
    ``cut_stance`` samples, and after ``max_seg`` samples regardless; the last
    sample closes the last segment."""
    n = zv.shape[0]
    ends = np.empty(n, np.int64)
    m = 0
    run = 0
    start = 0
    for k in range(n):
        run = run + 1 if zv[k] else 0
        stance_end = zv[k] and run >= cut_stance and (k + 1 == n or not zv[k + 1])
        if stance_end or k - start + 1 == max_seg or k + 1 == n:
            ends[m] = k
            m += 1
            start = k + 1
    return ends[:m].copy()


@njit(cache=True)
def run_filter(gyro, accel, dt, zv, mag, mag_sched, q0, P0, noise, g, zupt_var, zaru, zaru_var,
               heading_ref, dip_ref, dip_tol, mag_var, n_active, smooth, cut_stance, max_seg, pyshoe_position,
               order, gscale, qv_add, qa_add, gate, gate_allow, keep_after, anc_idx, anc_pos, anc_var, anc_gate,
               anc_cum, anc_status, anc_nis, rev_at, rev_rows, rev_var, tie_var, rev_status, rev_nis, act, bridge):
    """Forward filter over all samples (``zaru`` (N,) bool: the samples whose ZUPT
    also carries the zero-angular-rate rows, ``zaru_var`` (N,) their variance); with
    ``smooth``, a full-walk RTS pass
    (:mod:`footnav.estimators.rts`: segments of at most ``max_seg`` samples, each
    re-filtered from a stored checkpoint and linked to the next, so memory holds
    one segment's matrices plus one 15×15 checkpoint per segment). Returns the
    nominal states, position covariances (N, 3, 3), bias variances (N, 6: accel
    xyz, gyro xyz) and the ZUPT status per sample (0 none, 1 applied, 2 gated);
    the anchors' decisions and statistics are written into ``anc_status`` and
    ``anc_nis`` (see :func:`filter_step`). With revisits ``P0`` is ``D × D``
    (``D = 15 + 3 C``, clone blocks free and uncorrelated), the revisits' decisions
    go to ``rev_status`` / ``rev_nis``, the clones' nominal positions are
    checkpointed with the covariance, and the smoother runs over the states
    ``act`` (the active navigation states and the clones)."""
    n = gyro.shape[0]
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    quat = np.zeros((n, 4))
    ba = np.zeros((n, 3))
    bg = np.zeros((n, 3))
    pos_cov = np.zeros((n, 3, 3))
    bias_var = np.zeros((n, 6))
    status = np.zeros(n, np.int8)
    quat[0] = q0
    if zv[0]:
        status[0] = 1
    P = P0.copy()
    D = P0.shape[0]
    n_cl = (D - 15) // 3
    cols = np.full((D, _PHI_COLS.shape[1]), -1, np.int64)
    cols[:15] = _PHI_COLS
    for i in range(15, D):
        cols[i, 0] = i
    c_nom = np.zeros((n_cl, 3))
    ends = segment_ends(zv, cut_stance, max_seg) if smooth else np.zeros(0, np.int64)
    checkpoints = np.zeros((ends.shape[0], D, D))
    c_checks = np.zeros((ends.shape[0], n_cl, 3))
    seg = 0
    if smooth and ends.shape[0] > 0:
        checkpoints[0] = P0
    pos_cov[0] = P[0:3, 0:3]
    for i in range(6):
        bias_var[0, i] = P[9 + i, 9 + i]
    rejected_run = 0
    since = 0.0
    for k in range(1, n):
        P, P_pred, Phi, dx, rejected_run, since = filter_step(
            k, pos, vel, quat, ba, bg, P, gyro, accel, dt, zv, mag, mag_sched, noise, g, zupt_var, zaru, zaru_var,
            heading_ref, dip_ref, dip_tol, mag_var, n_active, pyshoe_position, order, gscale, qv_add, qa_add,
            gate, gate_allow, keep_after, rejected_run, since, status, False,
            anc_idx, anc_pos, anc_var, anc_gate, anc_cum, anc_status, anc_nis,
            cols, rev_at, rev_rows, rev_var, c_nom, tie_var, rev_status, rev_nis, bridge)
        pos_cov[k] = P[0:3, 0:3]
        for i in range(6):
            bias_var[k, i] = P[9 + i, 9 + i]
        if smooth and k == ends[seg] and seg + 1 < ends.shape[0]:
            seg += 1
            checkpoints[seg] = P  # filtered covariance at the sample before segment seg
            c_checks[seg] = c_nom
    if not smooth:
        return pos, vel, quat, ba, bg, pos_cov, bias_var, status
    # backward: segments last to first, each re-filtered from its checkpoint
    nb = 0
    for m in range(ends.shape[0]):
        first = 0 if m == 0 else ends[m - 1] + 1
        nb = max(nb, ends[m] - first + 1)
    Pf_buf = np.zeros((nb, D, D))
    Pp_buf = np.zeros((nb, D, D))
    Phi_buf = np.zeros((nb, D, D))
    dx_buf = np.zeros((nb, D))
    cov_buf = np.zeros((nb, D, D))
    link_Phi = np.eye(D)
    link_Pp = np.eye(D)
    link_dx = np.zeros(D)
    e_next = np.zeros(D)
    Ps_next = np.zeros((D, D))
    for m in range(ends.shape[0] - 1, -1, -1):
        first = 0 if m == 0 else ends[m - 1] + 1
        last = ends[m]
        P = checkpoints[m].copy()
        c_nom = c_checks[m].copy()
        j0 = 0
        if first == 0:
            Pf_buf[0] = P0
            j0 = 1
        for k in range(first + j0, last + 1):
            P, P_pred, Phi, dx, _r, _s = filter_step(
                k, pos, vel, quat, ba, bg, P, gyro, accel, dt, zv, mag, mag_sched, noise, g, zupt_var, zaru,
                zaru_var, heading_ref, dip_ref, dip_tol, mag_var, n_active, pyshoe_position, order, gscale,
                qv_add, qa_add, gate, gate_allow, keep_after, 0, 0.0, status, True,
                anc_idx, anc_pos, anc_var, anc_gate, anc_cum, anc_status, anc_nis,
                cols, rev_at, rev_rows, rev_var, c_nom, tie_var, rev_status, rev_nis, bridge)
            j = k - first
            Pf_buf[j] = P
            Pp_buf[j] = P_pred
            Phi_buf[j] = Phi
            dx_buf[j] = dx
        e_end, Ps_end = link_step(Pf_buf[last - first], link_Phi, link_Pp, link_dx, e_next, Ps_next, act,
                                  m == ends.shape[0] - 1)
        e_next, Ps_next = smooth_segment(first, last, Pf_buf, Pp_buf, Phi_buf, dx_buf, n_active, act, pos, vel,
                                         quat, ba, bg, cov_buf, e_end, Ps_end)
        for kk in range(first, last + 1):
            pos_cov[kk] = cov_buf[kk - first, 0:3, 0:3]
            for i in range(6):
                bias_var[kk, i] = cov_buf[kk - first, 9 + i, 9 + i]
        link_Phi = Phi_buf[0].copy()
        link_Pp = Pp_buf[0].copy()
        link_dx = dx_buf[0].copy()
    return pos, vel, quat, ba, bg, pos_cov, bias_var, status
