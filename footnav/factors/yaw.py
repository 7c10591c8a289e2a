"""An exact heading (yaw) factor on a ``gtsam.Pose3`` key.

Why not a ``PriorFactorPose3`` with a loose roll/pitch sigma: that prior's residual
is ``Log(R_meas⁻¹ R)``, a rotation vector in the *body* frame; its z component is
the rotation about the body z axis, which equals a change of yaw only when the body
is level. A foot in stance is often tilted by 10-40° (heel/toe rest, sensor on the
instep), so such a prior couples the heading measurement into roll and pitch and
biases all three. This factor constrains exactly the ZYX yaw and nothing else.

Math
----
The ZYX heading of a body→NED rotation ``R`` is the azimuth of the body x axis
projected on the horizontal plane::

    ψ(R) = atan2(R[1,0], R[0,0])                       (footnav.rotations.yaw_of)

The residual is ``e = wrap(ψ(R) − ψ_meas)`` in (−π, π].

GTSAM perturbs a ``Pose3`` on the right, ``R' = R·Exp(δθ)``, with the tangent
ordered ``[δθ (3); δt (3)]``. To first order ``R' ≈ R (I + [δθ]×)``, so the first
column ``c = R e_x`` moves by ``dc = R [δθ]× e_x = −R [e_x]× δθ``. With
``h² = c₀² + c₁²`` (squared horizontal length of the body x axis)::

    dψ = (c₀ dc₁ − c₁ dc₀) / h²
       = (R[2,1] δθ_y + R[2,2] δθ_z) / h²

(the two minors reduce to entries of the third row of ``R`` because the columns of
a rotation are an orthonormal right-handed triad). Hence the 1×6 Jacobian::

    ∂e/∂ξ = [0, R[2,1]/h², R[2,2]/h², 0, 0, 0]

It is independent of δθ_x (rolling about the body x axis does not move that axis)
and of translation. ``h → 0`` is the gimbal-lock pose (body x axis vertical) where
yaw is undefined; ``h²`` is floored at :data:`MIN_HORIZONTAL_SQ` so the factor
stays finite there (it then carries almost no information).

Speed: the error function is a Python callback (``gtsam.CustomFactor``), so each
linearisation costs a Python call; it uses scalar ``math`` and one matrix read to
stay cheap (see ``benchmarks/bench_factors.py``). Use it on stance keyframes only.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from footnav.errors import ConfigError

#: Floor of the squared horizontal length of the body x axis (|pitch| ≲ 89.9°).
MIN_HORIZONTAL_SQ = 1e-6

#: Default tuning constants (whitened units, i.e. multiples of σ) giving 95 %
#: efficiency on Gaussian residuals.
DEFAULT_K = {"huber": 1.345, "cauchy": 2.3849}

_TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Wrap angles (rad, scalar or array) into (−π, π]."""
    if np.ndim(a) == 0:
        a = float(a)
        w = math.fmod(a + math.pi, _TWO_PI)
        if w <= 0.0:
            w += _TWO_PI
        return w - math.pi
    a = np.asarray(a, float)
    w = np.mod(a + np.pi, _TWO_PI)
    w = np.where(w <= 0.0, w + _TWO_PI, w)
    return w - np.pi


def yaw_of_pose(pose) -> float:
    """ZYX yaw ψ (rad) of a ``gtsam.Pose3``, ``gtsam.Rot3`` or 3×3 body→NED matrix:
    the heading of the body x axis, ``atan2(R[1,0], R[0,0])``."""
    if isinstance(pose, gtsam.Pose3):
        R = pose.rotation().matrix()
    elif isinstance(pose, gtsam.Rot3):
        R = pose.matrix()
    else:
        R = np.asarray(pose, float)
        if R.shape != (3, 3):
            raise ConfigError(f"yaw_of_pose needs a Pose3, Rot3 or 3×3 matrix, got shape {R.shape}")
    return math.atan2(R[1, 0], R[0, 0])


def yaw_jacobian(R: np.ndarray) -> np.ndarray:
    """1×6 Jacobian of ψ w.r.t. the Pose3 tangent ``[δθ; δt]`` (right perturbation)."""
    h2 = max(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0], MIN_HORIZONTAL_SQ)
    return np.array([[0.0, R[2, 1] / h2, R[2, 2] / h2, 0.0, 0.0, 0.0]])


def yaw_noise_model(sigma_rad: float, robust: str | None = "huber", k: float | None = None):
    """1-D noise model of σ ``sigma_rad``, wrapped in a robust m-estimator.

    ``robust``: ``"huber"``, ``"cauchy"`` or ``None`` (plain Gaussian). ``k`` is the
    m-estimator's threshold in units of σ (defaults in :data:`DEFAULT_K`).
    """
    if not (isinstance(sigma_rad, (int, float, np.floating)) and math.isfinite(sigma_rad) and sigma_rad > 0):
        raise ConfigError(f"yaw factor sigma must be a positive number of radians, got {sigma_rad!r}")
    base = gtsam.noiseModel.Isotropic.Sigma(1, float(sigma_rad))
    if robust is None:
        return base
    name = str(robust).lower()
    if name not in DEFAULT_K:
        raise ConfigError(f"unknown robust loss {robust!r}; use 'huber', 'cauchy' or None")
    kk = DEFAULT_K[name] if k is None else float(k)
    if not (math.isfinite(kk) and kk > 0):
        raise ConfigError(f"robust loss threshold k must be positive, got {k!r}")
    est = gtsam.noiseModel.mEstimator.Huber.Create(kk) if name == "huber" else gtsam.noiseModel.mEstimator.Cauchy.Create(kk)
    return gtsam.noiseModel.Robust.Create(est, base)


def make_yaw_factor(
    pose_key: int,
    yaw_rad: float,
    sigma_rad: float,
    robust: str | None = "huber",
    k: float | None = None,
) -> gtsam.NonlinearFactor:
    """A factor pulling the ZYX yaw of the ``Pose3`` at ``pose_key`` to ``yaw_rad``.

    Residual ``wrap(ψ(R) − yaw_rad)``, σ ``sigma_rad``, robust loss ``robust``
    (``"huber"``/``"cauchy"``/``None``, threshold ``k`` in σ). Roll, pitch and
    position are left free. See the module docstring for the Jacobian.
    """
    if not math.isfinite(float(yaw_rad)):
        raise ConfigError(f"yaw measurement must be finite, got {yaw_rad!r}")
    noise = yaw_noise_model(sigma_rad, robust, k)
    key = int(pose_key)
    psi = float(yaw_rad)
    atan2, fmod, pi, two_pi = math.atan2, math.fmod, math.pi, _TWO_PI
    floor = MIN_HORIZONTAL_SQ

    def error(this, values, H):  # noqa: ARG001 - gtsam's callback signature
        R = values.atPose3(key).rotation().matrix()
        r00, r10 = R[0, 0], R[1, 0]
        w = fmod(atan2(r10, r00) - psi + pi, two_pi)
        if w <= 0.0:
            w += two_pi
        if H is not None:
            h2 = r00 * r00 + r10 * r10
            if h2 < floor:
                h2 = floor
            H[0] = np.array([[0.0, R[2, 1] / h2, R[2, 2] / h2, 0.0, 0.0, 0.0]])
        return np.array([w - pi])

    return gtsam.CustomFactor(noise, [key], error)
