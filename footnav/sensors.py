"""Sensor error models shared by the filters, the smoother and the simulator.

Noise is specified as a datasheet does, and converted to SI here so no estimator
carries magic numbers:

* ``gyro_arw``: angle random walk, rad/s/√Hz (= rad/√s). Datasheet °/√h ÷ 60 → °/√s.
* ``accel_vrw``: velocity random walk, m/s²/√Hz (= m/s/√s).
* ``gyro_bias_instability``: rad/s (Allan-deviation floor); ``accel_bias_instability``: m/s².
* ``gyro_bias_rw`` / ``accel_bias_rw``: bias random walk, rad/s/√s and m/s²/√s.
* ``gyro_bias_sigma`` / ``accel_bias_sigma``: turn-on bias 1-σ, the prior of a filter.
* ``gyro_trust_limit``: rad/s per axis above which the device's gyro output is not
  trusted (it piles up or flattens near its range), or None. The graph smoother
  loosens its rotation model on that axis wherever a sample goes beyond it
  (:mod:`footnav.estimators.graph.gyro_limit`).

For a discrete filter at rate ``fs`` the per-sample white-noise standard deviation
is ``density * sqrt(fs)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from footnav.base import Registry
from footnav.errors import ConfigError

DEG = math.pi / 180.0
G0 = 9.80665
#: m/s²: the gravity a setting may give; Earth's surface gravity is 9.78-9.83 (a value
#: outside is a unit or typing slip, and it would drive the vertical channel away)
GRAVITY_RANGE = (9.7, 9.9)


def check_gravity(owner: str, value, setting: str = "gravity") -> None:
    """:class:`ConfigError` unless ``value`` (m/s²) lies in :data:`GRAVITY_RANGE`."""
    lo, hi = GRAVITY_RANGE
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ConfigError(f"{owner}: {setting} must be Earth's gravity in m/s², between {lo:g} and {hi:g}, got {value!r}")


@dataclass(frozen=True)
class ImuNoiseModel:
    """Continuous-time IMU error model in SI units (see module docstring)."""

    name: str
    gyro_arw: float
    accel_vrw: float
    gyro_bias_instability: float
    accel_bias_instability: float
    gyro_bias_rw: float
    accel_bias_rw: float
    gyro_bias_sigma: float
    accel_bias_sigma: float
    gyro_trust_limit: float | None = None

    def scaled(self, factor: float) -> "ImuNoiseModel":
        """All white-noise and random-walk terms multiplied by ``factor`` (a degraded unit)."""
        return dataclasses.replace(
            self,
            name=f"{self.name}x{factor:g}",
            gyro_arw=self.gyro_arw * factor,
            accel_vrw=self.accel_vrw * factor,
            gyro_bias_instability=self.gyro_bias_instability * factor,
            accel_bias_instability=self.accel_bias_instability * factor,
            gyro_bias_rw=self.gyro_bias_rw * factor,
            accel_bias_rw=self.accel_bias_rw * factor,
        )


def _deg_per_sqrt_h(x: float) -> float:
    """°/√h → rad/√s."""
    return x / 60.0 * DEG


def _deg_per_h(x: float) -> float:
    return x / 3600.0 * DEG


#: sensor model name → :class:`ImuNoiseModel` (a :class:`footnav.base.Registry`)
SENSOR_MODELS: Registry = Registry("sensor model", {
    # MicroStrain 3DM-GX5-25 datasheet: gyro noise 0.005 °/s/√Hz, bias instability 8 °/h;
    # accel noise 100 µg/√Hz, bias instability 0.04 mg.
    "3dm-gx5-25": ImuNoiseModel(
        name="3dm-gx5-25",
        gyro_arw=0.005 * DEG,
        accel_vrw=100e-6 * G0,
        gyro_bias_instability=_deg_per_h(8.0),
        accel_bias_instability=0.04e-3 * G0,
        gyro_bias_rw=_deg_per_h(8.0) / 30.0,
        accel_bias_rw=0.04e-3 * G0 / 30.0,
        gyro_bias_sigma=0.08 * DEG,
        accel_bias_sigma=2e-3 * G0,
    ),
    # MicroStrain 3DM-GX3-25: gyro 0.03 °/s/√Hz, 18 °/h; accel 80 µg/√Hz, 0.04 mg.
    "3dm-gx3-25": ImuNoiseModel(
        name="3dm-gx3-25",
        gyro_arw=0.03 * DEG,
        accel_vrw=80e-6 * G0,
        gyro_bias_instability=_deg_per_h(18.0),
        accel_bias_instability=0.04e-3 * G0,
        gyro_bias_rw=_deg_per_h(18.0) / 30.0,
        accel_bias_rw=0.04e-3 * G0 / 30.0,
        gyro_bias_sigma=0.25 * DEG,
        accel_bias_sigma=3e-3 * G0,
        # the output piles up / tops out just above 9 rad/s, beyond which a swing's
        # heading goes wrong (docs/results/graph-smoother.md, "Gyro trust limit")
        gyro_trust_limit=9.0,
    ),
    # YEI 3-Space (thesis Table 1): bias stability 4 °/h, ARW 0.45 °/√h; MMA8451Q
    # accelerometer ~99 µg/√Hz, turn-on offset ±17 mg.
    "yei-3space": ImuNoiseModel(
        name="yei-3space",
        gyro_arw=_deg_per_sqrt_h(0.45),
        accel_vrw=99e-6 * G0,
        gyro_bias_instability=_deg_per_h(4.0),
        accel_bias_instability=0.1e-3 * G0,
        gyro_bias_rw=_deg_per_h(4.0) / 30.0,
        accel_bias_rw=0.1e-3 * G0 / 30.0,
        gyro_bias_sigma=0.5 * DEG,
        accel_bias_sigma=17e-3 * G0,
    ),
    # Xsens MTw (thesis Table 1): 20 °/h, ARW 3 °/√h (≈ 0.05 °/s/√Hz); accel 200 µg/√Hz.
    "xsens-mtw": ImuNoiseModel(
        name="xsens-mtw",
        gyro_arw=_deg_per_sqrt_h(3.0),
        accel_vrw=200e-6 * G0,
        gyro_bias_instability=_deg_per_h(20.0),
        accel_bias_instability=0.1e-3 * G0,
        gyro_bias_rw=_deg_per_h(20.0) / 30.0,
        accel_bias_rw=0.1e-3 * G0 / 30.0,
        gyro_bias_sigma=0.5 * DEG,
        accel_bias_sigma=5e-3 * G0,
    ),
    # MicroStrain 3DM-GX1 (thesis Table 1): 70 °/h, ARW 3.5 °/√h.
    "3dm-gx1": ImuNoiseModel(
        name="3dm-gx1",
        gyro_arw=_deg_per_sqrt_h(3.5),
        accel_vrw=400e-6 * G0,
        gyro_bias_instability=_deg_per_h(70.0),
        accel_bias_instability=0.2e-3 * G0,
        gyro_bias_rw=_deg_per_h(70.0) / 30.0,
        accel_bias_rw=0.2e-3 * G0 / 30.0,
        gyro_bias_sigma=1.0 * DEG,
        accel_bias_sigma=10e-3 * G0,
    ),
    # A generic MEMS consumer-grade unit when nothing is known.
    "generic-mems": ImuNoiseModel(
        name="generic-mems",
        gyro_arw=0.01 * DEG,
        accel_vrw=150e-6 * G0,
        gyro_bias_instability=_deg_per_h(10.0),
        accel_bias_instability=0.1e-3 * G0,
        gyro_bias_rw=_deg_per_h(10.0) / 30.0,
        accel_bias_rw=0.1e-3 * G0 / 30.0,
        gyro_bias_sigma=0.5 * DEG,
        accel_bias_sigma=10e-3 * G0,
    ),
})


def sensor_model(name: str) -> ImuNoiseModel:
    if name not in SENSOR_MODELS:
        raise ConfigError(f"unknown sensor model {name!r}; known: {', '.join(SENSOR_MODELS)}")
    return SENSOR_MODELS[name]
