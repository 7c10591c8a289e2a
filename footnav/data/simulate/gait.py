"""Foot motion: a smooth, analytic trajectory of the foot (body) frame.

Each stride of the instrumented foot lasts ``T = 2 / step_frequency_hz`` (a step of
each foot) and has four phases, as fractions of ``T``:

* foot flat (``flat_fraction``): the foot is still (the zero-velocity truth);
* heel-off/push-off (``heel_off_fraction``): the heel rises, pitch goes nose-down
  to ``toe_off_pitch_deg`` at toe-off;
* swing (the rest): the foot travels one stride forward along the path and its pitch
  swings through zero to ``heel_strike_pitch_deg`` (toe up) at heel strike;
* loading (``loading_fraction``): the foot rolls over the heel back to flat.

Strides vary: each stride's duration is ``T (1 + stride_time_cv · n)``, n ~ N(0, 1)
(clipped at ±3), as natural cadence variability does even with a metronome.

Stance (ground contact) is flat + heel-off + loading, about 60 % of the cycle.
Within the moving part (normalised time τ ∈ [0, 1]) the forward travel and the
vertical travel are minimum-jerk profiles (zero velocity and acceleration at the
ends), pitch, roll, yaw wobble and foot clearance are asymmetric bumps
``(1 − u²)³`` (:func:`bump`): C² at their ends but only C¹ at their peaks, where
the second derivative jumps from ``−6/w_left²`` to ``−6/w_right²``. So the
position is C² except at the clearance peak (a finite jump of vertical
acceleration, hence of specific force, there) and the attitude is C² except at
the attitude peaks (a finite jump of angular acceleration; the rate stays
continuous). At heel strike a
decaying impact transient ``A t³ e^{−t/τ} sin(2π f t)`` (C² at its start) is added
to the position along the foot's forward and down axes; its amplitude is set so the
impact peaks at ``heel_strike_peak_g``.

The body frame is x forward, y right, z down (NED-aligned when the foot is level
and heading north). Attitude is ZYX Euler: yaw = path heading + wobble, pitch,
roll. All functions are vectorised over time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from footnav.data.simulate.scenarios import Path
from footnav.errors import ConfigError
from footnav.sensors import DEG, G0


@dataclass(frozen=True)
class Gait:
    """Gait parameters (SI unless the name says deg / g)."""

    step_frequency_hz: float = 1.83
    stride_length_m: float = 1.52
    flat_fraction: float = 0.40
    heel_off_fraction: float = 0.12
    loading_fraction: float = 0.08
    toe_off_pitch_deg: float = -40.0
    heel_strike_pitch_deg: float = 22.0
    swing_roll_deg: float = 4.0
    swing_yaw_deg: float = 3.0
    clearance_m: float = 0.10
    heel_strike_peak_g: float = 1.5
    impact_tau_s: float = 0.008
    impact_freq_hz: float = 20.0
    static_start_s: float = 10.0
    static_end_s: float = 5.0
    stride_time_cv: float = 0.02

    def __post_init__(self) -> None:
        if self.step_frequency_hz <= 0 or self.stride_length_m <= 0:
            raise ConfigError("step frequency and stride length must be positive")
        moving = 1.0 - self.flat_fraction
        swing = moving - self.heel_off_fraction - self.loading_fraction
        if not (0 < self.flat_fraction < 1 and self.heel_off_fraction > 0 and self.loading_fraction > 0 and swing > 0.1):
            raise ConfigError(
                "gait fractions must leave a swing of at least 10 % of the cycle "
                f"(flat {self.flat_fraction}, heel-off {self.heel_off_fraction}, loading {self.loading_fraction})"
            )

    @property
    def stride_period_s(self) -> float:
        return 2.0 / self.step_frequency_hz

    @property
    def stance_fraction(self) -> float:
        return self.flat_fraction + self.heel_off_fraction + self.loading_fraction


def min_jerk(x: np.ndarray) -> np.ndarray:
    """0 → 1 with zero first and second derivative at both ends (x clipped to [0, 1])."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def bump(x: np.ndarray, centre: float, left: float, right: float) -> np.ndarray:
    """Asymmetric bump ``(1 − u²)³``, ``u = (x − centre) / w`` with ``w = left``
    before the centre and ``right`` after: 1 at ``centre``, 0 outside
    [centre − left, centre + right]. C² at both ends; at the centre C¹ only
    unless ``left == right`` (the second derivative is ``−6 / w²`` on each side).
    Kept so, because every simulated recording is built on it."""
    w = np.where(x < centre, left, right)
    u = np.clip((x - centre) / w, -1.0, 1.0)
    return (1.0 - u * u) ** 3


def _impact_shape(t: np.ndarray, tau: float, freq: float) -> np.ndarray:
    t = np.maximum(t, 0.0)
    return t**3 * np.exp(-t / tau) * np.sin(2 * math.pi * freq * t)


