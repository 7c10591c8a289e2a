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

:class:`GraphSmoother` only prepares the inputs (:mod:`~footnav.estimators.graph.prepare`),
builds a :class:`~footnav.estimators.graph.problem.GraphProblem`, solves it
(:mod:`~footnav.estimators.graph.fitting`, :mod:`~footnav.estimators.graph.windows`)
and reads it out (:mod:`~footnav.estimators.graph.output`).

Sample timing: the preintegration takes sample ``k`` over ``[t_k, t_k+1)`` (GTSAM's
convention), the EKF over ``(t_k-1, t_k]``: the smoother's output sits one sample
behind the EKF's; kept because the alternative did not score better on jittered
real stamps (docs/results/graph-smoother.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.data.constraints import Constraints
from footnav.data.model import Recording, Trajectory
from footnav.detectors.stance_pipeline import DEFAULT_SHOE_THRESHOLD, StancePipeline, as_stance_pipeline
from footnav.errors import ConfigError
from footnav.estimators.base import Estimator
from footnav.estimators.graph import builder
from footnav.estimators.graph.deep_stack import call_with_deep_stack
from footnav.estimators.graph.fitting import estimate_batch
from footnav.estimators.graph.output import smoother_notes
from footnav.estimators.graph.prepare import prepare
from footnav.estimators.graph.problem import GraphProblem, build_problem
from footnav.estimators.graph.unit_noise import ARRAY_NOISE_MODELS, BIAS_INITS
from footnav.estimators.graph.windows import estimate_windowed, window_cuts
from footnav.estimators.stance_selection import HeldOutStanceSelection, as_stance_selection
from footnav.factors.magnetometer import MagneticGate, check_heading_settings
from footnav.sensors import SENSOR_MODELS, check_gravity

#: settings that take one of a few names
_CHOICES = {"window": ("auto", "off", "laps", "fixed"), "window_lookahead": ("laps", "all", "off"), "backend": builder.BACKENDS, "accel_rotation": ("start", "midpoint"), "bias_chain": ("keyframe", "stance"),
            "bias_init": BIAS_INITS, "mode": ("batch", "incremental"), "array_noise": ARRAY_NOISE_MODELS,
            "array_mode": ("fused", "units")}
_POSITIVE = ("stance_dt", "swing_dt", "accel_noise", "gyro_noise", "integration_sigma", "zupt_sigma",
             "still_sigma_rot", "still_sigma_pos", "bias_prior_scale", "bias_rw_scale", "mag_sigma", "max_iterations")
#: the sigmas of factors (m/s, m, rad): below this floor a factor's information
#: (1/σ²) leaves double precision's useful range and the marginals fail
_SIGMAS, MIN_SIGMA = ("integration_sigma", "zupt_sigma", "still_sigma_rot", "still_sigma_pos", "mag_sigma"), 1e-9
#: settings that are >= 0 (0: off; still_gyro=0 finds no still samples, the ablation's no-motion step off)
_NON_NEGATIVE = ("zupt_lever", "zupt_huber", "constraint_huber", "still_gyro", "still_accel", "gap_accel_sigma",
                 "gap_rate_sigma")
#: s: the shortest smoothing window (a few strides); its overlap stays under half of it
MIN_WINDOW_S = 10.0


@dataclass
class GraphSmoother(Estimator):
    """Batch factor-graph smoother over a whole walk (GTSAM, Levenberg-Marquardt).

    Settings
    --------
    stance: the stance pipeline (:class:`~footnav.detectors.stance_pipeline.StancePipeline`:
        detector, desaturation, gap fill, merging, the gyro trust limit and the scale
        loosening IMU factors over samples beyond it, the rejection of ZUPTs the first
        solve contradicts); its defaults are the smoother's.
    stance_selection: None (default) or held-out stance selection around this smoother
        (:class:`~footnav.estimators.stance_selection.HeldOutStanceSelection`, ``true`` or
        a dict): about 50 extra smoothings, for refining a recorded walk offline.
    sensor: sensor model in :data:`footnav.sensors.SENSOR_MODELS` (bias priors, random
        walks, trust limit); ``"auto"``: ``recording.metadata["sensor_model"]``, else
        ``"generic-mems"``.
    backend: ``"standard"`` (CombinedImuFactor) or ``"galilean"`` preintegration.
    accel_rotation: ``"start"`` (GTSAM's update) or ``"midpoint"`` (samples first turned
        by half their interval's rotation, :func:`~footnav.estimators.graph.builder.midpoint_accel`;
        not the default: it helps some real walks and harms others).
    stance_dt, swing_dt: keyframe spacing in stance / swing, s.
    accel_noise, gyro_noise: model-error white-noise densities, m/s²/√Hz and rad/s/√Hz
        (never below the sensor model's own).
    accel_noise_rate_hz: Hz or None (default: ``accel_noise`` at every rate); the
        rate at which ``accel_noise`` holds, scaled as ``(accel_noise_rate_hz /
        rate)^1.5`` at the stream's median rate (the discretisation error of a held
        point sample, :func:`~footnav.estimators.graph.problem.imu_noise`). Not the
        default: the shared datasets, at 200-400 Hz, do not decide it in the
        leave-one-dataset-out check (docs/results/graph-defaults-accel-noise-rate.md);
        it is meant for streams well below 200 Hz.
    integration_sigma: √ of the preintegration's integration covariance.
    bias_prior_scale, bias_rw_scale: multiply the sensor model's turn-on sigmas / random walks.
    zupt_sigma, zupt_lever, zupt_huber: stance velocity model, m/s, m and a Huber k
        (:mod:`~footnav.estimators.graph.stance`; ``zupt_huber`` 0 off).
    still_gyro, still_accel: rad/s and m/s², stationarity of the no-motion factor (mean
        gyro norm over ±½ ``stance_dt``); low, so that a stance still turning the foot
        does not pull the gyro bias onto the turn (kept by a leave-one-dataset-out
        check, docs/results/graph-defaults.md).
    still_sigma_rot, still_sigma_pos: no-motion factor sigmas, rad and m.
    initial_yaw: heading of the first pose, rad (unused with magnetic headings).
    use_magnetometer, mag_sigma, declination: Huber-robust true-north yaw factors (rad,
        east positive) at stances whose field passes the disturbance gate
        (:mod:`~footnav.estimators.graph.heading`); the gauge then leaves the first yaw free.
    mag_gate: that disturbance gate (:class:`~footnav.factors.magnetometer.MagneticGate`;
        ``mag_gate__reference=first`` holds the stances to the initial rest's field).
    mag_piece_s: s; one heading per piece of this length of each stance (on the
        stance keyframe nearest the piece's middle) instead of one per stance; None
        (default) one per stance. The EKF's ``mag_piece_s`` is the same setting.
    gravity: m/s², None → median specific-force norm over stance samples.
    gap_limit, gap_accel_sigma, gap_rate_sigma: s, m/s² and rad/s, the EKF's
        same-named settings and defaults, so both bridge a gap alike. A timestamp gap
        (:func:`~footnav.data.validation.timing.find_gaps`) longer than ``gap_limit``
        is an interval of its own between two keyframes, its sample replaced (the
        mean of its ends, or neutral where the motion is unknown,
        :mod:`footnav.preprocessing.gaps`); outside stance its IMU factor gets the
        variances ``(gap_accel_sigma Δt)²`` (velocity) and ``(gap_rate_sigma Δt)²``
        (tilt; not heading, which nothing observes after the gap), what a foot can
        do unseen. A gap over ``JOIN_GAP_S`` (1 s) lasts 1 s on the integration
        clock: its two ends are joined, not integrated across. None turns this off
        (every interval is integrated as it is).
    bias_chain: ``"stance"`` (one bias per gait cycle, a chain between cycles; several
        times faster to solve) or ``"keyframe"`` (CombinedImuFactor between keyframes).
    per_unit_noise: scale each array member's densities by its own error
        (:mod:`~footnav.estimators.graph.unit_noise`).
    array_mode: ``"fused"`` (default: the members, calibrated onto the array mean, fused
        into one virtual IMU with weights ``1/σ_i²``, smoothed as one unit) or ``"units"``
        (one IMU and bias chain per member); on real motion the members share the model
        error (impacts, clipping), which independent per-member factors over-count
        (:mod:`~footnav.estimators.graph.array`, docs/results/semireal-arrays.md).
    array_calibration: (``"units"``) correct each member's scale factor and misalignment
        onto the array's weighted mean, from its redundancy over the walk
        (:func:`~footnav.estimators.graph.unit_noise.calibrate_units`).
    array_noise: ``"stance"`` (default: stance-noise ratios, accelerometer densities × the
        effective number of units) or ``"correlated"`` (shared model error plus each
        member's own, :func:`~footnav.estimators.graph.unit_noise.correlated_scales`; on
        the semi-real benchmark it made 4 units worse than 3 on several cases).
    bias_init: ``"stance"`` (each unit's turn-on bias from its still stance samples) or ``"none"``.
    mode: ``"batch"`` or ``"incremental"`` (ISAM2, keyframe by keyframe; no rejection).
    compute_covariance: marginal position covariance at each stance, bias sigmas.
    max_iterations: Levenberg-Marquardt iteration limit.
    constraint_huber: Huber k (in σ) on the constraint factors; 0 (default): Gaussian
        factors after the outlier test below.
    constraint_reject: test the constraints for outliers with a Cauchy-robust solve, solve
        again without those the walk misses by far more than dead reckoning drifts
        (:func:`~footnav.estimators.graph.constraints.reject_outliers`; named in :meth:`notes`).
    constrained_bias_prior_scale: ``bias_prior_scale`` with constraints (None: unchanged);
        anchors and revisits observe the gyro bias a free walk cannot, so its turn-on prior
        is loosened to the sensor's own σ (``benchmarks/bench_constraints.py``;
        docs/results/constraints.md says on which walks).
    window: ``"auto"`` (default: lap by lap when lap times are given, else windows of
        ``window_s`` when the walk is longer than ``window_above_s``, since a single
        batch's iterations and stack depth grow with the walk, ``benchmarks/bench_long_walks.py``,
        :mod:`~footnav.estimators.graph.windows`); ``"off"``: one batch (over revisits
        or laps that ``"auto"`` would window, started from the windows' solution: from
        dead reckoning such a batch can stop in a poorer minimum, ``benchmarks/long_walks_seeds.py``);
        ``"laps"``, ``"fixed"``.
    window_s, window_overlap_s, window_above_s: window length, the overlap each
        window re-solves before its cut, and the auto-switch length, s.
    window_lookahead: ``"laps"`` (default): a lap window also solves the next lap, so
        the next lap closure reaches back into it (a forward pass alone gave each lap
        nothing of the laps after it; ``benchmarks/long_walks_seeds.py`` compares, and
        it doubles the cost); ``"all"``: fixed windows too (a free walk has no later
        constraint to carry back); ``"off"``.
    progress: a progress bar over the windows on a terminal.

    Constraints (:mod:`footnav.data.constraints`) are passed to :meth:`estimate`; with
    anchors the output is in their map frame (:mod:`~footnav.estimators.graph.constraints`).

    Results (after :meth:`estimate`): ``timing_`` (s per stage), ``keyframes_``, ``gaps_``
    (the bridged timestamp gaps), ``moving_gaps_`` (how many outside stance), ``problem_``
    (:class:`~footnav.estimators.graph.problem.GraphProblem`), ``stance_pipeline_`` (as run),
    ``iterations_``, ``final_error_`` (½ Σ whitened residual²), ``rejected_zupts_``
    (keyframe positions whose ZUPT was dropped), ``stances_rejected_`` (flagged
    stances that lost every ZUPT: the trajectory does not report them), ``heading_factors_``, ``gyro_limit_``
    (rad/s or None), ``loosened_intervals_``, ``converged_``; with constraints
    ``constraints_`` (:meth:`~footnav.data.constraints.Constraints.describe`) and
    ``rejected_constraints_`` (label, miss m, limit m); in windows ``windows_``
    (:class:`~footnav.estimators.graph.windows.WindowReport`); ``batch_start_``: the
    windows' report when ``window="off"`` started its batch from their solution.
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
    accel_noise_rate_hz: float | None = None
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
    mag_gate: MagneticGate = field(default_factory=MagneticGate)
    mag_piece_s: float | None = None
    gravity: float | None = None
    gap_limit: float | None = 0.05
    gap_accel_sigma: float = 10.0
    gap_rate_sigma: float = 2.0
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
    window_lookahead: str = "laps"
    progress: bool = True

    def __post_init__(self) -> None:
        self.stance = as_stance_pipeline(self.stance, self.name)
        check_heading_settings(self.name, self.mag_gate, self.mag_piece_s)
        self.stance_selection = as_stance_selection(self.stance_selection, self.name)
        for key, allowed in _CHOICES.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"graph: {key} must be one of {allowed}, got {getattr(self, key)!r}")
        if self.sensor != "auto" and self.sensor not in SENSOR_MODELS:
            raise ConfigError(f"graph: unknown sensor model {self.sensor!r}; known: auto, {', '.join(SENSOR_MODELS)}")
        if not self.window_above_s > 0:
            raise ConfigError(f"graph: window_above_s must be > 0 s, got {self.window_above_s!r}")
        if not self.window_s >= MIN_WINDOW_S:
            raise ConfigError(f"graph: window_s must be at least {MIN_WINDOW_S:g} s (a few strides), got {self.window_s!r}")
        if not 0 <= self.window_overlap_s < 0.5 * self.window_s:
            raise ConfigError(f"graph: window_overlap_s must be >= 0 s and under half of window_s "
                              f"({0.5 * self.window_s:g} s), got {self.window_overlap_s!r}")
        if self.gravity is not None:
            check_gravity("graph", self.gravity)
        for key in _POSITIVE:
            if not getattr(self, key) > 0:
                raise ConfigError(f"graph: {key} must be > 0, got {getattr(self, key)!r}")
        for key in _SIGMAS:
            if getattr(self, key) < MIN_SIGMA:
                raise ConfigError(f"graph: {key} must be at least {MIN_SIGMA:g}: a tighter sigma overflows its "
                                  f"factor's information, got {getattr(self, key)!r}")
        for key in _NON_NEGATIVE:
            if not getattr(self, key) >= 0:
                raise ConfigError(f"graph: {key} must be >= 0 (0: off), got {getattr(self, key)!r}")
        if self.accel_noise_rate_hz is not None and not self.accel_noise_rate_hz > 0:
            raise ConfigError(f"graph: accel_noise_rate_hz must be > 0 Hz or null, got {self.accel_noise_rate_hz!r}")
        if self.gap_limit is not None and not self.gap_limit > 0:
            raise ConfigError(f"graph: gap_limit must be a positive number of seconds or null, got {self.gap_limit!r}")
        scale = self.constrained_bias_prior_scale
        if scale is not None and not scale > 0:
            raise ConfigError(f"graph: constrained_bias_prior_scale must be > 0 or null, got {scale!r}")

    def build(self, recording: Recording, constraints: Constraints | None = None) -> GraphProblem:
        """The walk's :class:`~footnav.estimators.graph.problem.GraphProblem`: the
        stance pipeline, the array on one time base, keyframes, then the factors
        (with ``constraints`` tied to stance keyframes)."""
        p = prepare(self, recording, constraints)
        problem = build_problem(self, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, self.timing_, p.masks,
                                self.stance.trust_scale, snapped=p.snapped, calibration=p.calibration,
                                gap_codes=p.gap_codes)
        self.problem_ = problem
        self.loosened_intervals_, self.heading_factors_ = problem.loosened_intervals, problem.heading_factors
        return problem

    def estimate(self, recording: Recording, constraints: Constraints | None = None) -> Trajectory:
        """Smooth ``recording``; ``constraints``: what is known after the walk
        (:class:`~footnav.data.constraints.Constraints`, None: nothing)."""
        if constraints is not None and not isinstance(constraints, Constraints):
            raise ConfigError(f"graph: constraints must be a footnav.data.constraints.Constraints, got {type(constraints).__name__}")
        if self.stance_selection is not None:
            if constraints is not None and not constraints.empty:
                raise ConfigError("graph: stance_selection does not take constraints yet; run without one of them")
            return self.stance_selection.estimate_for(self, recording)
        self.snapped_, self.windows_, self.map_fit_, self.rejected_constraints_ = None, None, None, []
        self.batch_start_ = None
        self.constraints_ = None if constraints is None or constraints.empty else constraints.describe()
        p = prepare(self, recording, constraints)
        cuts, reason, lookahead = window_cuts(self, p, constraints)
        if cuts is not None:
            return estimate_windowed(self, recording, p, cuts, reason, lookahead)
        start = None
        if p.snapped is not None and p.snapped.revisits:
            # window="off" over revisits that "auto" would solve in windows: from dead
            # reckoning, one batch over many laps stops in a poorer minimum (a higher
            # cost) than the windows reach, so it starts from their solution
            cuts, reason, lookahead = window_cuts(self, p, constraints, window="auto")
            if cuts is not None:
                start = estimate_windowed(self, recording, p, cuts, reason, lookahead)
                self.batch_start_, self.windows_ = self.windows_, None
        return call_with_deep_stack(estimate_batch, self, recording, p, start=start)

    def notes(self) -> list[str]:
        return smoother_notes(self)


__all__ = ["DEFAULT_SHOE_THRESHOLD", "GraphSmoother"]
