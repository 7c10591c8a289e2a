"""Navigation-frame acceleration, trapezoidal integration and the per-swing linear
zero-velocity update (Johnson 2016 eqs. 2.3-2.4), numba loops.

* ``a_n = R(q) f_b + (0, 0, g)`` (NED, specific force in, so a foot at rest gives 0).
* For each swing (a run of non-stance samples ``[s, e)`` followed by the stance
  sample ``e``), the correction window starts ``samples_to_save`` samples before
  the detected onset, ``s0 = max(s - samples_to_save, previous window's end)``
  (interpretation of the thesis's "samples to save" buffer: it undoes the
  hysteresis delay of the detected onset). Velocity is integrated from
  ``v(s0) = 0`` by the trapezoidal rule to ``v_c(T)`` at ``e``; all of ``v_c(T)`` is
  error and is removed linearly in time (2.4):
  ``v_a(t) = v_c(t) − v_c(T) (t − t_s0) / (T − t_s0)``.
  A constant acceleration bias over the window is therefore removed exactly.
* Velocity is zero in stance outside the windows; a swing still running at the
  end of the recording keeps its uncorrected velocity (no stance to close it).
* Position is the trapezoidal integral of velocity from the origin at sample 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def nav_acceleration(q, f, gravity):
    """(N, 3) ``R(q) f + (0, 0, gravity)`` for (N, 4) body → NED quaternions."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        w, x, y, z = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
        fx, fy, fz = f[k, 0], f[k, 1], f[k, 2]
        out[k, 0] = (1.0 - 2.0 * (y * y + z * z)) * fx + 2.0 * (x * y - w * z) * fy + 2.0 * (x * z + w * y) * fz
        out[k, 1] = 2.0 * (x * y + w * z) * fx + (1.0 - 2.0 * (x * x + z * z)) * fy + 2.0 * (y * z - w * x) * fz
        out[k, 2] = 2.0 * (x * z - w * y) * fx + 2.0 * (y * z + w * x) * fy + (1.0 - 2.0 * (x * x + y * y)) * fz + gravity
    return out


@njit(cache=True)
def zupt_velocity(t, acc, stance, samples_to_save):
    """(N, 3) velocity: linear per-swing drift removal, zero in stance (see the
    module docstring). ``stance`` is (N,) bool."""
    n = t.shape[0]
    v = np.zeros((n, 3))
    floor = 0  # first sample a new window may use (end of the previous window)
    k = 0
    while k < n:
        if stance[k]:
            k += 1
            continue
        s = k
        e = s
        while e < n and not stance[e]:
            e += 1
        s0 = s - samples_to_save
        if s0 < floor:
            s0 = floor
        last = e if e < n else n - 1
        for j in range(s0 + 1, last + 1):
            dt = t[j] - t[j - 1]
            for i in range(3):
                v[j, i] = v[j - 1, i] + 0.5 * (acc[j - 1, i] + acc[j, i]) * dt
        if e < n:
            span = t[e] - t[s0]
            for j in range(s0 + 1, e):
                r = (t[j] - t[s0]) / span
                for i in range(3):
                    v[j, i] -= v[e, i] * r
            for i in range(3):
                v[e, i] = 0.0
        floor = e
        k = e
    return v


@njit(cache=True)
def integrate_position(t, v):
    """(N, 3) trapezoidal integral of ``v`` with ``p[0] = 0``."""
    n = t.shape[0]
    p = np.zeros((n, 3))
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        for i in range(3):
            p[k, i] = p[k - 1, i] + 0.5 * (v[k - 1, i] + v[k, i]) * dt
    return p
