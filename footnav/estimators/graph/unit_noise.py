"""Per-unit factor models of an IMU array: noise scales and bias priors.

The smoother's IMU densities are *model-error* densities shared by every unit.
A poor member of an array (noisier, larger scale-factor and misalignment errors)
must count less, so each unit's densities are scaled by how much noisier it is
than its peers, measured on stance data:

* the members' samples are rotated into the body frame (``mounting``) and the
  samples where the foot is still (detector stance and primary |ω| below
  ``still_gyro``, runs trimmed at both ends) kept;
* white-noise σ per member and sensor type by
  :func:`footnav.arrays.fusion.stance_noise` (with three or more members the
  three-cornered hat on pairwise differences, which cancels any motion common to
  the array; with two, each member's variance about its stance means);
* with ``k_s = σ_s / σ_ref``, ``σ_ref`` the lower median of the members' σ (the
  best of two, the median of three, the second best of four: one bad unit cannot
  raise the reference), ``scale_s = k_s²`` beyond :data:`SCALE_DEADBAND`, else 1.
  Squared: a noisier unit's deterministic errors (scale factor, misalignment,
  non-linearity) are correlated over a swing and do not average down like white
  noise (with ``k_s`` alone a degraded unit still made a simulated array worse).
  Beyond ``k_s`` > :data:`DROP_RATIO` (either sensor) the unit is in effect
  dropped (:data:`DROPPED_SCALE`): it would add only its deterministic errors. A
  unit as good as its peers keeps the shared densities exactly; a single unit
  always does.

The unit's white-noise densities and bias random walks are multiplied by its
scale (gyro scale for the gyro terms, accelerometer scale for the accelerometer
terms); its model error is taken to grow with its sensor error.

The accelerometer *model-error* density (foot impacts, vibration,
discretisation, scale-factor and non-linearity errors at swing dynamics) is
largely common to co-located units: M factors with the single-unit density
would count it M times and let the IMU factors overrule the zero-velocity
updates. So in an M-unit array each unit's accelerometer white-noise density is further
multiplied by ``M ** ARRAY_ACCEL_EXPONENT`` (1: the array's accelerometers
together carry the information of one unit at √M × the single-unit density),
M the effective number of units ``Σ 1/scale_a²`` (a unit down-weighted for its
noise hardly counts); chosen over √M and over no scaling on the simulated array
Monte Carlo (``benchmarks/montecarlo_arrays.py``; figures in
docs/results/graph-smoother.md). A single unit is unaffected.

:func:`unit_models` also attaches each unit's turn-on bias estimate
(:mod:`~footnav.estimators.graph.bias_init`) when asked.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from footnav.estimators.graph.bias_init import stance_bias, still_runs
from footnav.estimators.graph.builder import ImuNoise
from footnav.rotations import quat_to_matrix

BIAS_INITS = ("none", "stance")

#: noise ratios up to this count as "as good as its peers" (estimation scatter,
#: deterministic differences between good units): scale 1
SCALE_DEADBAND = 1.5

#: noise ratio beyond which a unit is in effect dropped: its densities are
#: multiplied by DROPPED_SCALE (its factors keep the graph well posed but carry
#: ~1e-8 of a good unit's information)
DROP_RATIO = 3.0
DROPPED_SCALE = 1e4

#: an M-unit array's accelerometer densities are multiplied by M ** this
ARRAY_ACCEL_EXPONENT = 1.0


@dataclass(frozen=True)
class UnitModel:
    """Factor settings of one array member: ``noise`` (its densities), ``bias``
    (6,) initial value and prior centre (accel m/s², gyro rad/s), ``bias_cov``
    (6, 6) prior covariance, ``scale`` (gyro, accel) applied to the densities."""

    noise: ImuNoise
    bias: np.ndarray
    bias_cov: np.ndarray
    scale: tuple


def noise_scales(streams, stance: np.ndarray, still_gyro: float = 0.3, min_still: int = 8) -> np.ndarray:
    """(M, 2) per-unit (gyro, accel) noise scale, 1 or above the dead band (module docstring); ones when
    fewer than two members or too few still samples."""
    from footnav.arrays.fusion import stance_noise
    from footnav.errors import DataError

    M = len(streams)
    ones = np.ones((M, 2))
    if M < 2:
        return ones
    R = [quat_to_matrix(s.mounting) for s in streams]
    gyro = np.stack([s.gyro @ r.T for s, r in zip(streams, R)])
    accel = np.stack([s.accel @ r.T for s, r in zip(streams, R)])
    still = np.zeros(len(stance), bool)
    for a, b in still_runs(streams[0].gyro, stance, still_gyro):
        still[a:b] = True
    if still.sum() < 4 * min_still:
        return ones
    out = np.empty((M, 2))
    for col, x in enumerate((gyro, accel)):
        try:
            sig = stance_noise(x, still, min_still)
        except DataError:
            return ones
        ref = np.sort(sig)[(M - 1) // 2]
        ratio = sig / ref if ref > 0 else np.ones(M)
        out[:, col] = np.where(ratio > SCALE_DEADBAND, ratio**2, 1.0)
    # a unit far noisier than its peers (either sensor) is in effect dropped
    out[np.max(out, axis=1) > DROP_RATIO**2] = DROPPED_SCALE
    return out


def unit_models(streams, stance: np.ndarray, gravity: float, noise: ImuNoise, per_unit_noise: bool = True,
                bias_init: str = "stance", still_gyro: float = 0.3) -> list[UnitModel]:
    """One :class:`UnitModel` per stream (on the primary's time base)."""
    scales = noise_scales(streams, stance, still_gyro) if per_unit_noise else np.ones((len(streams), 2))
    # effective number of units: a down-weighted unit adds little information
    array_accel = float(np.sum(1.0 / scales[:, 1] ** 2)) ** ARRAY_ACCEL_EXPONENT if per_unit_noise else 1.0
    out = []
    for s, (kg, ka) in zip(streams, scales):
        nz = dataclasses.replace(
            noise,
            gyro_density=noise.gyro_density * kg,
            accel_density=noise.accel_density * ka * array_accel,
            gyro_bias_rw=noise.gyro_bias_rw * kg,
            accel_bias_rw=noise.accel_bias_rw * ka,
        )
        if bias_init == "stance":
            est = stance_bias(s.gyro, s.accel, stance, gravity, noise.gyro_bias_sigma, noise.accel_bias_sigma, still_gyro)
            bias, cov = est.bias, est.covariance
        else:
            bias = np.zeros(6)
            cov = np.diag(np.r_[np.full(3, noise.accel_bias_sigma**2), np.full(3, noise.gyro_bias_sigma**2)])
        out.append(UnitModel(nz, bias, cov, (float(kg), float(ka))))
    return out
