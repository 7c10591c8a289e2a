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
from footnav.detectors.stance_pipeline import DEFAULT_SHOE_THRESHOLD, StancePipeline, as_stance_pipeline
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator
from footnav.estimators.graph import builder
from footnav.estimators.graph.keyframes import select_keyframes
from footnav.estimators.graph.output import trajectory_from
from footnav.estimators.graph.problem import GraphProblem, build_problem, imu_noise, resolve_sensor_model
from footnav.estimators.graph.solve import solve_with_rejection
from footnav.estimators.graph.unit_noise import BIAS_INITS
from footnav.estimators.stance_selection import HeldOutStanceSelection, as_stance_selection
from footnav.sensors import SENSOR_MODELS

#: settings that take one of a few names
_CHOICES = {"backend": builder.BACKENDS, "accel_rotation": ("start", "midpoint"), "bias_chain": ("keyframe", "stance"),
            "bias_init": BIAS_INITS, "mode": ("batch", "incremental")}
_POSITIVE = ("stance_dt", "swing_dt", "accel_noise", "gyro_noise", "integration_sigma", "zupt_sigma",
             "still_sigma_rot", "still_sigma_pos")


@dataclass
class GraphSmoother(Estimator):
    """Batch factor-graph smoother over a whole walk (GTSAM, Levenberg-Marquardt).

    Settings
    --------
    stance: the stance pipeline (:class:`~footnav.detectors.stance_pipeline.StancePipeline`:
        detector, desaturation, gap fill, merging, the gyro trust limit and scale that
        loosen the IMU factors over samples beyond it, and the rejection of ZUPTs the
        first solve contradicts); its defaults are the smoother's.
    stance_selection: None (default) or held-out stance selection run on this smoother
        (:class:`~footnav.estimators.stance_selection.HeldOutStanceSelection`, ``true``
        or a dict): about 50 extra smoothings, for refining a recorded walk offline.
    sensor: sensor model in :data:`footnav.sensors.SENSOR_MODELS` for bias priors, random
        walks and the trust limit; ``"auto"``: ``recording.metadata["sensor_model"]``,
        else ``"generic-mems"``.
    backend: ``"standard"`` (CombinedImuFactor) or ``"galilean"`` preintegration.
    accel_rotation: ``"start"`` (GTSAM's update) or ``"midpoint"`` (samples first turned
        by half their interval's rotation, :func:`~footnav.estimators.graph.builder.midpoint_accel`;
        not the default: it helps some real walks and harms others).
    stance_dt, swing_dt: keyframe spacing in stance / swing, s.
    accel_noise, gyro_noise: model-error white-noise densities, m/s²/√Hz and rad/s/√Hz
        (never below the sensor model's own).
    integration_sigma: √ of the preintegration's integration covariance.
    bias_prior_scale, bias_rw_scale: multiply the sensor model's turn-on sigmas / random walks.
    zupt_sigma, zupt_lever, zupt_huber: stance velocity model, m/s, m and a Huber k
        (:mod:`~footnav.estimators.graph.stance`; ``zupt_huber`` 0 off).
    still_gyro, still_accel: rad/s and m/s², stationarity of the no-motion factor (mean
        gyro norm over ±½ ``stance_dt``); low, so that a stance still turning the foot
        does not pull the gyro bias onto the turn.
    still_sigma_rot, still_sigma_pos: no-motion factor sigmas, rad and m.
    initial_yaw: heading of the first pose, rad (unused with magnetic headings).
    use_magnetometer, mag_sigma, declination: Huber-robust true-north yaw factors (rad,
        east positive) at stances whose field passes the disturbance gate
        (:mod:`~footnav.estimators.graph.heading`); the gauge then leaves the first yaw free.
    gravity: m/s², None → median specific-force norm over stance samples.
    bias_chain: ``"stance"`` (one bias per gait cycle, a chain between cycles; several
        times faster to solve) or ``"keyframe"`` (CombinedImuFactor between keyframes).
    per_unit_noise: scale each array member's densities by its stance noise
        (:mod:`~footnav.estimators.graph.unit_noise`).
    bias_init: ``"stance"`` (each unit's turn-on bias from its still stance samples) or ``"none"``.
    mode: ``"batch"`` or ``"incremental"`` (ISAM2, keyframe by keyframe; no rejection).
    compute_covariance: marginal position covariance at each stance, bias sigmas.
    max_iterations: Levenberg-Marquardt iteration limit.

    Results (after :meth:`estimate`): ``timing_`` (s per stage), ``keyframes_``,
    ``problem_`` (:class:`~footnav.estimators.graph.problem.GraphProblem`),
    ``stance_pipeline_`` (the pipeline as run), ``iterations_``, ``final_error_``
    (½ Σ whitened residual²), ``rejected_zupts_`` (keyframe positions whose ZUPT was
    dropped), ``heading_factors_``, ``gyro_limit_`` (rad/s or None) and
    ``loosened_intervals_``.
    """

    name: ClassVar[str] = "graph"
    supports_arrays: ClassVar[bool] = True
    kind: ClassVar[str] = "smoother"
    detector_setting: ClassVar[str] = "stance__detector"

    stance: StancePipeline = field(default_factory=StancePipeline)
    stance_selection: HeldOutStanceSelection | None = None
    sensor: str = "auto"
    backend: str = "galilean"
    accel_rotation: str = "start"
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
        self.stance = as_stance_pipeline(self.stance, self.name)
        self.stance_selection = as_stance_selection(self.stance_selection, self.name)
        for key, allowed in _CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"graph: {key} must be one of {allowed}, got {getattr(self, key)!r}")
        if self.sensor != "auto" and self.sensor not in SENSOR_MODELS:
            raise ConfigError(f"graph: unknown sensor model {self.sensor!r}; known: auto, {', '.join(SENSOR_MODELS)}")
        for key in _POSITIVE:
            if not getattr(self, key) > 0:
                raise ConfigError(f"graph: {key} must be > 0, got {getattr(self, key)!r}")

    def build(self, recording: Recording) -> GraphProblem:
        """The walk's :class:`~footnav.estimators.graph.problem.GraphProblem`: the
        stance pipeline, the array on one time base, keyframes, then the factors."""
        self.timing_ = timing = {}
        t0 = time.perf_counter()
        recording = self.stance.desaturate(recording)
        streams = on_primary_time_base(recording)
        prim = streams[0]
        if prim.n_samples < 10:
            raise DataError(f"stream {prim.name!r} has only {prim.n_samples} samples", path=recording.source.path or None)
        pipe = self.stance.prepare(recording, self.sensor).run(prim)
        stance = pipe.stance_
        if not stance.any():
            raise EstimationError(
                f"graph: no stance detected in {recording.name!r} (detector {pipe.detector.name!r}, threshold "
                f"{getattr(pipe.detector, 'threshold', '?')}); the smoother needs zero-velocity periods"
            )
        timing["detection"] = time.perf_counter() - t0
        if self.accel_rotation == "midpoint":
            streams = [dataclasses.replace(s, accel=builder.midpoint_accel(s.t, s.gyro, s.accel)) for s in streams]
            prim = streams[0]
        t = prim.t - prim.t[0]
        g = self.gravity if self.gravity else float(np.median(np.linalg.norm(prim.accel[stance], axis=1)))
        kfs = select_keyframes(t, stance, self.stance_dt, self.swing_dt)
        if not kfs.in_stance.any():
            raise EstimationError(f"graph: every detected stance in {recording.name!r} is shorter than 3 samples")
        masks = [pipe.trust_mask_] + [pipe.trust_mask(s.gyro) for s in streams[1:]]
        noise = imu_noise(self, resolve_sensor_model(self.sensor, recording))
        problem = build_problem(self, streams, t, stance, kfs, g, noise, timing, masks, self.stance.trust_scale)
        self.stance_pipeline_, self.gyro_limit_, self.keyframes_, self.problem_ = pipe, pipe.trust_limit_, kfs, problem
        self.loosened_intervals_, self.heading_factors_ = problem.loosened_intervals, problem.heading_factors
        return problem

    def estimate(self, recording: Recording) -> Trajectory:
        if self.stance_selection is not None:
            return self._estimate_selected(recording)
        problem = self.build(recording)
        t1 = time.perf_counter()
        if self.mode == "incremental":
            from footnav.estimators.graph.incremental import solve_incremental

            result = solve_incremental(problem.graph, problem.values, problem.keyframes.n, len(problem.streams))
            marginals, self.iterations_ = None, 0
            self.final_error_ = float(problem.graph.error(result))
            self.rejected_zupts_ = np.zeros(0, dtype=np.int64)
        else:
            sol = solve_with_rejection(problem, recording.name, self.max_iterations, self.stance.rejection,
                                       self.compute_covariance)
            result, marginals = sol.result, sol.marginals
            self.iterations_, self.final_error_, self.rejected_zupts_ = sol.iterations, sol.final_error, sol.rejected
        self.timing_["solve"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        traj = trajectory_from(problem, result, marginals, recording.name, self.name, self.get_params())
        self.timing_["output"] = time.perf_counter() - t2
        return traj

    def _estimate_selected(self, recording: Recording) -> Trajectory:
        """``stance_selection`` run around a copy of this smoother without it
        (the wrapper's own results stay on ``stance_selection``, the copy's are
        taken over)."""
        t0 = time.perf_counter()
        inner = dataclasses.replace(self, stance_selection=None)
        traj = self.stance_selection.estimate_with(inner, recording)
        fitted = self.stance_selection.estimator_
        for key, value in vars(fitted).items():
            if key.endswith("_") and not key.startswith("_"):
                setattr(self, key, value)
        self.timing_ = {"stance selection": time.perf_counter() - t0, **fitted.timing_}
        return dataclasses.replace(traj, settings=self.get_params())

    def notes(self) -> list[str]:
        out = list(getattr(getattr(self, "stance_pipeline_", None), "notes_", []))
        if getattr(self, "loosened_intervals_", 0):
            out.append(f"gyro trust limit: {self.loosened_intervals_} IMU factor(s) hold samples beyond "
                       f"{self.gyro_limit_:g} rad/s; their rotation about those axes was loosened "
                       f"(x{self.stance.trust_scale:g}; stance.trust_limit=null turns this off)")
        if self.stance_selection is not None and hasattr(self.stance_selection, "scores_"):
            out.append(self.stance_selection.describe())
        return out


__all__ = ["DEFAULT_SHOE_THRESHOLD", "GraphSmoother"]
