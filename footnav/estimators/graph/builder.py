"""Factor-graph construction for the smoother.

Variables per keyframe k: ``X(k)`` Pose3 (body → NED), ``V(k)`` velocity in NED,
and per IMU s a bias ``B(s, k)`` (``imuBias.ConstantBias``, sensor frame).

Factors:

* one ``CombinedImuFactor`` (or ``GalileanCombinedImuFactor``) per IMU between
  consecutive keyframes, from the IMU's samples preintegrated with its mounting
  (``setBodyPSensor``): white noise, bias random walk and integration covariance
  set explicitly;
* ``PriorFactorVector`` zero-velocity factors on stance keyframes;
* ``BetweenFactorPose3`` identity ("no motion") factors between still keyframes
  of one stance;
* priors on the first pose (incl. yaw), first velocity and each IMU's first bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from footnav.errors import ConfigError

BACKENDS = ("standard", "galilean")


def X(k: int) -> int:
    return gtsam.symbol("x", k)


def V(k: int) -> int:
    return gtsam.symbol("v", k)


def B(s: int, k: int) -> int:
    return gtsam.symbol("b", (s << 32) | k)


@dataclass(frozen=True)
class ImuNoise:
    """Continuous-time noise of one IMU as the factors use it (SI densities)."""

    gyro_density: float  # rad/s/√Hz
    accel_density: float  # m/s²/√Hz
    gyro_bias_rw: float  # rad/s/√s
    accel_bias_rw: float  # m/s²/√s
    gyro_bias_sigma: float  # rad/s, turn-on prior
    accel_bias_sigma: float  # m/s²
    integration_sigma: float = 1e-3  # √(integration covariance)


def preintegration_params(noise: ImuNoise, gravity: float, body_P_sensor: gtsam.Pose3 | None, combined: bool = True,
                          gyro_axis_scale=None):
    """GTSAM preintegration parameters (NED, gravity +z) with every noise set from
    ``noise``; ``combined`` adds the bias random walks of ``CombinedImuFactor``;
    ``gyro_axis_scale`` (3,) multiplies the gyro density per sensor axis."""
    cls = gtsam.PreintegrationCombinedParams if combined else gtsam.PreintegrationParams
    p = cls.MakeSharedD(gravity)
    scale = np.ones(3) if gyro_axis_scale is None else np.asarray(gyro_axis_scale, float)
    p.setGyroscopeCovariance(np.diag((scale * noise.gyro_density) ** 2))
    p.setAccelerometerCovariance(np.eye(3) * noise.accel_density**2)
    p.setIntegrationCovariance(np.eye(3) * noise.integration_sigma**2)
    if combined:
        p.setBiasOmegaCovariance(np.eye(3) * noise.gyro_bias_rw**2)
        p.setBiasAccCovariance(np.eye(3) * noise.accel_bias_rw**2)
    if body_P_sensor is not None:
        p.setBodyPSensor(body_P_sensor)
    return p


def midpoint_accel(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """(N, 3) each specific-force sample turned into the body frame at the middle
    of its interval ``[t_k, t_k+1)``: ``Exp(½ ω_k Δt_k) f_k`` (Rodrigues, the last
    sample with the previous interval).

    GTSAM's preintegration (and :mod:`~footnav.estimators.graph.strapdown`, which
    reproduces it sample by sample) rotates ``f_k`` with the attitude at the
    *start* of the interval, then turns by ``ω_k Δt_k``; at a swing's 10 rad/s and
    200 Hz that is a 1.4° lag of the specific force. Fed the turned samples, the
    same update rotates them with the interval's mean attitude (second order). On
    the real recordings (3DM-GX3-25 and 3DM-GX5-25) it lowers the smoother's
    errors; on the simulator's instantaneous samples it raises them, so whether it
    corrects the integration or a lag of these devices' accelerometers is open,
    and the smoother uses it only on request (``accel_rotation="midpoint"``)."""
    t = np.asarray(t, float)
    dt = np.diff(t)
    dt = np.append(dt, dt[-1] if len(dt) else 0.0)
    theta = 0.5 * np.asarray(gyro, float) * dt[:, None]
    f = np.asarray(accel, float)
    angle = np.linalg.norm(theta, axis=1)
    small = angle < 1e-12
    k = np.where(small[:, None], 0.0, theta / np.where(small, 1.0, angle)[:, None])
    c, s_ = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return f * c + np.cross(k, f) * s_ + k * np.einsum("ij,ij->i", k, f)[:, None] * (1.0 - c)


def preintegrate(params, backend: str, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, kf: np.ndarray, bias_hat=None, combined: bool = True):
    """One preintegrated measurement per keyframe interval ``[kf[i], kf[i+1])``."""
    if backend not in BACKENDS:
        raise ConfigError(f"unknown preintegration backend {backend!r}; choose from {BACKENDS}")
    if combined:
        cls = gtsam.PreintegratedCombinedMeasurementsG if backend == "galilean" else gtsam.PreintegratedCombinedMeasurements
    else:
        cls = gtsam.PreintegratedImuMeasurementsG if backend == "galilean" else gtsam.PreintegratedImuMeasurements
    dts = np.diff(t).tolist()
    acc = np.ascontiguousarray(accel, dtype=float)
    gyr = np.ascontiguousarray(gyro, dtype=float)
    accs = list(acc)  # views, one conversion per sample instead of per call
    gyrs = list(gyr)
    zero = gtsam.imuBias.ConstantBias()
    out = []
    for i in range(len(kf) - 1):
        b = zero if bias_hat is None else bias_hat[i]
        pim = cls(params, b)
        integrate = pim.integrateMeasurement
        for k in range(int(kf[i]), int(kf[i + 1])):
            integrate(accs[k], gyrs[k], dts[k])
        out.append(pim)
    return out


def imu_factor(backend: str, i: int, j: int, s: int, pim):
    if backend == "galilean":
        return gtsam.GalileanCombinedImuFactor(X(i), V(i), X(j), V(j), B(s, i), B(s, j), pim)
    return gtsam.CombinedImuFactor(X(i), V(i), X(j), V(j), B(s, i), B(s, j), pim)


def imu_factor_shared_bias(backend: str, i: int, j: int, s: int, bias_index: int, pim):
    """IMU factor whose bias is the segment bias ``B(s, bias_index)`` (held constant
    over the interval; the bias chain runs between segments)."""
    if backend == "galilean":
        return gtsam.GalileanImuFactor(X(i), V(i), X(j), V(j), B(s, bias_index), pim)
    return gtsam.ImuFactor(X(i), V(i), X(j), V(j), B(s, bias_index), pim)


def huber(base, k: float | None):
    if not k:
        return base
    return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(k), base)
