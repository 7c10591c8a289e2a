"""Strapdown mechanisation in NED (numba) of the ZUPT EKF and its RTS smoother (the
graph smoother has its own, GTSAM's convention: :mod:`footnav.estimators.graph.strapdown`).

Model (flat, non-rotating Earth — adequate for walking over minutes to hours with
MEMS gyros whose noise dwarfs Earth rate), sample ``k`` covering ``(t_{k-1}, t_k]``:

* attitude ``q_k = q_{k-1} ⊗ exp(½ ω_k Δt)`` with ``ω_k = gyro_k - b_g`` (body rate);
* acceleration ``a_k = R(q_k) f_k + (0, 0, g)``, ``f_k = accel_k - b_a`` the
  specific force (a level sensor at rest reads ``f = (0, 0, -g)``, so ``a = 0``);
* velocity ``v_k = v_{k-1} + a_k Δt``; position ``p_k = p_{k-1} + v_{k-1} Δt + ½ a_k Δt²``
  (exact for constant acceleration over the step). ``pyshoe_position=True``
  reproduces pyshoe's order instead, ``p_k = p_{k-1} + v_k Δt + ½ a_k Δt²`` (the
  new velocity), which its published errors depend on.

Trapezoidal variant (:func:`strapdown_step_trapezoid`, the EKF's default): the
samples are instantaneous readings at their stamps, so over ``(t_{k-1}, t_k]`` the
rate is taken as varying linearly (rotation vector ``½(ω_{k-1} + ω_k) Δt +
(ω_{k-1} × ω_k) Δt²/12``, the mean rate plus the coning term) and the navigation-frame acceleration as
``½(a_{k-1} + a_k)`` (``a_{k-1}`` with the attitude at ``t_{k-1}``), position by
the mean of the two velocities: second order in ``Δt``, where holding one sample
over the interval is first order (tests/estimators/test_ekf_timing.py measures
both orders on error-free walks).

Quadratic variant (:func:`strapdown_step_quadratic`): the same with rate,
acceleration and velocity quadratic through samples ``k-2, k-1, k`` on their own
(irregular) stamps, third order; an interval whose length differs from the one
before by more than 2× (a drop, a gap) falls back to the trapezoid.

Increment variant (:func:`strapdown_step_increment`, for streams whose samples
are interval means, ``ImuStream.sampling == "interval"``: ``ω̄_k = Δθ_k / h``,
``f̄_k = Δv_k / h`` over ``(t_{k-1}, t_k]``, ``h = t_k - t_{k-1}``): each mean held
over its own interval, with rate and specific force taken as varying linearly
inside it at the slopes ``β = (ω̄_k - ω̄_{k-1}) / h̄``, ``δ = (f̄_k - f̄_{k-1}) / h̄``
between the two intervals' middles (``h̄ = ½(h_{k-1} + h)``; zero on the first
step and across a drop or gap, an interval off the one before by more than 8×).
Integrating the first-order rotation of the body frame against those lines gives
the two-sample coning and sculling terms of Savage's algorithm, on irregular
intervals (at equal ones exactly ``Δθ_{k-1} × Δθ_k / 12`` and
``(Δθ_{k-1} × Δv_k + Δv_{k-1} × Δθ_k) / 12``)::

    φ   = ω̄ h + (h³/12) ω̄ × β                              (rotation vector)
    Δv' = J(ω̄ h) f̄ h + (h³/12) (ω̄ × δ - β × f̄)            (body frame at t_{k-1})
    Δp' = K(ω̄ h) f̄ h² - (h³/12) δ
    q_k = q_{k-1} ⊗ exp(φ),  v_k = v_{k-1} + R_{k-1} Δv' + g h,
    p_k = p_{k-1} + v_{k-1} h + R_{k-1} Δp' + ½ g h²

with ``J(θ) = ∫₀¹ exp(sθ) ds`` (SO(3) left Jacobian, the exact rotation
compensation for a constant rate) and ``K(θ) = ∫₀¹ (1 - s) exp(sθ) ds``. The
neglected terms are products of slopes (third order in ``h``), so the velocity
is exact for piecewise-linear rate and force however fast the foot turns;
point-sample rules cannot be, at rates where the signals hold more than the
samples carry.

Quaternions are ``(w, x, y, z)`` body → NED (see :mod:`footnav.rotations`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from footnav.rotations.kernels import quat_from_rotvec, quat_multiply, quat_normalize, quat_to_matrix


@njit(cache=True)
def strapdown_step_neutral(p, v, q, dt, g):
    """A step over a gap whose motion is unknown (:mod:`footnav.preprocessing.gaps`):
    the foot keeps its attitude and velocity, ``p + v Δt``. Returns ``(p, v, q, R,
    f_n)`` like the other steps, ``f_n`` the specific force that cancels gravity."""
    f_n = np.zeros(3)
    f_n[2] = -g
    return p + v * dt, v.copy(), q.copy(), quat_to_matrix(q), f_n


@njit(cache=True)
def strapdown_step(p, v, q, gyro_k, accel_k, bg, ba, dt, g, pyshoe_position=False):
    """One mechanisation step (module docstring). Returns ``(p, v, q, R, f_n)``:
    the new state, the rotation used and the navigation-frame specific force."""
    rv = np.empty(3)
    for i in range(3):
        rv[i] = (gyro_k[i] - bg[i]) * dt
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(rv)))
    R = quat_to_matrix(q_new)
    fx = accel_k[0] - ba[0]
    fy = accel_k[1] - ba[1]
    fz = accel_k[2] - ba[2]
    f_n = np.empty(3)
    p_new = np.empty(3)
    v_new = np.empty(3)
    for i in range(3):
        f_n[i] = R[i, 0] * fx + R[i, 1] * fy + R[i, 2] * fz
        a = f_n[i] + (g if i == 2 else 0.0)
        v_new[i] = v[i] + a * dt
        p_new[i] = p[i] + (v_new[i] if pyshoe_position else v[i]) * dt + 0.5 * dt * dt * a
    return p_new, v_new, q_new, R, f_n


@njit(cache=True)
def strapdown_step_trapezoid(p, v, q, gyro_prev, gyro_k, accel_prev, accel_k, bg, ba, dt, g):
    """One trapezoidal mechanisation step (module docstring). Returns
    ``(p, v, q, R, f_n)`` with ``R`` the attitude at ``t_k`` and ``f_n`` the mean
    navigation-frame specific force over the step."""
    ax, ay, az = gyro_prev[0] - bg[0], gyro_prev[1] - bg[1], gyro_prev[2] - bg[2]
    bx, by, bz = gyro_k[0] - bg[0], gyro_k[1] - bg[1], gyro_k[2] - bg[2]
    c12 = dt * dt / 12.0  # rotation vector of a linearly varying rate: mean + coning term
    rv = np.empty(3)
    rv[0] = 0.5 * (ax + bx) * dt + c12 * (ay * bz - az * by)
    rv[1] = 0.5 * (ay + by) * dt + c12 * (az * bx - ax * bz)
    rv[2] = 0.5 * (az + bz) * dt + c12 * (ax * by - ay * bx)
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(rv)))
    R0 = quat_to_matrix(q)
    R = quat_to_matrix(q_new)
    f_n = np.empty(3)
    p_new = np.empty(3)
    v_new = np.empty(3)
    for i in range(3):
        f0 = R0[i, 0] * (accel_prev[0] - ba[0]) + R0[i, 1] * (accel_prev[1] - ba[1]) + R0[i, 2] * (accel_prev[2] - ba[2])
        f1 = R[i, 0] * (accel_k[0] - ba[0]) + R[i, 1] * (accel_k[1] - ba[1]) + R[i, 2] * (accel_k[2] - ba[2])
        f_n[i] = 0.5 * (f0 + f1)
        a = f_n[i] + (g if i == 2 else 0.0)
        v_new[i] = v[i] + a * dt
        p_new[i] = p[i] + 0.5 * (v[i] + v_new[i]) * dt
    return p_new, v_new, q_new, R, f_n


@njit(cache=True)
def quadratic_weights(h1, h):
    """Weights of samples ``k-2, k-1, k`` in ``∫_{t_{k-1}}^{t_k} f dt`` for ``f``
    quadratic through the three (``h1 = t_{k-1} - t_{k-2}``, ``h = t_k - t_{k-1}``;
    at equal spacing ``h/12 (-1, 8, 5)``, the Adams-Moulton weights)."""
    w2 = -h * h * h / (6.0 * h1 * (h + h1))
    w1 = h * (h + 3.0 * h1) / (6.0 * h1)
    w0 = h * (2.0 * h + 3.0 * h1) / (6.0 * (h + h1))
    return w2, w1, w0


@njit(cache=True)
def strapdown_step_quadratic(p, v, q, v_prev, q_prev, gyro_2, gyro_1, gyro_0, accel_2, accel_1, accel_0,
                             bg, ba, h1, h, g):
    """Third-order step (module docstring): rate, navigation-frame acceleration and
    velocity each taken as quadratic through samples ``k-2, k-1, k``
    (:func:`quadratic_weights`), plus the two-sample coning term. ``p, v, q`` are
    the state at ``k-1``, ``v_prev, q_prev`` at ``k-2``. Returns ``(p, v, q, R,
    f_n)`` as :func:`strapdown_step_trapezoid`."""
    w2, w1, w0 = quadratic_weights(h1, h)
    c12 = h * h / 12.0
    rv = np.empty(3)
    a1 = np.empty(3)
    b1 = np.empty(3)
    for i in range(3):
        a1[i] = gyro_1[i] - bg[i]
        b1[i] = gyro_0[i] - bg[i]
        rv[i] = w2 * (gyro_2[i] - bg[i]) + w1 * a1[i] + w0 * b1[i]
    rv[0] += c12 * (a1[1] * b1[2] - a1[2] * b1[1])
    rv[1] += c12 * (a1[2] * b1[0] - a1[0] * b1[2])
    rv[2] += c12 * (a1[0] * b1[1] - a1[1] * b1[0])
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(rv)))
    R2 = quat_to_matrix(q_prev)
    R1 = quat_to_matrix(q)
    R = quat_to_matrix(q_new)
    f_n = np.empty(3)
    p_new = np.empty(3)
    v_new = np.empty(3)
    for i in range(3):
        f2 = R2[i, 0] * (accel_2[0] - ba[0]) + R2[i, 1] * (accel_2[1] - ba[1]) + R2[i, 2] * (accel_2[2] - ba[2])
        f1 = R1[i, 0] * (accel_1[0] - ba[0]) + R1[i, 1] * (accel_1[1] - ba[1]) + R1[i, 2] * (accel_1[2] - ba[2])
        f0 = R[i, 0] * (accel_0[0] - ba[0]) + R[i, 1] * (accel_0[1] - ba[1]) + R[i, 2] * (accel_0[2] - ba[2])
        dv = w2 * f2 + w1 * f1 + w0 * f0
        f_n[i] = dv / h
        v_new[i] = v[i] + dv + (g * h if i == 2 else 0.0)
        p_new[i] = p[i] + w2 * v_prev[i] + w1 * v[i] + w0 * v_new[i]
    return p_new, v_new, q_new, R, f_n


@njit(cache=True)
def strapdown_step_increment(p, v, q, gyro_1, gyro_0, accel_1, accel_0, bg, ba, h1, h, g):
    """One increment step (module docstring): ``gyro_0, accel_0`` the means over
    ``(t_{k-1}, t_k]`` (length ``h``), ``gyro_1, accel_1`` over the interval before
    (length ``h1``; ``h1 <= 0`` means none). Returns ``(p, v, q, R, f_n)`` with
    ``R`` the attitude at ``t_k`` and ``f_n`` the mean navigation-frame specific
    force over the step."""
    w = np.empty(3)
    f = np.empty(3)
    beta = np.zeros(3)
    delta = np.zeros(3)
    slopes = h1 > 0.0 and 0.125 * h1 <= h <= 8.0 * h1
    hbar = 0.5 * (h + h1)
    for i in range(3):
        w[i] = gyro_0[i] - bg[i]
        f[i] = accel_0[i] - ba[i]
        if slopes:
            beta[i] = (gyro_0[i] - gyro_1[i]) / hbar
            delta[i] = (accel_0[i] - accel_1[i]) / hbar
    c = h * h * h / 12.0
    rv = np.empty(3)
    rv[0] = w[0] * h + c * (w[1] * beta[2] - w[2] * beta[1])
    rv[1] = w[1] * h + c * (w[2] * beta[0] - w[0] * beta[2])
    rv[2] = w[2] * h + c * (w[0] * beta[1] - w[1] * beta[0])
    # J and K of θ = ω̄ h: I + a [θ×] + b [θ×]², with series near zero
    tx, ty, tz = w[0] * h, w[1] * h, w[2] * h
    th2 = tx * tx + ty * ty + tz * tz
    if th2 > 0.04:
        th = np.sqrt(th2)
        s_, c_ = np.sin(th), np.cos(th)
        ja = (1.0 - c_) / th2
        jb = (th - s_) / (th2 * th)
        kb = (0.5 * th2 - 1.0 + c_) / (th2 * th2)
    else:  # below 0.2 rad the closed forms cancel; the series to θ⁶ is exact to 1e-12
        t4 = th2 * th2
        ja = 0.5 - th2 / 24.0 + t4 / 720.0 - t4 * th2 / 40320.0
        jb = 1.0 / 6.0 - th2 / 120.0 + t4 / 5040.0 - t4 * th2 / 362880.0
        kb = 1.0 / 24.0 - th2 / 720.0 + t4 / 40320.0 - t4 * th2 / 3628800.0
    ka = jb
    # θ × f and θ × (θ × f)
    cx = ty * f[2] - tz * f[1]
    cy = tz * f[0] - tx * f[2]
    cz = tx * f[1] - ty * f[0]
    dx = ty * cz - tz * cy
    dy = tz * cx - tx * cz
    dz = tx * cy - ty * cx
    dvb = np.empty(3)
    dpb = np.empty(3)
    dvb[0] = (f[0] + ja * cx + jb * dx) * h + c * (w[1] * delta[2] - w[2] * delta[1] - beta[1] * f[2] + beta[2] * f[1])
    dvb[1] = (f[1] + ja * cy + jb * dy) * h + c * (w[2] * delta[0] - w[0] * delta[2] - beta[2] * f[0] + beta[0] * f[2])
    dvb[2] = (f[2] + ja * cz + jb * dz) * h + c * (w[0] * delta[1] - w[1] * delta[0] - beta[0] * f[1] + beta[1] * f[0])
    dpb[0] = (0.5 * f[0] + ka * cx + kb * dx) * h * h - c * delta[0]
    dpb[1] = (0.5 * f[1] + ka * cy + kb * dy) * h * h - c * delta[1]
    dpb[2] = (0.5 * f[2] + ka * cz + kb * dz) * h * h - c * delta[2]
    R0 = quat_to_matrix(q)
    q_new = quat_normalize(quat_multiply(q, quat_from_rotvec(rv)))
    R = quat_to_matrix(q_new)
    f_n = np.empty(3)
    p_new = np.empty(3)
    v_new = np.empty(3)
    for i in range(3):
        dv = R0[i, 0] * dvb[0] + R0[i, 1] * dvb[1] + R0[i, 2] * dvb[2]
        dp = R0[i, 0] * dpb[0] + R0[i, 1] * dpb[1] + R0[i, 2] * dpb[2]
        gi = g if i == 2 else 0.0
        f_n[i] = dv / h
        v_new[i] = v[i] + dv + gi * h
        p_new[i] = p[i] + v[i] * h + dp + 0.5 * gi * h * h
    return p_new, v_new, q_new, R, f_n


@njit(cache=True)
def _strapdown(q0, v0, p0, gyro, accel, dt, g, bg, ba):
    n = gyro.shape[0]
    P = np.empty((n, 3))
    V = np.empty((n, 3))
    Q = np.empty((n, 4))
    P[0] = p0
    V[0] = v0
    Q[0] = q0
    for k in range(1, n):
        p, v, q, _, _ = strapdown_step(P[k - 1], V[k - 1], Q[k - 1], gyro[k], accel[k], bg, ba, dt[k], g)
        P[k] = p
        V[k] = v
        Q[k] = q
    return P, V, Q


def strapdown(
    gyro: np.ndarray,
    accel: np.ndarray,
    dt: np.ndarray | float,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    p0: np.ndarray | None = None,
    gravity: float = 9.80665,
    gyro_bias: np.ndarray | None = None,
    accel_bias: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Free-inertial integration of (N, 3) gyro (rad/s) and specific force (m/s²).

    ``dt`` is a scalar or (N,) per-sample period (``dt[k] = t_k - t_{k-1}``;
    ``dt[0]`` unused). Returns positions (N, 3) m, velocities (N, 3) m/s and
    attitudes (N, 4), starting from ``p0, v0, q0`` (zeros by default) at sample 0.
    """
    gyro = np.ascontiguousarray(gyro, float)
    accel = np.ascontiguousarray(accel, float)
    n = gyro.shape[0]
    dt_arr = np.full(n, float(dt)) if np.isscalar(dt) else np.ascontiguousarray(dt, float)
    z3 = np.zeros(3)
    return _strapdown(
        np.asarray(q0, float),
        z3 if v0 is None else np.asarray(v0, float),
        z3 if p0 is None else np.asarray(p0, float),
        gyro,
        accel,
        dt_arr,
        float(gravity),
        z3 if gyro_bias is None else np.asarray(gyro_bias, float),
        z3 if accel_bias is None else np.asarray(accel_bias, float),
    )


__all__ = ["strapdown", "strapdown_step", "strapdown_step_trapezoid", "strapdown_step_quadratic",
           "strapdown_step_increment", "quadratic_weights"]
