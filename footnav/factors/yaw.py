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

Speed: the error function is a Python callback (``gtsam.CustomFactor``). Alone it
is cheap, but inside an optimiser the callback's cost grows linearly with the
number of variables in the graph (consistent with the binding copying the
optimiser's ``Values`` for every call), so a few hundred such factors on a
5-minute walk's graph multiply the cost of a Levenberg-Marquardt iteration
(``benchmarks/bench_factors.py`` measures it). For large graphs use
:func:`make_yaw_prior`, the same measurement as a built-in ``PriorFactorPose3``.

Built-in equivalent (:func:`make_yaw_prior`)
--------------------------------------------
A ``PriorFactorPose3`` at ``R_m = Rz(ψ_meas − ψ(R_ref)) R_ref`` (a reference pose
with the measured yaw and the tilt of ``R_ref``) whose information is rank one
along the yaw gradient ``a = [0, R_m[2,1], R_m[2,2]]/h²`` of the *rotation* part:
``Λ = a aᵀ/σ²`` (+ 1e-8/σ² on the other directions to keep it positive definite).
Its whitened residual is ``a · Log(R_mᵀ R)/σ``, equal to ``(ψ(R) − ψ_meas)/σ`` to
first order in every direction, so it is exact at the reference tilt and the
error grows with tilt mismatch × yaw residual (``tests/factors/test_yaw.py`` holds
it to the exact factor within 1° of the reference tilt). Take ``R_ref`` from the
stance's accelerometer tilt or the initial estimate (tilt in stance is known to a
fraction of a degree).
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from footnav.errors import ConfigError
from footnav.rotations import wrap_angle  # noqa: F401  (re-exported: footnav.factors.yaw.wrap_angle)

#: Floor of the squared horizontal length of the body x axis (|pitch| ≲ 89.9°).
MIN_HORIZONTAL_SQ = 1e-6

#: Default tuning constants (whitened units, i.e. multiples of σ) giving 95 %
#: efficiency on Gaussian residuals.
DEFAULT_K = {"huber": 1.345, "cauchy": 2.3849}

_TWO_PI = 2.0 * math.pi


def yaw_of_pose(pose) -> float:
    """ZYX yaw ψ (rad) of a ``gtsam.Pose3``, ``gtsam.Rot3`` or 3×3 body→NED matrix:
    the heading of the body x axis, ``atan2(R[1,0], R[0,0])``."""
    R = _rot_matrix(pose)
    return math.atan2(R[1, 0], R[0, 0])


def yaw_jacobian(R: np.ndarray) -> np.ndarray:
    """1×6 Jacobian of ψ w.r.t. the Pose3 tangent ``[δθ; δt]`` (right perturbation)."""
    h2 = max(R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0], MIN_HORIZONTAL_SQ)
    return np.array([[0.0, R[2, 1] / h2, R[2, 2] / h2, 0.0, 0.0, 0.0]])


def robust_noise(base, robust: str | None = "huber", k: float | None = None):
    """``base`` wrapped in a robust m-estimator: ``robust`` is ``"huber"``,
    ``"cauchy"`` or ``None`` (``base`` unchanged); ``k`` its threshold in units of σ
    (defaults in :data:`DEFAULT_K`)."""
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


def _check_sigma(sigma_rad) -> float:
    if not (isinstance(sigma_rad, (int, float, np.floating)) and math.isfinite(sigma_rad) and sigma_rad > 0):
        raise ConfigError(f"yaw factor sigma must be a positive number of radians, got {sigma_rad!r}")
    return float(sigma_rad)


def yaw_noise_model(sigma_rad: float, robust: str | None = "huber", k: float | None = None):
    """1-D noise model of σ ``sigma_rad``, wrapped by :func:`robust_noise`."""
    return robust_noise(gtsam.noiseModel.Isotropic.Sigma(1, _check_sigma(sigma_rad)), robust, k)


def _rot_matrix(r) -> np.ndarray:
    if isinstance(r, gtsam.Pose3):
        return r.rotation().matrix()
    if isinstance(r, gtsam.Rot3):
        return r.matrix()
    R = np.asarray(r, float)
    if R.shape != (3, 3):
        raise ConfigError(f"need a Pose3, Rot3 or 3×3 rotation matrix, got shape {R.shape}")
    return R


def make_yaw_prior(
    pose_key: int,
    yaw_rad: float,
    sigma_rad: float,
    tilt_reference,
    robust: str | None = "huber",
    k: float | None = None,
) -> gtsam.NonlinearFactor:
    """Built-in (no Python callback) yaw measurement on the ``Pose3`` at ``pose_key``:
    a ``PriorFactorPose3`` with rank-one information along the yaw gradient at the
    tilt of ``tilt_reference`` (Pose3, Rot3 or 3×3 body→NED; typically the
    keyframe's initial value). See the module docstring for its accuracy; same
    settings as :func:`make_yaw_factor`."""
    if not math.isfinite(float(yaw_rad)):
        raise ConfigError(f"yaw measurement must be finite, got {yaw_rad!r}")
    sigma = _check_sigma(sigma_rad)
    R_ref = _rot_matrix(tilt_reference)
    d = float(yaw_rad) - math.atan2(R_ref[1, 0], R_ref[0, 0])
    c, s = math.cos(d), math.sin(d)
    R_m = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_ref
    h2 = max(R_m[0, 0] ** 2 + R_m[1, 0] ** 2, MIN_HORIZONTAL_SQ)
    a = np.array([0.0, R_m[2, 1] / h2, R_m[2, 2] / h2])
    info = np.zeros((6, 6))
    info[:3, :3] = np.outer(a, a)
    info += 1e-8 * np.eye(6)
    noise = robust_noise(gtsam.noiseModel.Gaussian.Information(info / sigma**2), robust, k)
    # translation: (almost) no information; centred on the reference's when it has one
    t_ref = tilt_reference.translation() if isinstance(tilt_reference, gtsam.Pose3) else np.zeros(3)
    return gtsam.PriorFactorPose3(int(pose_key), gtsam.Pose3(gtsam.Rot3(R_m), t_ref), noise)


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


def yaw_free_pose_prior_noise(rotation, tilt_sigma_rad: float, position_sigma_m: float):
    """Noise model for a ``PriorFactorPose3`` that pins tilt and position but leaves
    the yaw free: the gauge prior of a smoother whose heading comes from yaw
    measurements (magnetometer) instead of a fixed initial yaw.

    Information in the Pose3 tangent ``[δθ; δt]`` at ``rotation`` (body→NED):
    rotation block ``(I − u uᵀ)/σ_tilt² + 1e-8 u uᵀ/σ_tilt²`` with ``u = Rᵀ e_z``
    the unit rotation about the navigation vertical expressed in the body frame
    (a pure change of heading), translation block ``I/σ_p²``.
    """
    for name, v in (("tilt_sigma_rad", tilt_sigma_rad), ("position_sigma_m", position_sigma_m)):
        if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"{name} must be a positive number, got {v!r}")
    u = _rot_matrix(rotation)[2].copy()
    uu = np.outer(u, u)
    info = np.zeros((6, 6))
    info[:3, :3] = ((np.eye(3) - uu) + 1e-8 * uu) / float(tilt_sigma_rad) ** 2
    info[3:, 3:] = np.eye(3) / float(position_sigma_m) ** 2
    return gtsam.noiseModel.Gaussian.Information(info)
