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

import gtsam
import numpy as np

from footnav.arrays.resample import on_primary_time_base
from footnav.data.model import Recording, Trajectory
from footnav.detectors.stance_pipeline import DEFAULT_SHOE_THRESHOLD, StancePipeline, as_stance_pipeline
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator
from footnav.estimators.graph import array, builder
from footnav.estimators.graph.keyframes import select_keyframes
from footnav.estimators.graph.output import trajectory_from
from footnav.estimators.graph.problem import GraphProblem, build_problem, imu_noise, resolve_sensor_model
from footnav.data.constraints import Constraints
from footnav.estimators.graph.builder import X
from footnav.estimators.graph.constraints import Snapped, reject_outliers, snap, snap_note
from footnav.estimators.graph.solve import solve_with_rejection
from footnav.estimators.graph.unit_noise import ARRAY_NOISE_MODELS, BIAS_INITS, calibrate_units
from footnav.estimators.stance_selection import HeldOutStanceSelection, as_stance_selection
from footnav.sensors import SENSOR_MODELS

#: settings that take one of a few names
@dataclass
class _Prepared:
    streams: list
    t: np.ndarray  # s from the first sample
    stance: np.ndarray
    kfs: object
    g: float
    noise: object
    snapped: object
    t_abs: np.ndarray  # the recording's own stamps
    masks: list  # per stream, (N, 3) gyro samples beyond the trust limit, or None
    calibration: object = None  # an array's relative calibration, applied to streams


