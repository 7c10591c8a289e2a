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
well above a datasheet's sensor noise.

:class:`GraphSmoother` only prepares the inputs, builds a
:class:`~footnav.estimators.graph.problem.GraphProblem` and solves it
(:mod:`~footnav.estimators.graph.solve`, :mod:`~footnav.estimators.graph.output`).

Sample timing: the preintegration takes sample ``k`` over ``[t_k, t_k+1)`` (GTSAM's
convention), so the state at ``t_k`` holds samples ``0 … k-1``; the EKF integrates
sample ``k`` over ``(t_k-1, t_k]``: the smoother's output sits one sample behind
the EKF's. GTSAM's convention stays because the alternative did not score better
on jittered real stamps (docs/results/graph-smoother.md).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.arrays.resample import on_primary_time_base
from footnav.data.model import Recording, Trajectory
from footnav.detectors.base import ZeroVelocityDetector
from footnav.detectors.stance_pipeline import StanceRejection, fill_missed_stances
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator
from footnav.estimators.graph import builder
from footnav.estimators.graph.keyframes import select_keyframes
from footnav.estimators.graph.output import trajectory_from
from footnav.estimators.graph.problem import GraphProblem, build_problem, imu_noise, resolve_sensor_model
from footnav.estimators.graph.solve import solve_with_rejection
from footnav.estimators.graph.stance_selection import HeldOutStanceSelection, as_stance_selection
from footnav.rotations import quat_to_matrix
from footnav.estimators.graph.unit_noise import BIAS_INITS, ARRAY_NOISE_MODELS, DROP_RATIO, calibrate_units, fuse_units
from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.sensors import SENSOR_MODELS

#: walking SHOE threshold of the default detector (the adaptive SHOE's upper
#: bound): the smoother tolerates false stances through its ZUPT rejection better
#: than it tolerates missed stances at a run.
DEFAULT_SHOE_THRESHOLD = 1e8


#: a fused array's member takes part in the gyro-trust-limit decision when its gyro
#: weight is at least this fraction of the largest (a unit 5x noisier has 1/25)
LIMIT_MEMBER_WEIGHT = 0.2

#: settings that take one of a few names
_CHOICES = {"backend": builder.BACKENDS, "accel_rotation": ("start", "midpoint"), "bias_chain": ("keyframe", "stance"),
            "bias_init": BIAS_INITS, "mode": ("batch", "incremental"), "array_noise": ARRAY_NOISE_MODELS,
            "array_mode": ("fused", "units")}


def _default_detector() -> ZeroVelocityDetector:
    from footnav.detectors import make_detector

    return make_detector("shoe-adaptive", threshold=DEFAULT_SHOE_THRESHOLD)