class FootMotion:
    """The foot's pose as a function of time along a :class:`Path`.

    Attributes after construction: ``footfalls`` (K+1,) arc lengths,
    ``ground`` (K+1,) NED z of each footfall, ``stride_start`` and ``stride_period``
    (K,) s, ``duration`` s. ``rng`` draws the stride-time variability.
    """

    def __init__(self, path: Path, gait: Gait, rng: np.random.Generator | None = None) -> None:
        self.path = path
        self.gait = gait
        self.footfalls = path.footfalls(gait.stride_length_m)
        self.ground = path.ground_z(self.footfalls)
        T = gait.stride_period_s
        k = len(self.footfalls) - 1
        rng = rng if rng is not None else np.random.default_rng(0)
        jitter = np.clip(rng.normal(0.0, 1.0, k), -3, 3) * gait.stride_time_cv
        self.stride_period = T * (1.0 + jitter)
        self.stride_start = gait.static_start_s + np.concatenate([[0.0], np.cumsum(self.stride_period)])[:k]
        self.duration = gait.static_start_s + float(np.sum(self.stride_period)) + gait.static_end_s
        moving = 1.0 - gait.flat_fraction
        self._tau_to = gait.heel_off_fraction / moving
        self._tau_hs = 1.0 - gait.loading_fraction / moving
        # impact amplitude: peak acceleration of the unit shape, found numerically
        tt = np.linspace(0, 20 * gait.impact_tau_s, 4001)
        shape = _impact_shape(tt, gait.impact_tau_s, gait.impact_freq_hz)
        acc = np.gradient(np.gradient(shape, tt), tt)
        self._impact_amp = gait.heel_strike_peak_g * G0 / np.max(np.abs(acc))

    # ------------------------------------------------------------------ phases
    def _phase(self, t: np.ndarray):
        """Stride index k, normalised moving time τ (−1 while flat) per time."""
        n = len(self.stride_start)
        if n == 0:
            zero = np.zeros(t.shape, int)
            return zero, zero, np.full(t.shape, -1.0)
        k = np.searchsorted(self.stride_start, t, side="right") - 1
        kc = np.clip(k, 0, n - 1)
        frac = (t - self.stride_start[kc]) / self.stride_period[kc]
        inside = (k >= 0) & (frac < 1.0)
        flat = self.gait.flat_fraction
        tau = np.where(inside & (frac >= flat), (frac - flat) / (1 - flat), -1.0)
        # before the first stride: at footfall 0; after the last: at footfall K
        k_pos = np.where(k < 0, 0, np.where(frac >= 1.0, k + 1, k))
        return k_pos, kc, tau

    def heel_strike_times(self) -> np.ndarray:
        g = self.gait
        return self.stride_start + self.stride_period * (g.flat_fraction + (1 - g.flat_fraction) * self._tau_hs)

    def pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-origin position (N, 3) NED m and ZYX Euler angles (N, 3) (roll,
        pitch, yaw) rad at true times ``t``."""
        g = self.gait
        t = np.asarray(t, float)
        k_pos, k, tau = self._phase(t)
        moving = tau >= 0
        tt = np.where(moving, tau, 0.0)
        s0 = self.footfalls[k_pos]
        ds = np.where(moving, self.footfalls[np.minimum(k + 1, len(self.footfalls) - 1)] - self.footfalls[k], 0.0)
        z0 = self.ground[k_pos]
        dz = np.where(moving, self.ground[np.minimum(k + 1, len(self.ground) - 1)] - self.ground[k], 0.0)
        to, hs = self._tau_to, self._tau_hs
        # forward travel starts during push-off and ends during loading
        a, b = 0.5 * to, hs + 0.4 * (1 - hs)
        s = s0 + ds * min_jerk((tt - a) / (b - a))
        mid = 0.5 * (to + hs)
        lift = bump(tt, 0.8 * mid, 0.8 * mid, hs - 0.8 * mid) * moving
        z = z0 + dz * min_jerk((tt - to) / (hs - to)) - g.clearance_m * lift
        pitch = (g.toe_off_pitch_deg * bump(tt, to, to, hs - to) + g.heel_strike_pitch_deg * bump(tt, hs, hs - to, 1 - hs)) * DEG * moving
        wobble = bump(tt, mid, mid - 0.5 * to, hs - mid) * moving
        roll = g.swing_roll_deg * DEG * wobble
        xy, heading = self.path.point(s)
        yaw = heading + g.swing_yaw_deg * DEG * wobble
        pos = np.column_stack([xy, z])
        # heel-strike impact transient along the foot's forward/down axes
        hst = self.heel_strike_times()
        j = np.searchsorted(hst, t, side="right") - 1
        if len(hst) == 0:
            return pos, np.column_stack([roll, pitch, yaw])
        since = np.where(j >= 0, t - hst[np.maximum(j, 0)], -1.0)
        imp = self._impact_amp * _impact_shape(since, g.impact_tau_s, g.impact_freq_hz) * (since > 0)
        _, head_j = self.path.point(self.footfalls[np.clip(j + 1, 0, len(self.footfalls) - 1)])
        pos = pos + imp[:, None] * np.column_stack([0.3 * np.cos(head_j), 0.3 * np.sin(head_j), np.ones_like(head_j)])
        return pos, np.column_stack([roll, pitch, yaw])

    def still(self, t: np.ndarray) -> np.ndarray:
        """True where the foot is flat and the heel-strike transient has died out."""
        t = np.asarray(t, float)
        _, _, tau = self._phase(t)
        hst = self.heel_strike_times()
        j = np.searchsorted(hst, t, side="right") - 1
        if len(hst) == 0:
            return tau < 0
        since = np.where(j >= 0, t - hst[np.maximum(j, 0)], np.inf)
        return (tau < 0) & (since > 12 * self.gait.impact_tau_s)


GRAVITY_NED = np.array([0.0, 0.0, G0])
_STENCIL = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0  # 5-point first derivative
_STENCIL2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0  # 5-point second derivative


def ideal_imu(motion: FootMotion, t: np.ndarray, lever_arm=(0.0, 0.0, 0.0), h: float = 1e-3,
              gravity: float = G0) -> dict[str, np.ndarray]:
    """Error-free measurements of a point rigidly attached to the foot.

    ``lever_arm`` is the point's position in the body frame (m). Derivatives come
    from 5-point central differences of the analytic pose with step ``h`` (error
    O(h⁴)): ``a_n = p̈``, and the body rate ``ω_b`` is the derivative at δ = 0 of
    ``rotvec(q(t)* ⊗ q(t + δ))``. Specific force ``f_b = R(q)ᵀ (a_n − g_n)`` with
    ``g_n = (0, 0, +g)``.

    Returns ``position`` (N, 3) NED of the point, ``quat`` (N, 4) body → NED,
    ``gyro`` (N, 3) rad/s and ``accel`` (N, 3) m/s² in the body frame.
    """
    from footnav.rotations import euler_to_quat, quat_conjugate, quat_multiply, quat_to_matrix, quat_to_rotvec

    t = np.asarray(t, float)
    r = np.asarray(lever_arm, float)
    offsets = np.arange(-2, 3) * h
    tt = (t[None, :] + offsets[:, None]).ravel()
    pos, eul = motion.pose(tt)
    q = euler_to_quat(eul[:, 0], eul[:, 1], eul[:, 2]).reshape(5, -1, 4)
    R = quat_to_matrix(q)
    p = pos.reshape(5, -1, 3) + np.einsum("knij,j->kni", R, r)
    acc = np.einsum("k,kni->ni", _STENCIL2, p) / (h * h)
    rel = quat_to_rotvec(quat_multiply(quat_conjugate(q[2])[None], q))
    gyro = np.einsum("k,kni->ni", _STENCIL, rel) / h
    g_n = np.array([0.0, 0.0, gravity])
    accel = np.einsum("nji,nj->ni", R[2], acc - g_n)
    return {"position": p[2], "quat": q[2], "gyro": gyro, "accel": accel}


#: Gauss-Legendre nodes (on [-1, 1]) and weights of :func:`interval_imu`'s rule
_GL_X = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GL_W = np.array([5.0, 8.0, 5.0]) / 9.0


def interval_imu(motion: FootMotion, t: np.ndarray, t_prev: np.ndarray, lever_arm=(0.0, 0.0, 0.0),
                 step_s: float = 2e-3, gravity: float = G0) -> dict[str, np.ndarray]:
    """Interval averages of the error-free rate and specific force: what an IMU that
    integrates internally delivers (``Δθ / Δt``, ``Δv / Δt``) rather than point samples.

    Sample ``k`` is ``(1 / (t_k - t_prev_k)) ∫ x(t) dt`` over ``(t_prev_k, t_k]``
    for ``x`` the body rate ``ω_b`` and the specific force ``f_b`` in the rotating
    body frame (as :func:`ideal_imu`, no rotation compensation: coning and
    sculling are left to the mechanisation). The integral is composite 3-point
    Gauss-Legendre on sub-intervals of at most ``step_s`` (default 2 ms, so a walk
    costs a few seconds: its error, largest on pieces holding a bump's joint or
    centre, is far below an accelerometer's or gyro's LSB). Returns ``gyro`` and ``accel``
    (N, 3), body frame.
    """
    t = np.asarray(t, float)
    h = t - np.asarray(t_prev, float)
    if not (h > 0).all():
        raise ConfigError("interval_imu: every interval must have positive length")
    nsub = np.maximum(1, np.ceil(h / step_s - 1e-9).astype(np.int64))
    first = np.concatenate([[0], np.cumsum(nsub)[:-1]])
    owner = np.repeat(np.arange(len(t)), nsub)
    width = (h / nsub)[owner]
    start = np.asarray(t_prev, float)[owner] + (np.arange(len(owner)) - first[owner]) * width
    nodes = (start[:, None] + 0.5 * width[:, None] * (1.0 + _GL_X[None, :])).ravel()
    imu = ideal_imu(motion, nodes, lever_arm, gravity=gravity)
    out = {}
    for key in ("gyro", "accel"):
        part = np.einsum("snk,n->sk", imu[key].reshape(-1, 3, 3), _GL_W) * (0.5 * width)[:, None]
        out[key] = np.add.reduceat(part, first, axis=0) / h[:, None]
    return out