def _progress(total: int, desc: str, enabled: bool):
    """A tqdm bar on stderr (shown on a terminal, for runs of several windows)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="window", disable=None if (enabled and total > 1) else True,
                leave=False, mininterval=1.0)


_CHOICES = {"window": ("auto", "off", "laps", "fixed"), "backend": builder.BACKENDS, "accel_rotation": ("start", "midpoint"), "bias_chain": ("keyframe", "stance"),
            "bias_init": BIAS_INITS, "mode": ("batch", "incremental"), "array_noise": ARRAY_NOISE_MODELS,
            "array_mode": ("fused", "units")}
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
    per_unit_noise: scale each array member's densities by its own error
        (:mod:`~footnav.estimators.graph.unit_noise`).
    array_mode: ``"fused"`` (default): the members, calibrated onto the array mean,
        are fused into one virtual IMU (weights ``1/σ_i²``) smoothed with the single-unit
        model; ``"units"``: one IMU and bias chain per member. On real motion the members
        share the model error (impacts, clipping), which independent per-member factors
        over-count (:mod:`~footnav.estimators.graph.array`, docs/results/semireal-arrays.md).
    array_calibration: (``"units"``) correct each member's scale factor and misalignment
        onto the array's weighted mean, from the array's own redundancy over the walk
        (:func:`~footnav.estimators.graph.unit_noise.calibrate_units`).
    array_noise: ``"stance"`` (default: stance-noise ratios, accelerometer densities ×
        the effective number of units) or ``"correlated"`` (shared model error plus each
        member's own, :func:`~footnav.estimators.graph.unit_noise.correlated_scales`; on
        the semi-real benchmark it made 4 units worse than 3 on several cases).
    bias_init: ``"stance"`` (each unit's turn-on bias from its still stance samples) or ``"none"``.
    mode: ``"batch"`` or ``"incremental"`` (ISAM2, keyframe by keyframe; no rejection).
    compute_covariance: marginal position covariance at each stance, bias sigmas.
    max_iterations: Levenberg-Marquardt iteration limit.
    constraint_huber: Huber k (in σ) on the constraint factors; 0 (default): Gaussian
        factors after the outlier test below.
    constraint_reject: test the constraints for outliers with a Cauchy-robust solve and
        solve again without those the walk misses by far more than dead reckoning
        drifts (:func:`~footnav.estimators.graph.constraints.reject_outliers`; each
        rejection is named in :meth:`notes`).
    constrained_bias_prior_scale: ``bias_prior_scale`` used when constraints are given
        (None: unchanged). Anchors and revisits observe the gyro bias that a free
        walk cannot, so its turn-on prior is loosened to the sensor's own σ (chosen with
        ``benchmarks/bench_constraints.py``; docs/results/constraints.md says on which walks).

    window: ``"auto"`` (default): smooth lap by lap when lap times are given, else in
        windows of ``window_s`` when the walk is longer than ``window_above_s``
        (:mod:`~footnav.estimators.graph.windows`; a single batch's iterations and
        stack depth grow with the walk, see ``benchmarks/bench_long_walks.py``);
        ``"off"``: one batch; ``"laps"``, ``"fixed"``: always windows.
    window_s, window_overlap_s, window_above_s: window length, the overlap each
        window re-solves before its cut, and the auto-switch length, s.
    progress: a progress bar over the windows on a terminal.

    Constraints (:mod:`footnav.data.constraints`) are passed to :meth:`estimate`; with
    anchors the output is in their map frame (not from the origin), see
    :mod:`~footnav.estimators.graph.constraints`.

    Results (after :meth:`estimate`): ``timing_`` (s per stage), ``keyframes_``,
    ``problem_`` (:class:`~footnav.estimators.graph.problem.GraphProblem`),
    ``stance_pipeline_`` (the pipeline as run), ``iterations_``, ``final_error_``
    (½ Σ whitened residual²), ``rejected_zupts_`` (keyframe positions whose ZUPT was
    dropped), ``heading_factors_``, ``gyro_limit_`` (rad/s or None) and
    ``loosened_intervals_``; with constraints ``constraints_`` (what was used,
    :meth:`~footnav.data.constraints.Constraints.describe`) and
    ``rejected_constraints_`` (label, miss m, limit m); in windows ``windows_``
    (:class:`~footnav.estimators.graph.windows.WindowReport`); ``converged_``.
    """

    name: ClassVar[str] = "graph"
    supports_arrays: ClassVar[bool] = True
    kind: ClassVar[str] = "smoother"
    supports_constraints: ClassVar[bool] = True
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
    array_mode: str = "fused"
    array_calibration: bool = True
    array_noise: str = "stance"
    bias_init: str = "stance"
    mode: str = "batch"
    compute_covariance: bool = True
    max_iterations: int = 50
    constraint_huber: float = 0.0
    constraint_reject: bool = True
    constrained_bias_prior_scale: float | None = 1.0
    window: str = "auto"
    window_s: float = 300.0
    window_overlap_s: float = 30.0
    window_above_s: float = 900.0
    progress: bool = True

    def __post_init__(self) -> None:
        self.stance = as_stance_pipeline(self.stance, self.name)
        self.stance_selection = as_stance_selection(self.stance_selection, self.name)
        for key, allowed in _CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"graph: {key} must be one of {allowed}, got {getattr(self, key)!r}")
        if self.sensor != "auto" and self.sensor not in SENSOR_MODELS:
            raise ConfigError(f"graph: unknown sensor model {self.sensor!r}; known: auto, {', '.join(SENSOR_MODELS)}")
        for name in ("window_s", "window_above_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"graph: {name} must be > 0 s, got {getattr(self, name)!r}")
        if not self.window_overlap_s >= 0:
            raise ConfigError(f"graph: window_overlap_s must be >= 0 s, got {self.window_overlap_s!r}")
        for key in _POSITIVE:
            if not getattr(self, key) > 0:
                raise ConfigError(f"graph: {key} must be > 0, got {getattr(self, key)!r}")

    def build(self, recording: Recording, constraints: Constraints | None = None) -> GraphProblem:
        """The walk's :class:`~footnav.estimators.graph.problem.GraphProblem`: the
        stance pipeline, the array on one time base, keyframes, then the factors
        (with ``constraints`` tied to stance keyframes)."""
        p = self._prepare(recording, constraints)
        problem = build_problem(self, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, self.timing_, p.masks,
                                self.stance.trust_scale, snapped=p.snapped, calibration=p.calibration)
        self.problem_ = problem
        self.loosened_intervals_, self.heading_factors_ = problem.loosened_intervals, problem.heading_factors
        return problem

    def _prepare(self, recording: Recording, constraints: Constraints | None) -> "_Prepared":
        """Everything before the factors: stance pipeline, time base, keyframes,
        gravity, noise, the constraints snapped to stance keyframes."""
        self.timing_ = timing = {}
        t0 = time.perf_counter()
        recording, self.ignored_streams_ = array.colocated(self.stance.desaturate(recording))
        streams = on_primary_time_base(recording)
        self.array_fusion_ = None
        if self.array_mode == "fused" and len(streams) > 1:
            streams, recording, self.array_fusion_ = array.fuse_array(streams, recording)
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
        masks, calibration = [pipe.trust_mask_], None
        if self.array_fusion_ is not None:
            masks = [array.fused_trust_mask(self.array_fusion_, pipe.trust_mask, pipe.trust_mask_)]
        elif len(streams) > 1:  # units: calibrated once over the walk, flagged jointly
            if self.array_calibration:
                streams, calibration = calibrate_units(streams)
            masks = array.units_trust_masks(streams, pipe.trust_mask)
        noise = imu_noise(self, resolve_sensor_model(self.sensor, recording))
        snapped = None
        if constraints is not None and not constraints.empty:
            snapped = snap(constraints, prim.t[kfs.index], kfs.in_stance, repr(recording.name))
            self.snapped_ = snapped
            if self.constrained_bias_prior_scale is not None:
                f = self.constrained_bias_prior_scale / self.bias_prior_scale
                noise = dataclasses.replace(noise, gyro_bias_sigma=noise.gyro_bias_sigma * f,
                                            accel_bias_sigma=noise.accel_bias_sigma * f)
        self.stance_pipeline_, self.gyro_limit_, self.keyframes_ = pipe, pipe.trust_limit_, kfs
        return _Prepared(streams, t, stance, kfs, g, noise, snapped, prim.t, masks, calibration)

    def estimate(self, recording: Recording, constraints: Constraints | None = None) -> Trajectory:
        """Smooth ``recording``; ``constraints``: what is known after the walk
        (:class:`~footnav.data.constraints.Constraints`, None: nothing)."""
        if constraints is not None and not isinstance(constraints, Constraints):
            raise ConfigError(f"graph: constraints must be a footnav.data.constraints.Constraints, got {type(constraints).__name__}")
        if self.stance_selection is not None:
            if constraints is not None and not constraints.empty:
                raise ConfigError("graph: stance_selection does not take constraints yet; run without one of them")
            return self._estimate_selected(recording)
        self.snapped_ = None
        self.constraints_ = None if constraints is None or constraints.empty else constraints.describe()
        self.rejected_constraints_ = []
        self.windows_ = None
        self.map_fit_ = None
        p = self._prepare(recording, constraints)
        cuts, reason = self._window_cuts(p, constraints)
        if cuts is not None:
            return self._estimate_windowed(recording, p, cuts, reason)
        problem = build_problem(self, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, self.timing_, p.masks,
                                self.stance.trust_scale, snapped=p.snapped, calibration=p.calibration)
        self.loosened_intervals_ = problem.loosened_intervals
        self.heading_factors_ = problem.heading_factors
        self.problem_ = problem
        self.map_fit_ = problem.constraints.fit if problem.constraints is not None else None
        t1 = time.perf_counter()

        def rebuild(snapped):
            return build_problem(self, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, {}, p.masks,
                                 self.stance.trust_scale, snapped=snapped, calibration=p.calibration)

        result, marginals, problem = self._solve(problem, recording.name, rebuild=rebuild)
        self.problem_ = problem
        self.timing_["solve"] = time.perf_counter() - t1
        t2 = time.perf_counter()
        traj = trajectory_from(problem, result, marginals, recording.name, self.name, self.get_params())
        if self.array_fusion_ is not None:
            traj = array.unit_extras(traj, self.array_fusion_)
        self.timing_["output"] = time.perf_counter() - t2
        return traj

    def _solve(self, problem: GraphProblem, name: str, compute_covariance: bool | None = None, rebuild=None):
        """(result, marginals, problem) of one problem; sets ``iterations_``,
        ``final_error_``, ``rejected_zupts_``, ``rejected_constraints_``, ``converged_``.
        When constraints are rejected, ``rebuild(snapped)`` makes the problem again
        without them (initial path and map fit included) and that is solved: a warm
        start from a solution bent by a wrong constraint can stay bent."""
        cov = self.compute_covariance if compute_covariance is None else compute_covariance
        self.converged_ = True
        self.rejected_constraints_ = []
        if self.mode == "incremental":
            from footnav.estimators.graph.incremental import solve_incremental

            result = solve_incremental(problem.graph, problem.values, problem.keyframes.n, len(problem.streams))
            self.iterations_, self.final_error_ = 0, float(problem.graph.error(result))
            self.rejected_zupts_ = np.zeros(0, dtype=np.int64)
            return result, None, problem
        sol = solve_with_rejection(problem, name, self.max_iterations, self.stance.rejection, cov)
        result, marginals = sol.result, sol.marginals
        self.iterations_, self.final_error_, self.rejected_zupts_ = sol.iterations, sol.final_error, sol.rejected
        self.converged_ = sol.converged
        if problem.constraints is not None and self.constraint_reject and not self.constraint_huber:
            its, self.rejected_constraints_ = reject_outliers(problem, result, name, self.max_iterations,
                                                              problem.constraints.R_init)
            self.iterations_ += its
            if self.rejected_constraints_:
                gone = {r[0] for r in self.rejected_constraints_}
                sn = problem.constraints.snapped
                kept = Snapped(anchors=[a for a in sn.anchors if a[3] not in gone],
                               revisits=[r for r in sn.revisits if r[3] not in gone])
                problem = rebuild(kept if kept.n else None)
                sol = solve_with_rejection(problem, name, self.max_iterations, self.stance.rejection, cov)
                result, marginals = sol.result, sol.marginals
                self.iterations_ += sol.iterations
                self.final_error_, self.rejected_zupts_ = sol.final_error, sol.rejected
                self.converged_ = self.converged_ and sol.converged
        return result, marginals, problem

    # ---------------------------------------------------------------- windows
    def _window_cuts(self, p: "_Prepared", constraints: Constraints | None):
        """(cut times in the recording's seconds, reason) or (None, "") for one batch."""
        if self.window == "off" or self.mode == "incremental":
            return None, ""
        laps = constraints.laps if constraints is not None else None
        duration = float(p.t[-1])
        if laps is not None and len(laps.times) >= 2 and self.window in ("auto", "laps"):
            return list(laps.times), f"{len(laps.times)} lap times given: smoothed lap by lap"
        if self.window == "laps":
            raise ConfigError("graph: window='laps' needs lap times (--laps)")
        if self.window == "fixed" or duration > self.window_above_s:
            n = max(1, int(round(duration / self.window_s)))
            step = duration / n
            why = (f"the walk is {duration / 60:.0f} min, over window_above_s={self.window_above_s:g} s" if self.window == "auto"
                   else "window='fixed'")
            return [float(p.t_abs[0]) + step * i for i in range(1, n)], f"{why}: smoothed in {n} windows of {step:.0f} s"
        return None, ""

    def _estimate_windowed(self, recording: Recording, p: "_Prepared", cuts, reason: str) -> Trajectory:
        from footnav.estimators.graph import windows as wn

        kfs = p.kfs
        kf_t = p.t_abs[kfs.index]
        plan = wn.plan_windows(kf_t, kfs.in_stance, cuts, self.window_overlap_s)
        report = wn.WindowReport(windows=plan, reason=reason)
        solved = np.full((kfs.n, 3), np.nan)  # solved stance positions (an array: a dict of arrays slows the GC)
        pieces, border, map_frame = [], None, False
        timing = self.timing_
        loosened, headings, its_total, rej_z = 0, 0, 0, []
        t_start = time.perf_counter()
        bar = _progress(len(plan), f"graph {recording.name}", self.progress)
        for wi, w in enumerate(plan):
            t0 = time.perf_counter()
            sub, s0 = wn.sub_keyframes(kfs, w)
            e = s0 + int(sub.index[-1]) + 1
            streams = [s.slice(s0, e) for s in p.streams]
            t_sub = p.t[s0:e] - p.t[s0]
            wc = wn.window_constraints(p.snapped, w, solved)
            def rebuild(snapped, streams=streams, t_sub=t_sub, s0=s0, e=e, sub=sub, border=border):
                masks = [None if m is None else m[s0:e] for m in p.masks]
                return build_problem(self, streams, t_sub, p.stance[s0:e], sub, p.g, p.noise, {}, masks,
                                     self.stance.trust_scale, snapped=snapped, border=border,
                                     calibration=p.calibration)

            problem = rebuild(wc)
            map_frame = map_frame or problem.map_frame
            if wi == 0:
                self.map_fit_ = problem.constraints.fit if problem.constraints is not None else None
            loosened += problem.loosened_intervals
            headings += problem.heading_factors
            last = wi == len(plan) - 1
            result, marginals, problem = self._solve(problem, f"{recording.name} window {wi + 1}",
                                                     compute_covariance=self.compute_covariance or not last,
                                                     rebuild=rebuild)
            its_total += self.iterations_
            rej_z += [int(k) + w.a for k in self.rejected_zupts_]
            report.iterations.append(self.iterations_)
            report.converged.append(self.converged_)
            report.rejected += self.rejected_constraints_
            # solved stance positions, for revisits reaching back to this window
            st = np.flatnonzero(sub.in_stance)
            solved[st + w.a] = gtsam.utilities.extractPose3(result)[st, 9:]
            if not last:
                nxt = plan[wi + 1]
                kb = nxt.a - w.a
                border = wn.border_from(result, marginals, kb, int(problem.bias_of[kb]), len(streams), map_frame)
                nxt_sub, _ = wn.sub_keyframes(kfs, nxt)
                from footnav.estimators.graph.problem import bias_index

                border.bias_key = int(bias_index(nxt_sub, self.bias_chain)[0])
            traj_w = trajectory_from(problem, result, marginals if self.compute_covariance else None, recording.name,
                                     self.name, {}, relative=False)
            pieces.append((s0, int(kfs.index[w.keep]), traj_w))
            report.seconds.append(time.perf_counter() - t0)
            bar.update(1)
        bar.close()
        self.iterations_, self.rejected_zupts_ = its_total, np.array(sorted(set(rej_z)), dtype=np.int64)
        self.rejected_constraints_ = report.rejected
        self.converged_ = all(report.converged)
        self.loosened_intervals_, self.heading_factors_ = loosened, headings
        self.windows_ = report
        self.problem_ = None
        timing["solve"] = time.perf_counter() - t_start
        traj = wn.stitch(pieces, p.t_abs, p.stance, self.name, self.get_params(), map_frame)
        return traj if self.array_fusion_ is None else array.unit_extras(traj, self.array_fusion_)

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
        out = array.ignored_note(getattr(self, "ignored_streams_", []))
        out += getattr(getattr(self, "stance_pipeline_", None), "notes_", [])
        if getattr(self, "loosened_intervals_", 0):
            out.append(f"gyro trust limit: {self.loosened_intervals_} IMU factor(s) hold samples beyond "
                       f"{self.gyro_limit_:g} rad/s; their rotation about those axes was loosened "
                       f"(x{self.stance.trust_scale:g}; stance.trust_limit=null turns this off)")
        if self.stance_selection is not None and hasattr(self.stance_selection, "scores_"):
            out.append(self.stance_selection.describe())
        if getattr(self, "snapped_", None) is not None:
            out += snap_note(self.snapped_)
            fit = getattr(self, "map_fit_", None)
            if fit is not None and fit.in_map_frame:
                out.append("constraints: the output is in the anchors' map frame (yaw and translation solved)"
                           if fit.free_yaw else
                           "constraints: the output is translated into the anchors' map frame (one place: yaw kept)")
        rep = getattr(self, "windows_", None)
        if rep is not None:
            out.append(f"windows: {rep.reason} ({len(rep.windows)} windows, LM iterations "
                       f"{min(rep.iterations)}-{max(rep.iterations)}, {sum(rep.seconds):.1f} s); window='off' solves "
                       "the walk in one batch")
            bad = [i + 1 for i, c in enumerate(rep.converged) if not c]
            if bad:
                out.append(f"solver: window(s) {', '.join(map(str, bad))} stopped at max_iterations={self.max_iterations} "
                           "before converging")
        elif getattr(self, "converged_", True) is False:
            out.append(f"solver: Levenberg-Marquardt stopped at max_iterations={self.max_iterations} before converging")
        for label, miss, limit in getattr(self, "rejected_constraints_", []):
            out.append(f"constraints: rejected {label} as an outlier (the robust walk misses it by {miss:.2f} m, "
                       f"more than the {limit:.2f} m dead reckoning could drift); solved without it")
        return out


__all__ = ["DEFAULT_SHOE_THRESHOLD", "GraphSmoother"]
