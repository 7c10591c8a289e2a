"""The factor-graph smoother: a whole walk refined at once with GTSAM.

Model (see :mod:`~footnav.estimators.graph.builder` for the factors)::

    keyframes   x_k = (R_k, p_k, v_k) of the body reference point; per IMU s a bias
                b_s,c per gait cycle c (bias_chain="stance", default) or per keyframe
    IMU         ImuFactor(x_k, x_k+1, b_s,c(k) | preintegrated z_s)   (per IMU s,
                mounting and lever arm by setBodyPSensor; Galilean backend default)
    bias        b_s,c+1 - b_s,c ~ N(0, σ_rw² Δt)   (floored, see BIAS_STEP_FLOOR)
                b_s,0 ~ N(0, σ_turn-on²)            (sensor class, footnav.sensors)
    ZUPT        v_k ~ N(0, σ_v,k² I)                 (stance keyframes, σ grows with |ω|)
    no motion   x_a⁻¹ x_b ~ N(I, Σ_still)            (still part of a stance)
    heading     wrap(ψ(R_k) − ψ_mag) ~ Huber(σ_mag)  (optional, use_magnetometer)
    gauge       x_0 ~ N(x̂_0, Σ_0)                    (position, tilt; yaw unless heading)

solved by Levenberg-Marquardt from ZUPT-reset dead reckoning. The IMU white-noise
densities are *model-error* densities (foot impacts, vibration, discretisation),
well above a datasheet's sensor noise; the defaults were chosen on the
pyshoe-vicon recordings (see the benchmark/test notes) and hold for all of them.

Sample timing: the preintegration takes sample ``k`` over ``[t_k, t_k+1)`` (GTSAM's
convention), so the state at ``t_k`` holds samples ``0 … k-1``; the EKF integrates
sample ``k`` over ``(t_k-1, t_k]``. The smoother's output therefore sits one
sample behind the EKF's. On pyshoe-vicon, scoring it one sample later lowers the
pyshoe-style median from 0.0431 to 0.0410 m (``benchmarks/sensitivity_pyshoe.py``).
Integrating each sample over the interval that ends at its stamp did not help
(measured before the gyro trust limit): the exact form, each sample's step from
the previous stamp, gave 0.0528 m against 0.0524 m, with ATE 0.0647 → 0.0680 m
and xio-gait-tracking's end error 0.081 → 0.116 m. The stamps there carry about
0.1 ms of white jitter (lag-1 autocorrelation of the spacing −0.4 to −0.5), so
which step a sample gets is noise. With uniform stamps both conventions give ATE
0.0658 m. So GTSAM's convention stays.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import gtsam
import numpy as np

from footnav.data.model import Recording, Trajectory
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator
from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.estimators.graph import builder
from footnav.estimators.graph.builder import B, V, X, ImuNoise
from footnav.estimators.graph.gyro_limit import loosen_beyond_limit
from footnav.estimators.graph.heading import add_heading_factors, magnetic_headings, rotate_about_vertical
from footnav.estimators.graph.keyframes import Keyframes, select_keyframes
from footnav.estimators.graph.reconstruct import interpolate_covariances, per_sample_states
from footnav.estimators.graph.initialise import initial_states
from footnav.estimators.graph.solve import batch_marginals, solve_batch
from footnav.estimators.graph.stance import fill_missed_stances, protect_stances, stance_model
from footnav.estimators.graph.stance_selection import HeldOutStanceSelection, as_stance_selection
from footnav.estimators.graph.unit_noise import BIAS_INITS, unit_models
from footnav.factors.yaw import yaw_free_pose_prior_noise
from footnav.rotations import matrix_to_quat, quat_to_matrix
from footnav.sensors import SENSOR_MODELS, sensor_model


#: smallest bias change allowed between gait cycles (accel m/s², gyro rad/s), 1 σ
BIAS_STEP_FLOOR = (1e-4, 1e-5)

#: most stances at which biases (and their marginal sigmas) are reported
MAX_BIAS_REPORTS = 64
#: walking SHOE threshold of the default detector (the adaptive SHOE's upper
#: bound): the smoother tolerates false stances through its ZUPT rejection better
#: than it tolerates missed stances at a run (measured on pyshoe-vicon).
DEFAULT_SHOE_THRESHOLD = 1e8


def _default_detector() -> ZeroVelocityDetector:
    from footnav.detectors import make_detector

    return make_detector("shoe-adaptive", threshold=DEFAULT_SHOE_THRESHOLD)


@dataclass
class GraphSmoother(Estimator):
    """Batch factor-graph smoother over a whole walk (GTSAM, Levenberg-Marquardt).

    Settings
    --------
    detector: zero-velocity detector run on the primary stream (default: SHOE
        with the walking threshold 1e8, lowered for gentle motion such as a
        crawl; :class:`~footnav.detectors.adaptive.AdaptiveSHOE`).
    desaturation: restore gyro peaks clipped at the sensor's range before
        estimating (:class:`~footnav.preprocessing.GyroDesaturation`; ``true`` or
        a dict of its settings from the command line); None (default) off.
    sensor: sensor model name in :data:`footnav.sensors.SENSOR_MODELS` for bias
        priors and random walks; ``"auto"`` uses ``recording.metadata["sensor_model"]``
        when present, else ``"generic-mems"``.
    backend: ``"standard"`` (CombinedImuFactor) or ``"galilean"``
        (GalileanCombinedImuFactor) preintegration.
    accel_rotation: ``"start"`` (GTSAM's update: each specific-force sample
        rotated with the attitude at the start of its interval) or ``"midpoint"``
        (samples first turned by half their interval's rotation,
        :func:`~footnav.estimators.graph.builder.midpoint_accel`; on pyshoe-vicon
        the ATE median goes 0.0601 → 0.0578 m but the pyshoe-style median
        0.0431 → 0.0460 m, on llio-own 4 of 7 walks improve and 2 get worse: not
        the default).
    gyro_trust_limit: rad/s; in every keyframe interval holding a sample beyond it on
        a sensor axis, that axis's gyro density is multiplied by ``gyro_limit_scale``
        (:mod:`~footnav.estimators.graph.gyro_limit`: the rotation lost near the
        range is then recovered from the next stance's tilt, heading included).
        ``"auto"`` (default) takes the sensor model's ``gyro_trust_limit`` (3DM-GX3-25:
        9 rad/s; on pyshoe-vicon the pyshoe-style median 0.0524 → 0.0431 m); None off.
    gap_fill: re-detect (10× threshold, twice) inside swings longer than this
        multiple of the median swing (missed stances at a run), except where
        more than half of the swing would become stance (slow movement) or the
        detector lowered its threshold for gentle motion; 0 disables (:func:`~footnav.estimators.graph.stance.fill_missed_stances`).
    stance_selection: None (default), or choose between the detector's flags and
        SHOE at a range of thresholds by how well each predicts held-out stances
        (:class:`~footnav.estimators.graph.stance_selection.HeldOutStanceSelection`;
        ``true`` or a dict of its settings from the command line). About 50 extra
        smoothings; on pyshoe-vicon it mends two runs and lowers the mean error.
    stance_dt, swing_dt: keyframe spacing in stance / swing, s.
    accel_noise, gyro_noise: white-noise densities of the IMU factors, m/s²/√Hz and
        rad/s/√Hz (model error; never below the sensor model's own).
    integration_sigma: √ of the preintegration's integration covariance.
    bias_prior_scale: multiplies the sensor model's turn-on bias sigmas.
    bias_rw_scale: multiplies the sensor model's bias random walks.
    zupt_sigma, zupt_lever, zupt_huber: stance velocity model
        (:mod:`~footnav.estimators.graph.stance`); ``zupt_huber`` 0 disables Huber.
    zupt_reject: after a first solve, drop the ZUPTs whose solved speed exceeds
        this many σ and solve again (0 disables); ``reject_rounds`` times at most.
        A stance that would lose every ZUPT keeps its most consistent one when
        its neighbouring swings would otherwise join into one longer than
        ``reject_keep_ratio`` × the typical swing (a run's brief, rolling stance
        is real; :func:`~footnav.estimators.graph.stance.protect_stances`; 0
        disables).
    still_gyro, still_accel: stationarity for the no-motion factor, rad/s and m/s²
        (mean gyro norm over ±½ ``stance_dt`` at each keyframe). A stance that
        still turns the foot makes the factor pull the gyro bias onto the turn
        (gaitmap-example at 0.3 rad/s: z bias −8.7e-3 rad/s, ATE 0.84 m); 0.1
        keeps only the quiet part (there 0.20 m; pyshoe-vicon pyshoe-style median
        0.0599 → 0.0524 m before the gyro trust limit, 28 of 40 trials better;
        xio-gait-tracking end error 0.136 → 0.081 m; llio-own within 2 cm on every
        walk). The units' bias and
        noise estimates use their own criterion
        (:func:`~footnav.estimators.graph.bias_init.still_runs`, 0.3 rad/s per sample).
    still_sigma_rot, still_sigma_pos: no-motion factor sigmas, rad and m.
    initial_yaw: heading of the first pose, rad (the gauge prior; unused when
        magnetic headings are used).
    use_magnetometer: add a Huber-robust yaw measurement
        (:func:`footnav.factors.yaw.make_yaw_prior`, a built-in factor: a Python
        ``CustomFactor`` costs ~10× per iteration on a long walk) at the middle
        keyframe of each stance whose tilt-compensated field passes the disturbance
        gate (:func:`footnav.factors.magnetometer.stream_headings`, true-north
        headings: magnetic + ``declination``). The initial path is turned onto them
        (:func:`~footnav.factors.magnetometer.heading_offset`) and the gauge prior
        leaves the first yaw free (:func:`~footnav.factors.yaw.yaw_free_pose_prior_noise`),
        so the output is in true north. With no accepted stance the walk is
        solved as without. mag_sigma: rad. declination: rad, east positive.
    gravity: m/s², ``None`` → median specific-force norm over stance samples.
    bias_chain: ``"keyframe"``: a bias per keyframe, ``CombinedImuFactor`` between
        keyframes (random walk inside the factor); ``"stance"``: one bias per gait
        cycle (from a stance start to the next), ``ImuFactor`` between keyframes and
        ``BetweenFactorConstantBias`` (σ = random walk · √Δt) between cycles —
        several times faster to solve, as accurate on pyshoe-vicon.
    per_unit_noise: scale each array member's densities by its stance noise
        relative to its peers (:mod:`~footnav.estimators.graph.unit_noise`).
    bias_init: ``"stance"``: each unit's turn-on bias estimated from its still
        stance samples is its initial value and prior centre, the prior σ its
        uncertainty (:mod:`~footnav.estimators.graph.bias_init`); ``"none"``: zero.
    mode: ``"batch"`` or ``"incremental"`` (ISAM2, keyframe by keyframe).
    compute_covariance: marginal position covariance at each stance, bias sigmas.
    max_iterations: Levenberg-Marquardt iteration limit.

    Results (after :meth:`estimate`): ``timing_`` (s per stage: detection,
    initialise, preintegration, build, solve, output), ``keyframes_``
    (:class:`~footnav.estimators.graph.keyframes.Keyframes`), ``iterations_``,
    ``final_error_`` (½ Σ whitened residual²), ``rejected_zupts_`` (keyframe
    positions whose ZUPT was dropped), ``heading_factors_`` (with the magnetometer),
    ``gyro_limit_`` (the trust limit applied, rad/s, or None) and
    ``loosened_intervals_`` (IMU factors loosened beyond it).
    """

    name: ClassVar[str] = "graph"
    supports_arrays: ClassVar[bool] = True
    kind: ClassVar[str] = "smoother"

    detector: ZeroVelocityDetector = field(default_factory=_default_detector)
    desaturation: GyroDesaturation | None = None
    sensor: str = "auto"
    backend: str = "galilean"
    accel_rotation: str = "start"
    gyro_trust_limit: float | str | None = "auto"
    gyro_limit_scale: float = 50.0
    gap_fill: float = 3.5
    stance_selection: HeldOutStanceSelection | None = None
    stance_dt: float = 0.05
    swing_dt: float = 0.15
    accel_noise: float = 0.035
    gyro_noise: float = 0.5 * np.pi / 180 / np.sqrt(200.0)
    integration_sigma: float = 1e-3
    bias_prior_scale: float = 0.1
    bias_rw_scale: float = 1.0
    zupt_sigma: float = 0.01
    zupt_lever: float = 0.0
    zupt_huber: float = 0.0
    zupt_reject: float = 4.0
    reject_rounds: int = 1
    reject_keep_ratio: float = 2.0
    still_gyro: float = 0.1
    still_accel: float = 1.0
    still_sigma_rot: float = 2e-3
    still_sigma_pos: float = 2e-3
    initial_yaw: float = 0.0
    use_magnetometer: bool = False
    mag_sigma: float = 5.0 * np.pi / 180
    declination: float = 0.0
    gravity: float | None = None
    bias_chain: str = "stance"
    per_unit_noise: bool = True
    bias_init: str = "stance"
    mode: str = "batch"
    compute_covariance: bool = True
    max_iterations: int = 50

    def __post_init__(self) -> None:
        self.desaturation = as_desaturation(self.desaturation, self.name)
        self.stance_selection = as_stance_selection(self.stance_selection, self.name)
        if self.backend not in builder.BACKENDS:
            raise ConfigError(f"graph: backend must be one of {builder.BACKENDS}, got {self.backend!r}")
        if self.accel_rotation not in ("start", "midpoint"):
            raise ConfigError(f"graph: accel_rotation must be 'start' or 'midpoint', got {self.accel_rotation!r}")
        if self.bias_chain not in ("keyframe", "stance"):
            raise ConfigError(f"graph: bias_chain must be 'keyframe' or 'stance', got {self.bias_chain!r}")
        if self.bias_init not in BIAS_INITS:
            raise ConfigError(f"graph: bias_init must be one of {BIAS_INITS}, got {self.bias_init!r}")
        if self.mode not in ("batch", "incremental"):
            raise ConfigError(f"graph: mode must be 'batch' or 'incremental', got {self.mode!r}")
        limit = self.gyro_trust_limit
        if not (limit in (None, "auto") or (isinstance(limit, (int, float)) and not isinstance(limit, bool) and limit > 0)):
            raise ConfigError(f"graph: gyro_trust_limit must be 'auto', None or a rate > 0 rad/s, got {self.gyro_trust_limit!r}")
        if not self.gyro_limit_scale >= 1:
            raise ConfigError(f"graph: gyro_limit_scale must be >= 1, got {self.gyro_limit_scale!r}")
        if self.sensor != "auto" and self.sensor not in SENSOR_MODELS:
            raise ConfigError(f"graph: unknown sensor model {self.sensor!r}; known: auto, {', '.join(SENSOR_MODELS)}")
        if not self.reject_keep_ratio >= 0:
            raise ConfigError(f"graph: reject_keep_ratio must be >= 0, got {self.reject_keep_ratio!r}")
        for name in ("stance_dt", "swing_dt", "accel_noise", "gyro_noise", "integration_sigma", "zupt_sigma", "still_sigma_rot", "still_sigma_pos"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"graph: {name} must be > 0, got {getattr(self, name)!r}")

    # ------------------------------------------------------------------ inputs
    def _streams(self, recording: Recording):
        prim = recording.primary
        out = [prim]
        for s in recording.streams[1:]:
            if s.n_samples == prim.n_samples and np.allclose(s.t, prim.t, atol=1e-4):
                out.append(s)
                continue
            if s.t[0] > prim.t[0] + 0.05 or s.t[-1] < prim.t[-1] - 0.05:
                raise DataError(
                    f"stream {s.name!r} covers {s.t[0]:.3f}-{s.t[-1]:.3f} s but the primary {prim.name!r} "
                    f"covers {prim.t[0]:.3f}-{prim.t[-1]:.3f} s; align the array first (footnav align)",
                    path=recording.source.path or None,
                )
            gyro = np.stack([np.interp(prim.t, s.t, s.gyro[:, i]) for i in range(3)], 1)
            accel = np.stack([np.interp(prim.t, s.t, s.accel[:, i]) for i in range(3)], 1)
            out.append(dataclasses.replace(s, t=prim.t, gyro=gyro, accel=accel, mag=None))
        return out

    def _sensor_model(self, recording: Recording):
        name = self.sensor
        if name == "auto":
            name = str(recording.metadata.get("sensor_model", "generic-mems"))
            if name not in SENSOR_MODELS:
                name = "generic-mems"
        return sensor_model(name)

    def _gyro_limit(self, recording: Recording) -> float | None:
        if self.gyro_trust_limit == "auto":
            return self._sensor_model(recording).gyro_trust_limit
        return self.gyro_trust_limit

    def _noise(self, recording: Recording) -> ImuNoise:
        m = self._sensor_model(recording)
        return ImuNoise(
            gyro_density=max(self.gyro_noise, m.gyro_arw),
            accel_density=max(self.accel_noise, m.accel_vrw),
            gyro_bias_rw=m.gyro_bias_rw * self.bias_rw_scale,
            accel_bias_rw=m.accel_bias_rw * self.bias_rw_scale,
            gyro_bias_sigma=m.gyro_bias_sigma * self.bias_prior_scale,
            accel_bias_sigma=m.accel_bias_sigma * self.bias_prior_scale,
            integration_sigma=self.integration_sigma,
        )

    # ---------------------------------------------------------------- estimate
    def estimate(self, recording: Recording) -> Trajectory:
        timing: dict[str, float] = {}
        import time

        t0 = time.perf_counter()
        recording = desaturate_recording(recording, self.desaturation)
        streams = self._streams(recording)
        prim = streams[0]
        if prim.n_samples < 10:
            raise DataError(f"stream {prim.name!r} has only {prim.n_samples} samples", path=recording.source.path or None)
        det = self.detector.prepare(recording)
        stance = np.asarray(det.detect(prim), bool)
        threshold = det.applied_threshold(prim)
        # gap fill looks for the missed stances of a run; a threshold the detector
        # lowered for gentle motion says there is no run here
        lowered = threshold is not None and threshold < getattr(det, "threshold", threshold)
        if self.gap_fill > 0 and threshold is not None and not lowered:
            try:
                statistic = np.asarray(det.statistic(prim), float)
            except NotImplementedError:
                statistic = None
            if statistic is not None:
                stance = fill_missed_stances(stance, statistic, threshold, self.gap_fill)
        timing["detection"] = time.perf_counter() - t0
        if self.stance_selection is not None and stance.any():
            t0 = time.perf_counter()
            stance = self.stance_selection.select(self, recording, det, stance)
            timing["stance selection"] = time.perf_counter() - t0
        if self.accel_rotation == "midpoint":
            streams = [dataclasses.replace(s, accel=builder.midpoint_accel(s.t, s.gyro, s.accel)) for s in streams]
            prim = streams[0]
        if not stance.any():
            raise EstimationError(
                f"graph: no stance detected in {recording.name!r} (detector {det.name!r}, threshold "
                f"{getattr(det, 'threshold', '?')}); the smoother needs zero-velocity periods"
            )
        t = prim.t - prim.t[0]
        g = self.gravity if self.gravity else float(np.median(np.linalg.norm(prim.accel[stance], axis=1)))
        kfs = select_keyframes(t, stance, self.stance_dt, self.swing_dt)
        if not kfs.in_stance.any():
            raise EstimationError(f"graph: every detected stance in {recording.name!r} is shorter than 3 samples")
        noise = self._noise(recording)
        self.gyro_limit_ = self._gyro_limit(recording)
        setup = self._setup(streams, t, stance, kfs, g, noise, timing, self.gyro_limit_)
        t1 = time.perf_counter()
        if self.mode == "incremental":
            from footnav.estimators.graph.incremental import solve_incremental

            result = solve_incremental(setup["graph"], setup["values"], kfs.n, len(streams))
            marginals = None
            self.iterations_ = 0
            self.final_error_ = float(setup["graph"].error(result))
            self.rejected_zupts_ = np.zeros(0, dtype=np.int64)
        else:
            result, marginals = self._solve_with_rejection(setup, recording, kfs)
        timing["solve"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        traj = self._output(recording, streams, t, stance, kfs, g, result, marginals, setup)
        timing["output"] = time.perf_counter() - t2
        self.timing_ = timing
        self.keyframes_ = kfs
        return traj

    def notes(self) -> list[str]:
        out = []
        if getattr(self, "loosened_intervals_", 0):
            out.append(f"gyro trust limit: {self.loosened_intervals_} IMU factor(s) hold samples beyond "
                       f"{self.gyro_limit_:g} rad/s; their rotation about those axes was loosened "
                       f"(x{self.gyro_limit_scale:g}; gyro_trust_limit=null turns this off)")
        if self.stance_selection is not None and hasattr(self.stance_selection, "scores_"):
            out.append(self.stance_selection.describe())
        return out

    def _setup(self, streams, t, stance, kfs: Keyframes, g, noise: ImuNoise, timing, gyro_limit: float | None = None):
        import time

        t0 = time.perf_counter()
        prim = streams[0]
        R_bs = [quat_to_matrix(s.mounting) for s in streams]
        levers = [np.asarray(s.lever_arm, float) for s in streams]
        idx = kfs.index
        units = unit_models(streams, stance, g, noise, self.per_unit_noise, self.bias_init)
        prim_c = dataclasses.replace(prim, gyro=prim.gyro - units[0].bias[3:], accel=prim.accel - units[0].bias[:3])
        R_nb, p_b, v_b = initial_states(prim_c, t, stance, g, R_bs[0], levers[0], self.initial_yaw, idx)
        headings = None
        if self.use_magnetometer:
            headings = magnetic_headings(prim, kfs, R_nb, self.declination, self.mag_sigma)
        if headings is not None:
            R_nb, p_b, v_b = rotate_about_vertical(headings[1], R_nb, p_b, v_b)
        timing["initialise"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        pims = []
        self.loosened_intervals_ = 0
        for si, s in enumerate(streams):
            bps = None
            if not (np.allclose(s.mounting, [1, 0, 0, 0]) and not np.any(s.lever_arm)):
                bps = gtsam.Pose3(gtsam.Rot3(R_bs[si]), levers[si])
            combined = self.bias_chain == "keyframe"
            params = builder.preintegration_params(units[si].noise, g, bps, combined)
            pims.append(builder.preintegrate(params, self.backend, t, s.gyro, s.accel, idx, combined=combined))
            if gyro_limit is not None:
                def loose(axis_scale, i, s=s, bps=bps, nz=units[si].noise):
                    p = builder.preintegration_params(nz, g, bps, combined, gyro_axis_scale=axis_scale)
                    a, b = int(idx[i]), int(idx[i + 1]) + 1  # this interval's samples only
                    return builder.preintegrate(p, self.backend, t[a:b], s.gyro[a:b], s.accel[a:b], [0, b - a - 1],
                                                combined=combined)[0]

                self.loosened_intervals_ += loosen_beyond_limit(pims[-1], s.gyro, idx, gyro_limit, self.gyro_limit_scale, loose)
        timing["preintegration"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        bias_of = self._bias_index(kfs)
        n_bias = int(bias_of[-1]) + 1
        for k in range(kfs.n):
            values.insert(X(k), gtsam.Pose3(gtsam.Rot3(R_nb[k]), p_b[k]))
            values.insert(V(k), v_b[k].copy())
        for si in range(len(streams)):
            for b in range(n_bias):
                values.insert(B(si, b), gtsam.imuBias.ConstantBias(units[si].bias[:3], units[si].bias[3:]))
        for si in range(len(streams)):
            noise = units[si].noise
            if self.bias_chain == "keyframe":
                for k in range(kfs.n - 1):
                    graph.add(builder.imu_factor(self.backend, k, k + 1, si, pims[si][k]))
            else:
                for k in range(kfs.n - 1):
                    graph.add(builder.imu_factor_shared_bias(self.backend, k, k + 1, si, int(bias_of[k]), pims[si][k]))
                starts = np.searchsorted(bias_of, np.arange(n_bias))
                tb = t[idx[starts]]
                for b in range(n_bias - 1):
                    dtb = max(float(tb[b + 1] - tb[b]), 1e-3)
                    # floored: a navigation-grade random walk over a short cycle makes the
                    # information ~1e12 and the marginals numerically indeterminate
                    sig = np.maximum(np.r_[np.full(3, noise.accel_bias_rw), np.full(3, noise.gyro_bias_rw)] * np.sqrt(dtb),
                                     np.r_[np.full(3, BIAS_STEP_FLOOR[0]), np.full(3, BIAS_STEP_FLOOR[1])])
                    graph.add(gtsam.BetweenFactorConstantBias(B(si, b), B(si, b + 1), gtsam.imuBias.ConstantBias(), gtsam.noiseModel.Diagonal.Sigmas(sig)))
            b0 = gtsam.imuBias.ConstantBias(units[si].bias[:3], units[si].bias[3:])
            graph.add(gtsam.PriorFactorConstantBias(B(si, 0), b0, gtsam.noiseModel.Gaussian.Covariance(units[si].bias_cov)))
        # gauge: first pose (tilt from gravity is observable, keep it loose; position
        # fixed; yaw fixed unless the magnetometer gives the heading)
        if headings is not None:
            gauge_nm = yaw_free_pose_prior_noise(R_nb[0], 0.05, 1e-3)
        else:
            gauge_nm = gtsam.noiseModel.Diagonal.Sigmas(np.array([0.05, 0.05, 1e-3, 1e-3, 1e-3, 1e-3]))
        graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(gtsam.Rot3(R_nb[0]), p_b[0]), gauge_nm))
        graph.add(gtsam.PriorFactorVector(V(0), v_b[0].copy(), gtsam.noiseModel.Isotropic.Sigma(3, 1.0)))
        sm = stance_model(kfs, prim.gyro, prim.accel, g, self.zupt_sigma, self.zupt_lever, self.still_gyro, self.still_accel, max(1, int(round(0.5 * self.stance_dt / max(np.median(np.diff(t)), 1e-6)))))
        zero = np.zeros(3)
        zupt_factor = {}
        for k in np.flatnonzero(kfs.in_stance):
            nm = builder.huber(gtsam.noiseModel.Isotropic.Sigma(3, float(sm.zupt_sigma[k])), self.zupt_huber)
            zupt_factor[int(k)] = graph.size()
            graph.add(gtsam.PriorFactorVector(V(int(k)), zero, nm))
        still_nm = gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, self.still_sigma_rot), np.full(3, self.still_sigma_pos)])
        for a, b in sm.still_pairs:
            graph.add(gtsam.BetweenFactorPose3(X(int(a)), X(int(b)), gtsam.Pose3(), still_nm))
        self.heading_factors_ = 0
        if headings is not None:
            self.heading_factors_ = add_heading_factors(graph, values, kfs, headings[0])
        timing["build"] = time.perf_counter() - t0
        return {"graph": graph, "values": values, "bias_of": bias_of, "stance_model": sm, "zupt_factor": zupt_factor, "R_bs": R_bs, "levers": levers, "noise": noise}

    def _bias_index(self, kfs: Keyframes) -> np.ndarray:
        """(K,) bias key index of each keyframe: the keyframe itself, or its gait
        cycle (cycles start at stance starts) with ``bias_chain="stance"``."""
        if self.bias_chain == "keyframe":
            return np.arange(kfs.n)
        starts = kfs.stances[:, 0]
        return np.searchsorted(starts, kfs.index, side="right").astype(np.int64)

    def _solve_with_rejection(self, setup, recording, kfs: Keyframes):
        """Solve; with ``zupt_reject`` drop the ZUPTs whose solved speed exceeds that
        many σ (stance flags on a moving foot: the IMU factors contradict them) and
        solve again from the previous solution, up to ``reject_rounds`` times. Then
        the marginals of the final solution."""
        graph = setup["graph"]
        result, self.iterations_, self.final_error_ = solve_batch(graph, setup["values"], recording.name, self.max_iterations)
        sig = setup["stance_model"].zupt_sigma
        active = dict(setup["zupt_factor"])
        rejected: list[int] = []
        for _ in range(max(1, int(self.reject_rounds)) if self.zupt_reject > 0 else 0):
            z = {k: np.linalg.norm(result.atVector(V(k))) / sig[k] for k in active}
            drop = [k for k in active if z[k] > self.zupt_reject]
            drop = protect_stances(drop, active, z, kfs.stance_id, kfs.stances, self.reject_keep_ratio)
            if not drop:
                break
            if len(drop) == len(active):
                raise EstimationError(f"graph: every zero-velocity keyframe of {recording.name!r} contradicts the IMU")
            for k in drop:
                graph.remove(active.pop(k))
            rejected += drop
            result, its, self.final_error_ = solve_batch(graph, result, recording.name, self.max_iterations)
            self.iterations_ += its
        self.rejected_zupts_ = np.array(sorted(rejected), dtype=np.int64)
        marginals = batch_marginals(graph, result, recording.name) if self.compute_covariance else None
        return result, marginals

    def _output(self, recording, streams, t, stance, kfs: Keyframes, g, result, marginals, setup) -> Trajectory:
        K = kfs.n
        poses = gtsam.utilities.extractPose3(result)  # rows ordered by key: x0 … x(K-1)
        R_nb = poses[:, :9].reshape(K, 3, 3)
        p_b = poses[:, 9:].copy()
        v_b = gtsam.utilities.extractVectors(result, "v")
        bo = setup["bias_of"]
        biases = []
        for si in range(len(streams)):
            per_key = np.array([result.atConstantBias(B(si, b)).vector() for b in range(int(bo[-1]) + 1)])
            biases.append(per_key[bo])
        if np.any(~np.isfinite(p_b)) or np.max(np.abs(v_b)) > 50.0:
            raise EstimationError(
                f"graph: the solve for {recording.name!r} diverged (velocity {np.max(np.abs(v_b)):.1f} m/s); "
                "check the detector threshold and the sensor units"
            )
        prim = streams[0]
        Rb, vb, pb = per_sample_states(
            t, prim.gyro, prim.accel, kfs.index, R_nb, v_b, p_b, biases[0][:, 3:], biases[0][:, :3], setup["R_bs"][0], setup["levers"][0], g
        )
        origin = pb[0].copy()
        pb = pb - origin
        extras: dict[str, np.ndarray] = {}
        # report biases at the middle keyframe of each stance (and the first keyframe)
        sids = kfs.stance_id
        rep = [0]
        for sid in range(len(kfs.stances)):
            pos = np.flatnonzero(sids == sid)
            if len(pos):
                rep.append(int(pos[len(pos) // 2]))
        rep = np.unique(np.array(rep, dtype=np.int64))
        # biases drift slowly: at most MAX_BIAS_REPORTS evenly spread stances (their
        # marginals are the costly part of the output)
        rep_b = np.unique(rep[np.round(np.linspace(0, len(rep) - 1, min(len(rep), MAX_BIAS_REPORTS))).astype(int)])
        for si, s in enumerate(streams):
            extras[f"accel_bias/{s.name}"] = biases[si][rep_b, :3]
            extras[f"gyro_bias/{s.name}"] = biases[si][rep_b, 3:]
            extras[f"bias_t/{s.name}"] = prim.t[kfs.index[rep_b]]
        position_cov = None
        if marginals is not None:
            try:
                position_cov = self._marginals(streams, kfs, R_nb, rep, rep_b, marginals, setup, extras, len(t))
            except RuntimeError as exc:
                raise EstimationError(
                    f"graph: covariance of {recording.name!r} is indeterminate ({type(exc).__name__}); "
                    "some state is poorly constrained (set compute_covariance=False to skip the marginals)"
                ) from None
        return Trajectory(
            t=prim.t,
            position=pb,
            velocity=vb,
            attitude=matrix_to_quat(Rb),
            stance=stance,
            position_cov=position_cov,
            estimator=self.name,
            settings=self.get_params(),
            extras=extras,
        )

    def _marginals(self, streams, kfs, R_nb, rep, rep_b, marginals, setup, extras, n):
        """Marginal position covariance (NED) at the report keyframes, interpolated to
        every sample, and the bias sigmas; fills ``extras``."""
        covs = []
        for k in rep:
            C = marginals.marginalCovariance(X(int(k)))[3:, 3:]
            covs.append(R_nb[k] @ C @ R_nb[k].T)
        idx = kfs.index[rep]
        position_cov = interpolate_covariances(n, idx, np.array(covs))
        extras["stance_cov_index"] = idx.astype(float)
        bo = setup["bias_of"]
        for si, s in enumerate(streams):
            cache: dict[int, np.ndarray] = {}
            for k in rep_b:
                b = int(bo[k])
                if b not in cache:
                    cache[b] = np.sqrt(np.diag(marginals.marginalCovariance(B(si, b))))
            sig = np.array([cache[int(bo[k])] for k in rep_b])
            extras[f"accel_bias_sigma/{s.name}"] = sig[:, :3]
            extras[f"gyro_bias_sigma/{s.name}"] = sig[:, 3:]
        return position_cov