@dataclass
class GraphSmoother(Estimator):
    """Batch factor-graph smoother over a whole walk (GTSAM, Levenberg-Marquardt).

    Settings
    --------
    detector: zero-velocity detector on the primary stream (default: adaptive SHOE,
        walking threshold 1e8 lowered for gentle motion, :mod:`~footnav.detectors.adaptive`).
    desaturation: restore clipped gyro peaks first (:class:`~footnav.preprocessing.GyroDesaturation`;
        ``true`` or a dict of its settings); None (default) off.
    sensor: sensor model in :data:`footnav.sensors.SENSOR_MODELS` for bias priors, random
        walks and the gyro trust limit; ``"auto"``: ``recording.metadata["sensor_model"]``,
        else ``"generic-mems"``.
    backend: ``"standard"`` (CombinedImuFactor) or ``"galilean"`` preintegration.
    accel_rotation: ``"start"`` (GTSAM's update) or ``"midpoint"`` (samples first turned
        by half their interval's rotation, :func:`~footnav.estimators.graph.builder.midpoint_accel`;
        not the default: it helps some real walks and harms others).
    gyro_trust_limit, gyro_limit_scale: rad/s and a density multiplier; each keyframe
        interval holding a sample beyond the limit on a sensor axis has that axis's gyro
        density × scale (:mod:`~footnav.estimators.graph.gyro_limit`); ``"auto"`` takes the
        sensor model's limit; None off.
    gap_fill: re-detect inside swings longer than this multiple of the median swing
        (:func:`~footnav.detectors.stance_pipeline.fill_missed_stances`); 0 off; skipped
        when the detector lowered its threshold for gentle motion (no run there).
    stance_selection: None (default) or held-out stance selection
        (:class:`~footnav.estimators.graph.stance_selection.HeldOutStanceSelection`, ``true``
        or a dict): about 50 extra smoothings, for refining a recorded walk offline.
    stance_dt, swing_dt: keyframe spacing in stance / swing, s.
    accel_noise, gyro_noise: model-error white-noise densities, m/s²/√Hz and rad/s/√Hz
        (never below the sensor model's own).
    integration_sigma: √ of the preintegration's integration covariance.
    bias_prior_scale, bias_rw_scale: multiply the sensor model's turn-on sigmas / random walks.
    zupt_sigma, zupt_lever, zupt_huber: stance velocity model, m/s, m and a Huber k
        (:mod:`~footnav.estimators.graph.stance`; ``zupt_huber`` 0 off).
    zupt_reject, reject_rounds, reject_keep_ratio: after a solve drop the ZUPTs whose solved
        speed exceeds ``zupt_reject`` σ and solve again (0 off), keeping a stance whose loss
        would join two swings into one longer than the ratio × the typical swing
        (:class:`~footnav.detectors.stance_pipeline.StanceRejection`).
    still_gyro, still_accel: rad/s and m/s², stationarity of the no-motion factor (mean
        gyro norm over ±½ ``stance_dt``); low, so that a stance still turning the foot does
        not pull the gyro bias onto the turn.
    still_sigma_rot, still_sigma_pos: no-motion factor sigmas, rad and m.
    initial_yaw: heading of the first pose, rad (unused with magnetic headings).
    use_magnetometer, mag_sigma, declination: Huber-robust true-north yaw factors (rad, east
        positive) at stances whose field passes the disturbance gate
        (:mod:`~footnav.estimators.graph.heading`); the gauge then leaves the first yaw free.
    gravity: m/s², None → median specific-force norm over stance samples.
    bias_chain: ``"stance"`` (one bias per gait cycle, a chain between cycles; several times
        faster to solve) or ``"keyframe"`` (CombinedImuFactor between keyframes).
    per_unit_noise: scale each array member's densities by its own error
        (:mod:`~footnav.estimators.graph.unit_noise`).
    array_mode: ``"fused"`` (default): the members, calibrated onto the array mean,
        are fused into one virtual IMU (weights ``1/σ_i²`` of their own errors over the
        walk) and smoothed with one bias chain, the single-unit model; ``"units"``: one
        IMU factor chain and bias chain per member. On real motion the members share
        the model error (impacts, clipping, the recorded sensor's own errors), which
        independent per-member factors over-count (docs/results/semireal-arrays.md).
    array_calibration: (``array_mode="units"``) correct each array member's scale factor and misalignment
        onto the array's weighted mean, estimated from the array's own redundancy
        over the walk (:func:`~footnav.estimators.graph.unit_noise.calibrate_units`).
    array_noise: ``"stance"`` (default: stance-noise ratios, accelerometer densities
        × the effective number of units) or ``"correlated"`` (members share the model
        error and add their own, measured over the walk: identical members reproduce
        one unit, :func:`~footnav.estimators.graph.unit_noise.correlated_scales`; on
        the semi-real benchmark its walk-error weights made 4 units worse than 3 on
        several cases, docs/results/semireal-arrays.md).
    bias_init: ``"stance"`` (each unit's turn-on bias from its still stance samples) or ``"none"``.
    mode: ``"batch"`` or ``"incremental"`` (ISAM2, keyframe by keyframe).
    compute_covariance: marginal position covariance at each stance, bias sigmas.
    max_iterations: Levenberg-Marquardt iteration limit.

    Results (after :meth:`estimate`): ``timing_`` (s per stage), ``keyframes_``,
    ``problem_`` (:class:`~footnav.estimators.graph.problem.GraphProblem`),
    ``iterations_``, ``final_error_`` (½ Σ whitened residual²), ``rejected_zupts_``
    (keyframe positions whose ZUPT was dropped), ``heading_factors_``, ``gyro_limit_``
    (rad/s or None) and ``loosened_intervals_``.
    """

    name: ClassVar[str] = "graph"
    supports_arrays: ClassVar[bool] = True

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
    array_mode: str = "fused"
    array_calibration: bool = True
    array_noise: str = "stance"
    bias_init: str = "stance"
    mode: str = "batch"
    compute_covariance: bool = True
    max_iterations: int = 50

    def __post_init__(self) -> None:
        self.desaturation = as_desaturation(self.desaturation, self.name)
        self.stance_selection = as_stance_selection(self.stance_selection, self.name)
        for key, allowed in _CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"graph: {key} must be one of {allowed}, got {getattr(self, key)!r}")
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
    def _gyro_limit(self, recording: Recording) -> float | None:
        if self.gyro_trust_limit == "auto":
            return resolve_sensor_model(self.sensor, recording).gyro_trust_limit
        return self.gyro_trust_limit

    def _rejection(self) -> StanceRejection | None:
        if not self.zupt_reject > 0:
            return None
        return StanceRejection(sigma=self.zupt_reject, rounds=max(1, int(self.reject_rounds)),
                               keep_ratio=self.reject_keep_ratio)

    def _stance(self, recording: Recording, prim) -> np.ndarray:
        """Detection and gap fill on the primary stream, then stance selection."""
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
        if self.stance_selection is not None and stance.any():
            t0 = time.perf_counter()
            stance = self.stance_selection.select(self, recording, det, stance)
            self.timing_["stance selection"] = time.perf_counter() - t0
        if not stance.any():
            raise EstimationError(
                f"graph: no stance detected in {recording.name!r} (detector {det.name!r}, threshold "
                f"{getattr(det, 'threshold', '?')}); the smoother needs zero-velocity periods"
            )
        return stance

    # ---------------------------------------------------------------- estimate
    def build(self, recording: Recording) -> GraphProblem:
        """The walk's :class:`~footnav.estimators.graph.problem.GraphProblem`:
        desaturation, time base, stance flags, keyframes, then the factors."""
        self.timing_ = timing = {}
        t0 = time.perf_counter()
        recording = desaturate_recording(recording, self.desaturation)
        recording = self._colocated(recording)
        streams = on_primary_time_base(recording)
        self.array_fusion_ = None
        if self.array_mode == "fused" and len(streams) > 1:
            streams, recording = self._fuse_array(streams, recording)
        prim = streams[0]
        if prim.n_samples < 10:
            raise DataError(f"stream {prim.name!r} has only {prim.n_samples} samples", path=recording.source.path or None)
        stance = self._stance(recording, prim)
        timing["detection"] = time.perf_counter() - t0 - timing.get("stance selection", 0.0)
        if self.accel_rotation == "midpoint":
            streams = [dataclasses.replace(s, accel=builder.midpoint_accel(s.t, s.gyro, s.accel)) for s in streams]
            prim = streams[0]
        t = prim.t - prim.t[0]
        g = self.gravity if self.gravity else float(np.median(np.linalg.norm(prim.accel[stance], axis=1)))
        kfs = select_keyframes(t, stance, self.stance_dt, self.swing_dt)
        if not kfs.in_stance.any():
            raise EstimationError(f"graph: every detected stance in {recording.name!r} is shorter than 3 samples")
        self.gyro_limit_ = self._gyro_limit(recording)
        members = None
        if self.array_fusion_ is not None:
            # members that count in the fusion decide where it clipped (a unit weighted
            # down for its noise, with its own large scale error, would loosen others' swings)
            raw = self.array_fusion_["raw"]
            if self.array_fusion_["weights"] is not None:
                wg = self.array_fusion_["weights"][:, 0]
                raw = [s for s, w in zip(raw, wg) if w >= LIMIT_MEMBER_WEIGHT * wg.max()]
            members = ([s.gyro for s in raw], [quat_to_matrix(s.mounting) for s in raw])
        problem = build_problem(self, streams, t, stance, kfs, g, imu_noise(self, resolve_sensor_model(self.sensor, recording)), timing, self.gyro_limit_,
                                self.gyro_limit_scale, limit_members=members)
        self.loosened_intervals_ = problem.loosened_intervals
        self.heading_factors_ = problem.heading_factors
        self.keyframes_ = kfs
        self.problem_ = problem
        return problem

    def _colocated(self, recording: Recording) -> Recording:
        """Only the streams on the primary's body part form the array (two feet are
        not co-located units); the others are left out, with a note."""
        prim = recording.primary
        keep = [s for s in recording.streams if s.placement == prim.placement]
        self.ignored_streams_ = [s.name for s in recording.streams if s.placement != prim.placement]
        return recording if len(keep) == len(recording.streams) else recording.with_streams(keep)

    def _fuse_array(self, streams, recording):
        """``array_mode="fused"``: the members calibrated onto the array mean and
        fused into one virtual IMU (:func:`~footnav.estimators.graph.unit_noise.fuse_units`)."""
        members, cal = calibrate_units(streams)
        if cal is None:
            return streams[:1], recording.with_streams(streams[:1])
        virtual, weights, sigma = fuse_units(members, cal)
        # a member far noisier than its peers (either sensor) is left out, as in the
        # per-unit model (DROP_RATIO): at 1/k² weight it would still bring its own
        # large scale factor and clipping into the calibration and the fused peaks
        ratio = np.max(sigma / np.sort(sigma, axis=0)[(len(streams) - 1) // 2], axis=1)
        keep = ratio <= DROP_RATIO
        all_sigma = sigma
        if not keep.all() and keep.sum() >= 2:
            kept = [s for s, k in zip(streams, keep) if k]
            members, cal = calibrate_units(kept)
            virtual, weights, sigma = fuse_units(members, cal)
        elif not keep.all():
            members, cal, weights, sigma = None, None, None, None
            virtual = dataclasses.replace(streams[int(np.argmax(keep))], name="fused")
        self.array_fusion_ = {"members": members, "calibration": cal, "weights": weights, "sigma": sigma,
                              "raw": [s for s, k in zip(streams, keep) if k], "all": list(streams), "kept": keep,
                              "all_sigma": all_sigma}
        return [virtual], dataclasses.replace(recording.with_streams([virtual]), truth=recording.truth)

    def _unit_extras(self, traj: Trajectory) -> Trajectory:
        """Per-member extras of a fused array: weight, noise scale, calibration and
        bias (the virtual IMU's bias minus the member's relative offset, with the
        virtual IMU's bias sigma, axes carried into the member's frame)."""
        info = self.array_fusion_
        members, cal, w = info["members"], info["calibration"], info["weights"]
        ex = dict(traj.extras)
        asig = info["all_sigma"]
        aref = np.sort(asig, axis=0)[(len(asig) - 1) // 2]
        for s, k, sg in zip(info["all"], info["kept"], asig):
            if not k:  # left out: no weight, its noise scale against all members
                ex[f"unit_weight/{s.name}"] = np.zeros(1)
                ex[f"noise_scale/{s.name}"] = np.array([sg[1] / aref[1], sg[0] / aref[0]])
        if members is None:
            return dataclasses.replace(traj, extras=ex)
        R0 = quat_to_matrix(members[0].mounting)
        sigma = info["sigma"]
        ref = np.sort(sigma, axis=0)[(len(members) - 1) // 2]
        for i, s in enumerate(members):
            Ri = quat_to_matrix(s.mounting)
            ex[f"unit_weight/{s.name}"] = np.array([0.5 * (w[i, 0] + w[i, 1])])
            ex[f"noise_scale/{s.name}"] = np.array([sigma[i, 1] / ref[1], sigma[i, 0] / ref[0]])
            ex[f"accel_calibration/{s.name}"] = cal.accel[i]
            ex[f"gyro_calibration/{s.name}"] = cal.gyro[i]
            for kind, off in (("accel", cal.accel_offset), ("gyro", cal.gyro_offset)):
                fb = traj.extras.get(f"{kind}_bias/fused")
                if fb is not None:
                    ex[f"{kind}_bias/{s.name}"] = (fb @ R0.T - off[i]) @ Ri  # body, then the member's frame
                    ex[f"bias_t/{s.name}"] = traj.extras["bias_t/fused"]
                sig = traj.extras.get(f"{kind}_bias_sigma/fused")
                if sig is not None:  # the array bias's; the relative offset is far better known
                    ex[f"{kind}_bias_sigma/{s.name}"] = np.abs(sig @ R0.T @ Ri)
        return dataclasses.replace(traj, extras=ex)

    def estimate(self, recording: Recording) -> Trajectory:
        problem = self.build(recording)
        t1 = time.perf_counter()
        if self.mode == "incremental":
            from footnav.estimators.graph.incremental import solve_incremental

            result = solve_incremental(problem.graph, problem.values, problem.keyframes.n, len(problem.streams))
            marginals, self.iterations_ = None, 0
            self.final_error_ = float(problem.graph.error(result))
            self.rejected_zupts_ = np.zeros(0, dtype=np.int64)
        else:
            sol = solve_with_rejection(problem, recording.name, self.max_iterations, self._rejection(),
                                       self.compute_covariance)
            result, marginals = sol.result, sol.marginals
            self.iterations_, self.final_error_, self.rejected_zupts_ = sol.iterations, sol.final_error, sol.rejected
        self.timing_["solve"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        traj = trajectory_from(problem, result, marginals, recording.name, self.name, self.get_params())
        if self.array_fusion_ is not None:
            traj = self._unit_extras(traj)
        self.timing_["output"] = time.perf_counter() - t2
        return traj

    def notes(self) -> list[str]:
        out = []
        if getattr(self, "ignored_streams_", None):
            out.append(f"streams {', '.join(self.ignored_streams_)} are on another body part than the primary "
                       "(not co-located units of one array): left out")
        if getattr(self, "loosened_intervals_", 0):
            out.append(f"gyro trust limit: {self.loosened_intervals_} IMU factor(s) hold samples beyond "
                       f"{self.gyro_limit_:g} rad/s; their rotation about those axes was loosened "
                       f"(x{self.gyro_limit_scale:g}; gyro_trust_limit=null turns this off)")
        if self.stance_selection is not None and hasattr(self.stance_selection, "scores_"):
            out.append(self.stance_selection.describe())
        return out
