"""The EKF-RTS against an independent solution of the same linear model: a sparse
batch least-squares (the KKT system of the whole window at once), with gated
ZUPTs, trust-limit inflation, a bridged gap in a swing and the segment cuts."""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from footnav.data.simulate import Gait, simulate
from footnav.detectors.labels import GivenStance
from footnav.estimators.ekf import ZuptEKF, ZuptEKFRTS
from footnav.estimators.ekf_kernel import filter_step

ORDER = {"hold": 0, "trapezoid": 1, "quadratic": 2}


def _forward_model(est: ZuptEKF, rec):
    """Replay the forward filter sample by sample and keep what defines the linear
    model around its output: ``Φ_k``, ``Q_k``, the injected correction ``dx_k``,
    the ZUPT decisions and the filtered velocities."""
    inp = est._inputs(rec)
    n = inp["zv"].shape[0]
    pos, vel, ba, bg = (np.zeros((n, 3)) for _ in range(4))
    quat = np.zeros((n, 4))
    quat[0] = inp["q0"]
    status = np.zeros(n, np.int8)
    P = inp["P0"].copy()
    phi, q, dx = [None], [None], [np.zeros(15)]
    no_anchor = (np.full(n, -1, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(6), np.zeros(n),
                 np.zeros(0, np.int8), np.zeros(0))
    allow, keep = est._gate_allow(inp["zv"], inp["period"]), est._keep_after(inp["zv"], inp["dt"])
    run, since = 0, 0.0
    for k in range(1, n):
        prev = P
        P, Pp, Phi, d, run, since = filter_step(
            k, pos, vel, quat, ba, bg, P, inp["gyro"], inp["accel"], inp["dt"], inp["zv"], inp["mag"],
            inp["mag_sched"], inp["noise"], float(est.gravity), est.zupt_sigma**2, False, 1.0, 0.0, 0.0, 1.0, 1.0,
            9, False, ORDER[est.integration], inp["gscale"], inp["qv_add"], inp["qa_add"], inp["gate"], allow, keep,
            run, since, status, False, *no_anchor)
        phi.append(Phi[:9, :9])
        q.append((Pp - Phi @ prev @ Phi.T)[:9, :9])
        dx.append(d[:9])
    return inp, pos, vel, status, phi, q, dx


def _batch_smoother(P0, phi, q, dx, status, vel, zupt_var):
    """Minimise ``|z_0|²_{P0⁻¹} + Σ |w_k|²_{Q_k⁻¹} + Σ_ZUPT |v̂_k + z_v,k|²/σ²`` subject to
    ``z_k = Φ_k z_{k-1} - dx_k + G w_k`` (``z_k``: the error of the filtered state at
    ``k``; ``w_k`` in the velocity and attitude rows, where ``Q`` lives) in one
    sparse KKT solve. Returns the smoothed errors (N, 9)."""
    n = len(phi)
    nz, nw = 9 * n, 6 * (n - 1)
    r, c, v = [], [], []
    P0i = np.linalg.inv(P0[:9, :9])
    for i, j in zip(*np.nonzero(P0i)):
        r.append(i), c.append(j), v.append(P0i[i, j])
    g = np.zeros(nz + nw)
    for k in range(1, n):
        Si = np.linalg.inv(q[k][3:9, 3:9])
        o = nz + 6 * (k - 1)
        for i in range(6):
            for j in range(6):
                r.append(o + i), c.append(o + j), v.append(Si[i, j])
        if status[k] == 1:
            for i in range(3):
                r.append(9 * k + 3 + i), c.append(9 * k + 3 + i), v.append(1.0 / zupt_var)
                g[9 * k + 3 + i] = -vel[k, i] / zupt_var
    H = sp.csr_matrix((v, (r, c)), shape=(nz + nw, nz + nw))
    r, c, v = [], [], []
    b = np.zeros(9 * (n - 1))
    for k in range(1, n):
        o = 9 * (k - 1)
        for i in range(9):
            r.append(o + i), c.append(9 * k + i), v.append(1.0)
            for j in np.flatnonzero(phi[k][i]):
                r.append(o + i), c.append(9 * (k - 1) + j), v.append(-phi[k][i, j])
        for i in range(6):
            r.append(o + 3 + i), c.append(nz + 6 * (k - 1) + i), v.append(-1.0)
        b[o:o + 9] = -dx[k]
    A = sp.csr_matrix((v, (r, c)), shape=(9 * (n - 1), nz + nw))
    sol = spl.spsolve(sp.bmat([[H, A.T], [A, None]]).tocsc(), np.concatenate([g, b]))
    return sol[:nz].reshape(n, 9)


def test_rts_equals_batch_least_squares_of_the_same_linear_model():
    rec = simulate("track", seed=4, rate_hz=100.0, gait=Gait())
    s = rec.primary
    n = 2200
    keep = np.ones(s.n_samples, bool)
    zv = rec.truth.zero_velocity["truth"]
    swing = [k for k in range(1200, 1800) if not zv[k - 8:k + 8].any()][0]
    keep[swing:swing + 7] = False  # a 80 ms hole inside a swing: bridged with inflated covariance
    s = dataclasses.replace(s, t=s.t[keep][:n], gyro=s.gyro[keep][:n], accel=s.accel[keep][:n], mag=None)
    flags = zv[keep][:n].copy()
    starts = np.flatnonzero(np.diff(flags.astype(int)) == -1) + 1
    for a in starts[2::3]:
        flags[a + 10:a + 14] = True  # false stances on the moving foot, for the gate
    rec = dataclasses.replace(rec, streams=(s,), truth=None)
    kw = dict(detector=GivenStance.of(flags), zupt_gate=16.3, gyro_trust_limit=2.0)
    fwd = ZuptEKF(**kw)
    filtered = fwd.estimate(rec)
    smoother = ZuptEKFRTS(**kw, max_segment=3.0)  # several segment links inside the window
    smoothed = smoother.estimate(rec)
    assert (filtered.extras["zupt_status"] == 2).any() and fwd.beyond_limit_ > 0 and fwd.moving_gaps_ == 1
    inp, pos, vel, status, phi, q, dx = _forward_model(fwd, rec)
    np.testing.assert_array_equal(status[1:], smoothed.extras["zupt_status"][1:])  # the same gated ZUPT set
    np.testing.assert_allclose(pos - pos[0], filtered.position, atol=1e-12)
    z = _batch_smoother(inp["P0"], phi, q, dx, status, vel, fwd.zupt_sigma**2)
    kernel = smoothed.position - (filtered.position + pos[0])  # both origins are their own first sample
    kernel_v = smoothed.velocity - filtered.velocity
    assert np.abs(kernel_v).max() > 0.01  # the smoother does move the state
    np.testing.assert_allclose(smoothed.position - smoothed.position[0], (pos + z[:, 0:3]) - (pos + z[:, 0:3])[0],
                               atol=1e-9)
    np.testing.assert_allclose(kernel_v, z[:, 3:6], atol=1e-9)
    assert np.abs(kernel).max() > 1e-4
