"""Segment-wise Rauch-Tung-Striebel smoothing of the error-state ZUPT EKF.

An error-state filter injects each correction ``dx_k`` into its nominal state and
resets the error estimate to zero, so the prediction of the error from ``k`` to
``k+1`` is zero, not ``Φ_k dx_k`` as a textbook (and ``filterpy.kalman.rts_smoother``)
assumes; the smoother therefore runs on the corrections. With ``P_k`` the filtered
and ``P⁻_{k+1} = Φ_k P_k Φ_kᵀ + Q_k`` the predicted error covariance, the smoothed
error ``e_k`` of the filtered nominal state obeys, backwards from ``e_end = 0``:

    C_k   = P_k Φ_kᵀ (P⁻_{k+1})⁻¹
    e_k   = C_k (e_{k+1} + dx_{k+1})          (dx_{k+1}: the update at k+1, 0 if none)
    Pˢ_k  = P_k + C_k (Pˢ_{k+1} - P⁻_{k+1}) C_kᵀ

and the smoothed state is the filtered nominal state corrected by ``e_k``.

Whole walk, bounded memory: the recursion runs over the whole walk, so heading,
attitude and bias information flows back across every stance. It is organised in
segments (from the end of one long stance to the end of the next): the forward
filter stores one 15 × 15 checkpoint (the filtered covariance before each
segment) and the per-sample ZUPT decisions; the backward pass then re-filters one
segment at a time from its checkpoint, last segment first (the filter is
deterministic, so the re-run repeats the forward pass exactly), runs the
recursion over it starting from the smoothed error handed back by the later
segment (:func:`link_step`), and hands its first sample's smoothed error and
covariance to the earlier one. Memory: one segment's ``Φ, P, P⁻`` plus a
checkpoint per segment, never an N × 15 × 15 history; work: two forward passes
and one backward pass.

Only the first ``n_active`` error states enter the solve (9 when the bias states
are switched off and their covariance is exactly zero).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from footnav.rotations.kernels import quat_from_rotvec, quat_multiply, quat_normalize


@njit(cache=True)
def apply_correction(p, v, q, ba, bg, e, n_active):
    """Correct one nominal state in place by the error estimate ``e`` (15,)."""
    for i in range(3):
        p[i] += e[i]
        v[i] += e[3 + i]
    q[:] = quat_normalize(quat_multiply(quat_from_rotvec(e[6:9]), q))
    if n_active > 9:
        for i in range(3):
            ba[i] += e[9 + i]
            bg[i] += e[12 + i]


@njit(cache=True)
def right_solve_spd(B, S):
    """``B S⁻¹`` for a symmetric positive-definite ``S`` (m, m) and ``B`` (r, m), by
    Cholesky factorisation and explicit loops (small matrices: no BLAS/LAPACK
    call overhead)."""
    m = S.shape[0]
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = S[i, j]
            for t in range(j):
                acc -= L[i, t] * L[j, t]
            if i == j:
                L[i, i] = np.sqrt(acc) if acc > 0.0 else 1e-300
            else:
                L[i, j] = acc / L[j, j]
    # solve L Lᵀ Xᵀ = Bᵀ for all right-hand sides at once (rows of Y are contiguous)
    r_count = B.shape[0]
    Y = np.ascontiguousarray(B.T).copy()  # (m, r)
    for r in range(m):
        for t in range(r):
            f = L[r, t]
            for i in range(r_count):
                Y[r, i] -= f * Y[t, i]
        inv = 1.0 / L[r, r]
        for i in range(r_count):
            Y[r, i] *= inv
    for r in range(m - 1, -1, -1):
        for t in range(r + 1, m):
            f = L[t, r]
            for i in range(r_count):
                Y[r, i] -= f * Y[t, i]
        inv = 1.0 / L[r, r]
        for i in range(r_count):
            Y[r, i] *= inv
    return Y.T.copy()


@njit(cache=True)
def _matmul(A, B):
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for t in range(k):
            a = A[i, t]
            for j in range(m):
                out[i, j] += a * B[t, j]
    return out


@njit(cache=True)
def rts_gain_step(Pk, Phi_next, Pp_next, dx_next, e_next, Ps_next, act):
    """One backward RTS step over the error states ``act`` (indices, ascending):
    with ``C = P_k Φᵀ (P⁻_{k+1})⁻¹`` on those states, returns ``e_k = C (e_{k+1} +
    dx_{k+1})`` (D,) and ``Pˢ_k = P_k + C (Pˢ_{k+1} - P⁻_{k+1}) Cᵀ`` (D, D), zero
    outside them."""
    na = act.shape[0]
    D = Pk.shape[0]
    A = np.zeros((na, na))  # P_k Φᵀ, skipping the zeros of the sparse Φ
    for i in range(na):
        ai = act[i]
        for t in range(na):
            at = act[t]
            f = Phi_next[ai, at]
            if f != 0.0:
                for r in range(na):
                    A[r, i] += Pk[act[r], at] * f
    S = np.empty((na, na))
    for i in range(na):
        for j in range(na):
            S[i, j] = Pp_next[act[i], act[j]]
    C = right_solve_spd(A, S)
    e = np.zeros(D)
    for i in range(na):
        acc = 0.0
        for t in range(na):
            at = act[t]
            acc += C[i, t] * (e_next[at] + dx_next[at])
        e[act[i]] = acc
    Dm = np.empty((na, na))
    for i in range(na):
        for j in range(na):
            Dm[i, j] = Ps_next[act[i], act[j]] - Pp_next[act[i], act[j]]
    CD = _matmul(C, Dm)
    Ps = np.zeros((D, D))
    for r in range(na):
        ar = act[r]
        for c in range(r, na):
            ac = act[c]
            acc = Pk[ar, ac]
            for t in range(na):
                acc += CD[r, t] * C[c, t]
            Ps[ar, ac] = acc
            Ps[ac, ar] = acc
    return e, Ps


@njit(cache=True)
def link_step(Pf_last, link_Phi, link_Pp, link_dx, e_next, Ps_next, act, is_last):
    """The smoothed error and covariance at a segment's last sample: the filtered
    ones (zero error) at the walk's end, else one RTS step from the next
    segment's first sample (``link_*``: its transition, predicted covariance and
    update)."""
    if is_last:
        return np.zeros(Pf_last.shape[0]), Pf_last.copy()
    return rts_gain_step(Pf_last, link_Phi, link_Pp, link_dx, e_next, Ps_next, act)


@njit(cache=True)
def smooth_segment(start, stop, Pf, Pp, Phi, dx, n_active, act, pos, vel, quat, ba, bg, cov_out, e_end, Ps_end):
    """Smooth samples ``start..stop`` (inclusive) in place, given the smoothed error
    ``e_end`` and covariance ``Ps_end`` at ``stop``.

    ``Pf, Pp, Phi, dx`` hold, at local index ``j = k - start``, the filtered
    covariance, the predicted covariance, the transition into sample ``k`` and the
    update applied at ``k``. ``pos, vel, quat, ba, bg`` (global arrays) hold the
    filtered nominal states and receive the smoothed ones; ``cov_out[j]`` (15, 15)
    receives the smoothed covariance; ``act``: the smoothed error states (the first
    ``n_active`` and any clones; the clones' corrections are not needed). Returns the smoothed error and covariance at
    ``start`` (the next, earlier, segment's link).
    """
    na = n_active
    L = stop - start + 1
    e_next = e_end.copy()
    Ps_next = Ps_end.copy()
    cov_out[L - 1] = Ps_end
    apply_correction(pos[stop], vel[stop], quat[stop], ba[stop], bg[stop], e_end, na)
    for j in range(L - 2, -1, -1):
        k = start + j
        e, Ps = rts_gain_step(Pf[j], Phi[j + 1], Pp[j + 1], dx[j + 1], e_next, Ps_next, act)
        apply_correction(pos[k], vel[k], quat[k], ba[k], bg[k], e, na)
        cov_out[j] = Ps
        e_next = e
        Ps_next = Ps
    return e_next, Ps_next


def smooth_segment_reference(Pf, Pp, Phi, dx, n_active, act=None):
    """The same recursion in plain numpy over lists (the readable reference) on
    the states ``act`` (default the first ``n_active``): returns the smoothed
    errors (L, D) and covariances (L, D, D)."""
    act = np.arange(n_active) if act is None else np.asarray(act)
    ix = np.ix_(act, act)
    L = len(Pf)
    D = Pf[0].shape[0]
    errors = np.zeros((L, D))
    covs = np.zeros((L, D, D))
    covs[-1] = Pf[-1]
    e_next = np.zeros(len(act))
    Ps_next = Pf[-1][ix]
    for j in range(L - 2, -1, -1):
        Pk = Pf[j][ix]
        Ppn = Pp[j + 1][ix]
        C = np.linalg.solve(Ppn, (Pk @ Phi[j + 1][ix].T).T).T
        e = C @ (e_next + dx[j + 1][act])
        Ps = Pk + C @ (Ps_next - Ppn) @ C.T
        Ps = 0.5 * (Ps + Ps.T)
        errors[j, act] = e
        covs[j][ix] = Ps
        e_next, Ps_next = e, Ps
    return errors, covs


__all__ = ["smooth_segment", "smooth_segment_reference", "apply_correction", "link_step", "rts_gain_step"]
