"""Turn-on bias estimates of each unit from its own stance data, for the smoother.

A MEMS unit's turn-on bias (YEI 3-Space class: gyro 0.5 °/s, accelerometer 17 mg
1 σ) is far larger than what the graph can pull out of a walk on its own: the
vertical gyro bias is only seen through the short no-motion stretches, so a
weak zero-mean prior leaves a heading drift of tens of degrees per lap. But the
foot is stationary in stance, so there the unit itself measures its bias:

* **gyro**: ω = b_g + noise on a stationary foot (earth rate, ≤ 7e-5 rad/s, is
  below a MEMS unit's bias stability and ignored). Over the *still* samples of
  each stance (detector stance and |ω| below ``still_gyro``) the per-stance mean
  is a bias sample; the estimate is the per-axis median over stances (a stance
  with foot roll cannot drag it), its 1-σ uncertainty
  ``sqrt((1.4826·MAD/√n)² + floor²)``, the floor standing for motion left in the
  stances and bias instability over the walk.
* **accelerometer**: f = −Rᵀ g_n + b_a in stance, so only the component along
  the measured gravity direction u (unit vector of the median stance specific
  force, sensor frame) is seen, as ``|f̄| − g``. The estimate is ``(|f̄| − g) u``
  with a tight σ along u and the sensor model's turn-on σ across (those two
  components are indistinguishable from tilt in stance and are left to the
  graph). ``g`` is the gravity the smoother uses; when it is taken from the
  primary unit's own stance norm, the primary's along-gravity bias is zero by
  construction (it is absorbed into g, which is harmless for dead reckoning).

The result is used as each unit's initial bias value and as the centre of its
first bias prior (a full 6×6 covariance, order accel then gyro as in
``gtsam.imuBias.ConstantBias``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from footnav.data.model import intervals

#: 1-σ floor of a stance gyro-bias estimate, rad/s (foot motion left in the still
#: stance samples of real recordings, bias instability over a walk)
GYRO_INIT_FLOOR = 2e-4

#: 1-σ floor of the along-gravity accelerometer bias estimate, m/s²
ACCEL_INIT_FLOOR = 5e-3

#: shortest still run of a stance that yields a bias sample, samples
MIN_STILL_SAMPLES = 5

#: samples (at least, or this fraction of the run) dropped at each end of a still run
EDGE_TRIM_SAMPLES = 2
EDGE_TRIM_FRACTION = 0.1


@dataclass(frozen=True)
class BiasInit:
    """One unit's turn-on bias estimate: ``bias`` (6,) = (accel m/s², gyro rad/s)
    in the sensor frame and its (6, 6) covariance; ``n_stances`` used."""

    bias: np.ndarray
    covariance: np.ndarray
    n_stances: int


def still_runs(gyro: np.ndarray, stance: np.ndarray, still_gyro: float) -> list[tuple[int, int]]:
    """[start, stop) runs of stance samples whose gyro norm is below ``still_gyro``
    rad/s, trimmed at both ends (a stance's first and last samples carry heel and
    toe motion) and at least :data:`MIN_STILL_SAMPLES` long after trimming."""
    still = np.asarray(stance, bool) & (np.linalg.norm(gyro, axis=1) < still_gyro)
    runs = []
    for a, b in intervals(still):
        cut = max(EDGE_TRIM_SAMPLES, int(EDGE_TRIM_FRACTION * (b - a)))
        if b - a - 2 * cut >= MIN_STILL_SAMPLES:
            runs.append((int(a + cut), int(b - cut)))
    return runs


def stance_bias(gyro: np.ndarray, accel: np.ndarray, stance: np.ndarray, gravity: float,
                gyro_sigma: float, accel_sigma: float, still_gyro: float = 0.3) -> BiasInit:
    """Turn-on bias estimate of one unit (module docstring).

    ``gyro`` rad/s and ``accel`` m/s² (N, 3) in the unit's sensor frame, ``stance``
    (N,) flags on the same samples, ``gravity`` m/s²; ``gyro_sigma``/``accel_sigma``
    are the prior σ when the data say nothing (no still stance) and the accel σ
    across gravity. With no usable stance the estimate is zero with those σ."""
    runs = still_runs(gyro, stance, still_gyro)
    cov = np.diag(np.r_[np.full(3, accel_sigma**2), np.full(3, gyro_sigma**2)])
    if len(runs) < 3:
        return BiasInit(np.zeros(6), cov, len(runs))
    c_g = np.concatenate([np.zeros((1, 3)), np.cumsum(gyro, axis=0)])
    c_a = np.concatenate([np.zeros((1, 3)), np.cumsum(accel, axis=0)])
    a, b = np.array(runs).T
    n = (b - a)[:, None]
    g_means = (c_g[b] - c_g[a]) / n
    f_means = (c_a[b] - c_a[a]) / n
    c_g2 = np.concatenate([np.zeros((1, 3)), np.cumsum(gyro**2, axis=0)])
    within = np.maximum((c_g2[b] - c_g2[a]) / n - g_means**2, 0.0) / np.maximum(n - 1, 1)  # noise of each mean
    bg = np.median(g_means, axis=0)
    spread = 1.4826 * np.median(np.abs(g_means - bg), axis=0)
    if np.any(spread**2 > gyro_sigma**2 + np.median(within, axis=0)):
        # the stances disagree by more than the prior allows: foot motion, not bias
        bg = np.zeros(3)
        sg = np.full(3, gyro_sigma)
    else:
        sg = np.minimum(np.sqrt((spread / np.sqrt(len(runs))) ** 2 + GYRO_INIT_FLOOR**2), gyro_sigma)
    f = np.median(f_means, axis=0)
    norm = float(np.linalg.norm(f))
    u = f / norm
    norms = np.linalg.norm(f_means, axis=1)
    along = norm - gravity
    spread_a = 1.4826 * float(np.median(np.abs(norms - np.median(norms))))
    s_along = min(np.sqrt((spread_a / np.sqrt(len(runs))) ** 2 + ACCEL_INIT_FLOOR**2), accel_sigma)
    # covariance: σ_along² u uᵀ + σ_across² (I − u uᵀ)
    plausible = abs(along) < 3 * accel_sigma and spread_a < accel_sigma
    P = np.outer(u, u)
    cov_a = s_along**2 * P + accel_sigma**2 * (np.eye(3) - P) if plausible else accel_sigma**2 * np.eye(3)
    cov = np.zeros((6, 6))
    cov[:3, :3] = cov_a
    cov[3:, 3:] = np.diag(sg**2)
    ba = along * u if plausible else np.zeros(3)
    return BiasInit(np.r_[ba, bg], cov, len(runs))
