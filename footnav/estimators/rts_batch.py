"""The EKF-RTS's linear model solved as one batch least-squares: the independent
check of the recursion in :mod:`footnav.estimators.rts` (tests and
benchmarks/ekf_rts_check.py use it; no estimator does).

Around the forward filter's output ``x̂_k`` the smoother solves a linear
Gaussian problem in the errors ``z_k`` of the filtered states (9 or 15 of them):

    z_0 ~ N(0, P_0)
    z_k = Φ_k z_{k-1} - dx_k + w_k,   w_k ~ N(0, Q_k)   (dx_k: the correction
                                                        injected at k)
    -v̂_k = z_v,k + ν_k,   ν_k ~ N(0, σ² I)              (every applied ZUPT)

(``-v̂_k`` with the filtered velocity: the update was ``-v̂⁻_k`` on the predicted
error, and ``v̂_k = v̂⁻_k + dx_v,k``). The RTS recursion gives the MAP ``z`` of
this problem; here it is found at once from the KKT system of
``min |z_0|²_{P_0⁻¹} + Σ |w_k|²_{Q_k⁻¹} + Σ |v̂_k + z_v,k|²/σ²`` subject to the
dynamics, sparse, with ``w_k`` in the rows where ``Q_k`` is not zero (velocity,
attitude and, with biases, the bias rows). Magnetometer and anchor updates are
not modelled: use it on runs without them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from footnav.errors import ConfigError
from footnav.estimators.ekf import INTEGRATION_ORDERS
from footnav.estimators.ekf_kernel import _PHI_COLS, filter_step



@dataclass
class LinearModel:
    """What defines the smoother's linear problem (module docstring): ``phi``,
    ``q`` (N, na, na; index 0 unused), ``dx`` (N, na), ``applied`` (N,) bool
    (ZUPT applied), ``P0`` (na, na), ``zupt_var`` (m²/s²), and the forward
    filter's nominal ``position`` and ``velocity`` (N, 3), not re-based."""

    phi: np.ndarray
    q: np.ndarray
    dx: np.ndarray
    applied: np.ndarray
    P0: np.ndarray
    zupt_var: float
    position: np.ndarray
    velocity: np.ndarray


def linear_model(est, recording) -> LinearModel:
    """Replay ``est``'s (a :class:`~footnav.estimators.ekf.ZuptEKF`) forward filter
    on ``recording`` sample by sample and keep ``Φ_k``, ``Q_k = P⁻_k - Φ_k P_{k-1}
    Φ_kᵀ``, the corrections and the ZUPT decisions."""
    if est.mag_heading or est.zaru:
        raise ConfigError("rts_batch models ZUPTs only: switch mag_heading and zaru off")
    inp = est._inputs(recording)
    n = inp["zv"].shape[0]
    na = inp["n_active"]
    pos, vel, ba, bg = (np.zeros((n, 3)) for _ in range(4))
    quat = np.zeros((n, 4))
    quat[0] = inp["q0"]
    status = np.zeros(n, np.int8)
    P = inp["P0"].copy()
    phi, q, dx = np.zeros((n, na, na)), np.zeros((n, na, na)), np.zeros((n, na))
    no_anchor = (np.full(n, -1, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(6), np.zeros(n),
                 np.zeros(0, np.int8), np.zeros(0))
    no_revisit = (_PHI_COLS, np.full((n, 2), -1, np.int64), np.zeros((0, 3), np.int64), np.zeros(0),
                  np.zeros((0, 3)), 0.0, np.zeros(0, np.int8), np.zeros(0))
    allow, keep = est._gate_allow(inp["zv"], inp["period"]), est._keep_after(inp["zv"], inp["dt"])
    run, since = 0, 0.0
    for k in range(1, n):
        prev = P
        P, Pp, Phi, d, run, since = filter_step(
            k, pos, vel, quat, ba, bg, P, inp["gyro"], inp["accel"], inp["dt"], inp["zv"], inp["mag"],
            inp["mag_sched"], inp["noise"], float(est.gravity), float(est.zupt_sigma) ** 2, inp["zaru"], inp["zaru_var"], 0.0, 0.0,
            1.0, 1.0, na, est.position_update == "pyshoe", INTEGRATION_ORDERS[inp["integration"]], inp["gscale"],
            inp["qv_add"], inp["qa_add"], inp["gate"], allow, keep, run, since, status, False, *no_anchor, *no_revisit,
            inp["bridge"])
        phi[k] = Phi[:na, :na]
        q[k] = (Pp - Phi @ prev @ Phi.T)[:na, :na]
        dx[k] = d[:na]
    applied = status == 1
    applied[0] = False
    return LinearModel(phi, q, dx, applied, inp["P0"][:na, :na].copy(), float(est.zupt_sigma) ** 2, pos, vel)


def batch_smooth(model: LinearModel) -> np.ndarray:
    """The MAP errors ``z`` (N, na) of the filtered states, by one sparse KKT solve
    (module docstring). The smoothed state is the filtered one corrected by ``z``
    (positions and velocities add; attitude ``exp(z_θ) ⊗ q``)."""
    n, na = model.dx.shape
    noisy = np.arange(3, na)  # the rows Q reaches: velocity, attitude and the biases (not position)
    m = len(noisy)
    nz, nw = na * n, m * (n - 1)
    rows, cols, vals = [], [], []

    def block(r0, c0, M):
        r, c = np.nonzero(M)
        rows.append(r + r0), cols.append(c + c0), vals.append(M[r, c])

    block(0, 0, np.linalg.inv(model.P0))
    g = np.zeros(nz + nw)
    ones = np.eye(3) / model.zupt_var
    for k in range(1, n):
        block(nz + m * (k - 1), nz + m * (k - 1), np.linalg.inv(model.q[k][np.ix_(noisy, noisy)]))
        if model.applied[k]:
            block(na * k + 3, na * k + 3, ones)
            g[na * k + 3:na * k + 6] = -model.velocity[k] / model.zupt_var
    H = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nz + nw, nz + nw))
    rows, cols, vals = [], [], []
    b = np.zeros(na * (n - 1))
    G = -np.eye(na)[:, noisy]
    for k in range(1, n):
        o = na * (k - 1)
        block(o, na * k, np.eye(na))
        block(o, na * (k - 1), -model.phi[k])
        block(o, nz + m * (k - 1), G)
        b[o:o + na] = -model.dx[k]
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(na * (n - 1), nz + nw))
    sol = spl.spsolve(sp.bmat([[H, A.T], [A, None]]).tocsc(), np.concatenate([g, b]))
    return sol[:nz].reshape(n, na)


__all__ = ["LinearModel", "linear_model", "batch_smooth"]
