"""The standard answer: an error-state ZUPT EKF (OpenShoe / pyshoe family) and its
full-walk RTS smoother.

Math (NED, flat Earth; details of the mechanisation in
:mod:`footnav.estimators.strapdown`):

* nominal state ``p, v, q, b_a, b_g``; error state (15) ``x = (δp, δv, δθ, δb_a,
  δb_g)`` with ``R_true = (I + [δθ×]) R̂`` (navigation-frame attitude error) and
  ``b_true = b̂ + δb``;
* timing: every step uses its own interval ``Δt_k = t_k - t_{k-1}`` (no nominal
  rate); the mechanisation treats samples as instantaneous readings at their
  stamps (quadratic through three samples by default, third order), or, for a
  stream of interval means (``ImuStream.sampling == "interval"``), holds each
  over its own interval with coning and sculling terms (see
  :mod:`footnav.estimators.strapdown`); an interval longer than ``gap_limit`` is a
  gap, integrated with the mean of its ends or, where the motion in it is unknown,
  with attitude and velocity kept (:mod:`footnav.preprocessing.gaps`, the graph's
  rules), and outside stance with velocity / attitude variance added;
* prediction ``x_k = Φ_k x_{k-1} + w``, ``Φ = I + Δt A`` with ``A_{p,v} = I``,
  ``A_{v,θ} = -[f_n×]``, ``A_{v,b_a} = -R̂``, ``A_{θ,b_g} = -R̂``;
  ``Q = Δt·diag(n_a² I, n_ω² I, r_a² I, r_ω² I)`` (white-noise densities ``n`` in
  m/s²/√Hz and rad/s/√Hz, bias random walks ``r`` in m/s²/√s and rad/s/√s);
  over samples beyond the gyro trust limit the gyro term on that body axis is
  multiplied by ``gyro_limit_scale²`` (``Q_θ = n_ω² Δt R̂ diag(s) R̂ᵀ``);
* zero-velocity update in stance: ``y = 0 - v̂ = δv + ν``, ``R = σ_zupt² I``,
  gated: not applied when ``vᵀ (P_vv + σ_zupt² I)⁻¹ v > zupt_gate`` (chi-square,
  3 dof), within a per-stance budget;
* optional zero-angular-rate update in stance (``zaru``): ``y = ω_meas - b̂_g =
  δb_g + ν``, on every ZUPT sample or (``zaru_samples="still"``) only where the
  foot is still by the graph smoother's no-motion test (mean ``|ω|`` over ±25 ms
  below ``still_gyro``, specific-force norm within ``still_accel`` of its stance
  median), each still run weighing what the smoother's one no-motion factor over
  it says (the attitude unchanged to ``still_sigma_rot``): the filter's
  counterpart of that factor;
* optional magnetometer heading update in stance (``mag_heading``): the horizontal
  direction of the field in NED must stay what it was during the initial rest;
  samples whose field norm or dip angle departs from the initial rest's by more
  than ``mag_norm_tolerance`` / ``mag_dip_tolerance`` are rejected as disturbed;
* updates in Joseph form; the correction is injected (``q ← exp(δθ) ⊗ q``) and the
  error reset to zero;
* initial attitude: roll and pitch from the mean specific force of the first
  ``init_samples`` samples, yaw 0; position 0, velocity 0.

Backends: ``"numba"`` (default) runs the loop compiled
(:mod:`.ekf_kernel`); ``"filterpy"`` is the readable reference, one
``filterpy.kalman.KalmanFilter`` predict/update per sample with that step's
``F, Q, H, R`` (:mod:`.ekf_reference`, which writes the mechanisation and the
models again in numpy). The two agree to rounding (``tests/estimators/test_ekf*.py`` compare them on a real trial).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from footnav.data.model import ImuStream, Recording, Trajectory, intervals
from footnav.detectors.base import ZeroVelocityDetector
from footnav.detectors.inertial import PYSHOE_ACCEL_SIGMA, PYSHOE_GRAVITY, PYSHOE_GYRO_SIGMA, SHOE
from footnav.data.validation.timing import JOIN_GAP_S
from footnav.detectors.stance_pipeline import as_stance_pipeline, still_samples, supported_stances
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.factors.magnetometer import MagneticGate, check_heading_settings, piece_samples
from footnav.estimators.base import Estimator
from footnav.estimators.ekf_anchors import ANCHOR_DRIFT, ANCHOR_GATE
from footnav.estimators.ekf_headings import INITIAL_YAW_SIGMA, stance_heading_inputs
from footnav.preprocessing.gaps import unknown_gaps
from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.rotations import level_attitude, quat_to_matrix
from footnav.sensors import DEG, G0, check_gravity, sensor_model as lookup_sensor_model

BACKENDS = ("numba", "filterpy")
TIMINGS = ("timestamps", "median", "nominal")
INTEGRATIONS = ("auto", "quadratic", "trapezoid", "hold", "increment")
#: kernel code of each integration rule
INTEGRATION_ORDERS = {"hold": 0, "trapezoid": 1, "quadratic": 2, "increment": 3}
POSITION_UPDATES = ("exact", "pyshoe")

#: half-width of the no-motion test's mean (``zaru_samples="still"``), s: the graph
#: smoother's ±½ stance keyframe spacing
STILL_HALF_WINDOW_S = 0.025

#: pyshoe's process noise, 0.5 m/s² and 0.5 °/s per sample at 200 Hz, as densities.
PYSHOE_ACCEL_DENSITY = 0.5 * math.sqrt(1.0 / 200.0)  # m/s²/√Hz
PYSHOE_GYRO_DENSITY = 0.5 * DEG * math.sqrt(1.0 / 200.0)  # rad/s/√Hz
#: ``gyro_trust_limit="auto"`` without a sensor-model limit: this fraction of the
#: recording's largest gyro reading (rad/s), if that exceeds AUTO_LIMIT_MIN (a
#: walk that never turns fast has no range to reach): a gyro that piles up just
#: below its range, with no limit in its sensor model, is still treated.
AUTO_LIMIT_FRACTION = 0.9
AUTO_LIMIT_MIN = 5.0
#: fixed SHOE threshold of the ``pyshoe`` preset: of 5e7, 1e8, 2e8, 3e8, 5e8 the one
#: with the lowest median pyshoe-style error on the pyshoe authors' own trials
#: (in-sample by design: the preset reproduces their filter on their data)
PYSHOE_SHOE_THRESHOLD = 1e8
#: the default detector's walking threshold and the sensors that keep it fixed:
#: chosen with benchmarks/ekf_defaults_cv.py (docs/results/ekf-defaults.md says
#: which figures are held out and which in-sample)
EKF_SHOE_THRESHOLD = 3e8
EKF_FIXED_THRESHOLD_SENSORS = ("3dm-gx5-25",)

#: The pyshoe authors' filter for their data (Wagstaff et al.): 9 states, process
#: noise 0.5 m/s² and 0.5 °/s per sample, ZUPT σ 0.01 m/s, roll/pitch from 20
#: samples, g = 9.8029, their position order, SHOE in blocks of 5 with their σ's.
PYSHOE_PRESET = {
    "detector": SHOE(),  # the authors' plain SHOE (the default detector adapts its threshold)
    "estimate_biases": False,
    "accel_noise_density": PYSHOE_ACCEL_DENSITY,
    "gyro_noise_density": PYSHOE_GYRO_DENSITY,
    "zupt_sigma": 0.01,
    "init_samples": 20,
    "gravity": PYSHOE_GRAVITY,
    "init_position_sigma": 1e-5,
    "init_velocity_sigma": 1e-5,
    "init_attitude_sigma": 0.1 * DEG,
    "timing": "nominal",
    "integration": "hold",
    "position_update": "pyshoe",
    "zupt_gate": 0.0,
    "gyro_trust_limit": None,
    "gap_limit": None,
    "detector__mode": "block",
    "detector__window": 5,
    "detector__accel_sigma": PYSHOE_ACCEL_SIGMA,
    "detector__gyro_sigma": PYSHOE_GYRO_SIGMA,
    "detector__gravity": PYSHOE_GRAVITY,
    "detector__threshold": PYSHOE_SHOE_THRESHOLD,
}


def _default_detector() -> ZeroVelocityDetector:
    from footnav.detectors.adaptive import AdaptiveSHOE

    return AdaptiveSHOE(threshold=EKF_SHOE_THRESHOLD, fixed_sensors=EKF_FIXED_THRESHOLD_SENSORS)


@dataclass
class ZuptEKF(Estimator):
    """Error-state ZUPT EKF (module docstring has the math).

    Parameters
    ----------
    detector: zero-velocity detector object (default: SHOE, sliding window of 5,
        walking threshold 3e8 lowered for gentle motion,
        :class:`~footnav.detectors.adaptive.AdaptiveSHOE`, except on a MicroStrain
        3DM-GX5-25, whose rest statistic sits about two decades above the
        3DM-GX3-25's so the swing-level rule would lower it into the swing: there
        3e8 is kept; the ``pyshoe`` preset uses the plain SHOE).
    stance: a :class:`~footnav.detectors.stance_pipeline.StancePipeline` (or
        ``true`` / a dict of its settings) shared with the graph smoother: its
        desaturation, detection, gap fill and merging give the stance flags and
        its trust limit and ``trust_scale`` the process-noise inflation, in place
        of ``detector`` and ``gyro_trust_limit``; the filter's own ZUPT gate
        stays (``zupt_gate="pipeline"`` uses the pipeline's rejection rule as the
        gate, ``sigma²``). None (default): ``detector`` and the settings below,
        the configuration chosen by cross-validation.
    desaturation: restore gyro peaks clipped at the sensor's range before
        estimating (:class:`~footnav.preprocessing.GyroDesaturation`; ``true`` or
        a dict of its settings from the command line); None (default) off.
    sensor_model: name in :data:`footnav.sensors.SENSOR_MODELS` supplying the noise
        terms left as ``None`` below; ``None`` uses the foot-mounted defaults
        (white noise as pyshoe's tuning, bias terms of ``generic-mems``).
    accel_noise_density: m/s²/√Hz (pyshoe: 0.5 m/s² per sample at 200 Hz = 0.0354).
        Foot-mounted filters need far more than the datasheet noise: it also
        absorbs vibration, impacts and coning at heel strike.
    gyro_noise_density: rad/s/√Hz (pyshoe: 0.5 °/s per sample at 200 Hz = 6.2e-4).
    accel_bias_rw, gyro_bias_rw: bias random walk, m/s²/√s and rad/s/√s.
    accel_bias_sigma, gyro_bias_sigma: turn-on bias prior 1-σ, m/s² and rad/s.
    bias_prior_scale: multiplies the turn-on sigmas taken from the sensor model (or
        ``generic-mems``), not those given explicitly: the graph smoother's setting of
        the same name (0.1 there, as a real unit's bias is far below its datasheet's),
        so the filter's bias states can have the smoother's prior; 1 (default)
        leaves the model's sigmas (docs/results/ekf-defaults.md compares both).
    estimate_biases: True estimates accelerometer and gyro biases (the full
        15-state filter); False (default) freezes them at zero, a 9-state filter.
        Off by default because on short walks the bias states do not pay: the
        filter attributes swing attitude errors to a persistent gyro bias
        (docs/results/ekf-bias-states.md). Turn them on, with a ``sensor_model``, for
        long recordings and with ``zaru``.
    zupt_sigma: ZUPT measurement noise, m/s.
    zaru: also apply a zero-angular-rate update in stance (acts on the gyro bias
        states, so only with ``estimate_biases``). zaru_sigma: rad/s.
    zaru_samples: ``"stance"`` (every sample with a ZUPT) or ``"still"`` (only the
        samples that pass the no-motion test, module docstring: a rolling foot in
        stance turns, and a ZARU there pulls the gyro bias onto the turn).
    still_gyro, still_accel: rad/s and m/s², that test's limits; still_sigma_rot:
        rad, how well a still run holds the attitude (module docstring); the graph
        smoother's values (its leave-one-dataset-out check kept them).
    mag_heading: ``True`` applies a magnetometer heading update in stance (per
        sample, the settings below); ``"stance"`` applies the graph smoother's
        gated per-stance headings instead, one update per accepted stance at σ
        ``mag_stance_sigma`` (the smoother's ``mag_sigma``, 5°), the initial yaw
        turned onto them (:mod:`.ekf_headings`): the like-for-like comparison
        with the smoother's magnetic factors. False (default) off.
    mag_gate: the disturbance gate of ``"stance"``
        (:class:`~footnav.factors.magnetometer.MagneticGate`, the smoother's).
    mag_piece_s: s; with ``"stance"``, one heading per piece of this length of each
        stance instead of one per stance (the smoother's setting of the name).
    mag_heading_sigma: rad (default 2°). mag_norm_tolerance: relative departure of
        the field norm from the initial rest's that rejects a sample (0.05 = 5 %).
    mag_dip_tolerance: rad (default 5°). mag_update_interval: s between updates.
    gravity: m/s². init_samples: samples of the initial rest used for roll/pitch.
    init_position_sigma (m), init_velocity_sigma (m/s), init_attitude_sigma (rad).
    timing: ``"timestamps"`` (default) integrates each sample over its own
        interval ``t_k - t_{k-1}``, with no nominal rate (irregular loggers, drops,
        gaps); ``"median"`` uses the median period and ``"nominal"`` the stream's
        configured period (``1 / nominal_rate_hz``; the pyshoe authors' fixed ``T``,
        for their preset), each except across gaps longer than 1.5 periods.
    integration: ``"auto"`` (default: ``"increment"`` for a stream whose
        ``sampling`` is ``"interval"``, else ``"quadratic"``; the input says what
        its samples are, so the rule follows it), ``"quadratic"`` (point samples,
        quadratic through three, third order), ``"trapezoid"`` (rate and
        acceleration averaged over the two samples bounding each interval, second
        order), ``"hold"`` (sample ``k`` held over its interval, the
        pyshoe/OpenShoe mechanisation) or ``"increment"`` (interval means held
        over their own intervals plus two-sample coning and sculling terms);
        :mod:`footnav.estimators.strapdown`. ``integration_`` after a run: the
        rule used.
    gap_limit: s; an interval longer than this is a gap: it is bridged and reported
        in :meth:`notes`, by the graph's rules (:mod:`footnav.preprocessing.gaps`):
        integrated with the mean of its two ends (trapezoid, under any
        ``integration``), or, where that is unknown (a joined gap, or ends whose mean
        rate would turn the foot past a quarter turn), with the attitude and velocity
        kept; unless both its ends are in
        stance (the foot stood), the velocity variance is raised by
        ``(gap_accel_sigma Δt)²`` and the tilt variance by ``(gap_rate_sigma
        Δt)²`` (m/s², rad/s: what a foot can do unseen; not heading, which nothing
        after the gap observes). None turns this off.
        Default 0.05 s, above the 40 ms intervals of the 25 Hz drops of
        irregular loggers, so those are integrated as they are. A gap longer
        than ``JOIN_GAP_S`` is not integrated across (the motion in it is
        unknown): its two ends are joined by one ``JOIN_GAP_S`` step.
    zupt_gate: chi-square (3 dof) threshold on each ZUPT's normalised innovation
        ``vᵀ (P_vv + σ² I)⁻¹ v``; a ZUPT above it is not applied (the filter's
        counterpart of the graph's rejection of contradicted stances: a stance
        flag on a foot that still moves). 0 disables; ``"pipeline"`` takes the
        stance pipeline's rule. Default 100, with SHOE 3e8: chosen by
        leave-one-dataset-out cross-validation (benchmarks/ekf_defaults_cv.py). ``gate_max_rejected``: s of
        gated ZUPTs within one stance after which the rest of that stance is
        applied anyway, and never more than ``gate_stance_fraction`` of
        a stance at least ``gate_protect`` s long (a long stance is real; keeps a
        filter whose velocity has drifted from locking itself out); shorter
        flagged stances may be rejected whole (a brief dip of the detector
        statistic inside a swing); a stance rejected whole is left out of the
        trajectory's ``stance`` (:func:`used_stances`), so it is no step and no
        footprint.
    gyro_trust_limit: rad/s, ``"auto"`` (the sensor model's
        ``gyro_trust_limit``; without one, 0.9 × the recording's largest gyro
        reading when that exceeds 5 rad/s) or None; on every sample beyond it on a body axis,
        that axis's gyro noise density is multiplied by ``gyro_limit_scale`` in
        ``Q`` (the filter's counterpart of the graph's loosened rotation there).
    position_update: ``"exact"`` (``p += v_{k-1} Δt + ½ a Δt²``) or ``"pyshoe"``
        (``p += v_k Δt + ½ a Δt²``, the authors' order; see
        :mod:`footnav.estimators.strapdown`); with ``integration="hold"`` only.
    backend: ``"numba"`` or ``"filterpy"`` (reference, slow).
    anchor_gate: chi-square threshold (2 dof horizontal, 3 dof 3-D) on each
        anchor's normalised innovation; an anchor above it is not applied and is
        named in the notes; 0 disables. Default 25: a right anchor exceeds it
        with probability 4e-6 at 2 dof (:mod:`.ekf_anchors` has the model).
    anchor_drift: m/√m; with constraints, the horizontal position variance also
        grows by ``anchor_drift²`` per metre walked (the drift of a real walk
        that the sensor-noise model does not produce; without it the filter is
        too sure of its position to move onto an anchor). Default 0.05 (1-σ
        0.16 m over 10 m, 0.5 m over 100 m): set once by hand, not tuned.

    Constraints: ``estimate(recording, constraints=...)`` takes anchors as
    position updates (:mod:`footnav.estimators.ekf_anchors`; the output is then in
    the anchors' map frame) and revisits, the closed loop and laps as
    measurements against cloned positions (stochastic cloning, same module; at
    most ``MAX_CLONES`` revisited places, refused beyond).
    """

    name: ClassVar[str] = "ekf"
    supports_constraints: ClassVar[bool] = True
    presets: ClassVar[dict] = {"pyshoe": PYSHOE_PRESET}

    detector: ZeroVelocityDetector = field(default_factory=_default_detector)
    stance: object = None
    desaturation: GyroDesaturation | None = None
    sensor_model: str | None = None
    accel_noise_density: float | None = None
    gyro_noise_density: float | None = None
    accel_bias_rw: float | None = None
    gyro_bias_rw: float | None = None
    accel_bias_sigma: float | None = None
    gyro_bias_sigma: float | None = None
    bias_prior_scale: float = 1.0
    estimate_biases: bool = False
    zupt_sigma: float = 0.01
    zaru: bool = False
    zaru_sigma: float = 0.01
    zaru_samples: str = "stance"
    still_gyro: float = 0.1
    still_accel: float = 1.0
    still_sigma_rot: float = 0.002
    mag_heading: bool | str = False
    mag_heading_sigma: float = 2.0 * DEG
    mag_stance_sigma: float = 5.0 * DEG
    mag_gate: MagneticGate = field(default_factory=MagneticGate)
    mag_piece_s: float | None = None
    mag_norm_tolerance: float = 0.05
    mag_dip_tolerance: float = 5.0 * DEG
    mag_update_interval: float = 0.1
    gravity: float = G0
    init_samples: int = 20
    init_position_sigma: float = 1e-5
    init_velocity_sigma: float = 1e-5
    init_attitude_sigma: float = 0.1 * DEG
    timing: str = "timestamps"
    integration: str = "auto"
    gap_limit: float | None = 0.05
    gap_accel_sigma: float = 10.0
    gap_rate_sigma: float = 2.0
    zupt_gate: float | str = 100.0
    gate_max_rejected: float = 0.1
    gate_stance_fraction: float = 0.5
    gate_protect: float = 0.1
    gate_keep_ratio: float = 1.3
    gyro_trust_limit: float | str | None = "auto"
    gyro_limit_scale: float = 50.0
    position_update: str = "exact"
    backend: str = "numba"
    anchor_gate: float = ANCHOR_GATE
    anchor_drift: float = ANCHOR_DRIFT

    _smooth: ClassVar[bool] = False

    def __post_init__(self) -> None:
        self.desaturation = as_desaturation(self.desaturation, self.name)
        if self.backend not in BACKENDS:
            raise ConfigError(f"{self.name}: backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.position_update not in POSITION_UPDATES:
            raise ConfigError(f"{self.name}: position_update must be one of {POSITION_UPDATES}, got {self.position_update!r}")
        if self.timing not in TIMINGS:
            raise ConfigError(f"{self.name}: timing must be one of {TIMINGS}, got {self.timing!r}")
        if self.integration not in INTEGRATIONS:
            raise ConfigError(f"{self.name}: integration must be one of {INTEGRATIONS}, got {self.integration!r}")
        if self.gap_limit is not None and not (_number(self.gap_limit) and self.gap_limit > 0):
            raise ConfigError(f"{self.name}: gap_limit must be a positive number of seconds or null, got {self.gap_limit!r}")
        if self.stance is not None:
            self.stance = as_stance_pipeline(self.stance, self.name)
        if self.zupt_gate != "pipeline" and not (_number(self.zupt_gate) and self.zupt_gate >= 0):
            raise ConfigError(f"{self.name}: zupt_gate must be a chi-square threshold >= 0 (0 disables), got {self.zupt_gate!r}")
        for key in ("gate_max_rejected", "gate_protect", "gate_keep_ratio", "gap_accel_sigma", "gap_rate_sigma",
                    "mag_norm_tolerance", "mag_dip_tolerance"):
            if not (_number(getattr(self, key)) and getattr(self, key) >= 0):
                raise ConfigError(f"{self.name}: {key} must be a number >= 0, got {getattr(self, key)!r}")
        if not (_number(self.gate_stance_fraction) and 0 <= self.gate_stance_fraction <= 1):
            raise ConfigError(f"{self.name}: gate_stance_fraction must be in [0, 1], got {self.gate_stance_fraction!r}")
        limit = self.gyro_trust_limit
        if not (limit is None or limit == "auto" or (_number(limit) and limit > 0)):
            raise ConfigError(f"{self.name}: gyro_trust_limit must be 'auto', null or a rate > 0 rad/s, got {limit!r}")
        if not (_number(self.gyro_limit_scale) and self.gyro_limit_scale >= 1):
            raise ConfigError(f"{self.name}: gyro_limit_scale must be >= 1, got {self.gyro_limit_scale!r}")
        if self.sensor_model is not None:
            lookup_sensor_model(self.sensor_model)  # raises ConfigError if unknown
        if not isinstance(self.detector, ZeroVelocityDetector):
            raise ConfigError(f"{self.name}: detector must be a zero-velocity detector object")
        if self.zaru_samples not in ("stance", "still"):
            raise ConfigError(f"{self.name}: zaru_samples must be 'stance' or 'still', got {self.zaru_samples!r}")
        check_heading_settings(self.name, self.mag_gate, self.mag_piece_s)
        if self.mag_heading not in (False, True, "stance"):
            raise ConfigError(f"{self.name}: mag_heading must be true, false or 'stance', got {self.mag_heading!r}")
        check_gravity(self.name, self.gravity)
        positive = ("zupt_sigma", "zaru_sigma", "mag_heading_sigma", "mag_stance_sigma", "init_attitude_sigma",
                    "bias_prior_scale",
                    "still_gyro", "still_accel", "still_sigma_rot",
                    "init_position_sigma", "init_velocity_sigma", "mag_update_interval")
        for key in positive:
            if not (isinstance(getattr(self, key), (int, float)) and getattr(self, key) > 0):
                raise ConfigError(f"{self.name}: {key} must be a positive number, got {getattr(self, key)!r}")
        for key in ("accel_noise_density", "gyro_noise_density", "accel_bias_rw", "gyro_bias_rw", "accel_bias_sigma",
                    "gyro_bias_sigma"):  # None: the sensor model's
            v = getattr(self, key)
            if v is not None and not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"{self.name}: {key} must be a positive number or null, got {v!r}")
        if not (_number(self.anchor_drift) and self.anchor_drift >= 0):
            raise ConfigError(f"{self.name}: anchor_drift must be a number >= 0 (m/√m), got {self.anchor_drift!r}")
        if not (_number(self.anchor_gate) and self.anchor_gate >= 0):
            raise ConfigError(f"{self.name}: anchor_gate must be a chi-square threshold >= 0 (0 disables), got {self.anchor_gate!r}")
        if int(self.init_samples) != self.init_samples or self.init_samples < 1:
            raise ConfigError(f"{self.name}: init_samples must be a positive integer, got {self.init_samples!r}")

    # ------------------------------------------------------------------ setup
    def noise_terms(self) -> dict[str, float]:
        """The resolved noise densities and bias terms, SI (see class docstring)."""
        model = lookup_sensor_model(self.sensor_model) if self.sensor_model else None
        generic = lookup_sensor_model("generic-mems")

        def pick(value, attr, fallback):
            if value is not None:
                return float(value)
            return float(getattr(model, attr)) if model is not None else float(fallback)

        def scaled(value, attr, fallback):
            return pick(value, attr, fallback) * (1.0 if value is not None else float(self.bias_prior_scale))

        return {
            "accel_noise_density": pick(self.accel_noise_density, "accel_vrw", PYSHOE_ACCEL_DENSITY),
            "gyro_noise_density": pick(self.gyro_noise_density, "gyro_arw", PYSHOE_GYRO_DENSITY),
            "accel_bias_rw": pick(self.accel_bias_rw, "accel_bias_rw", generic.accel_bias_rw),
            "gyro_bias_rw": pick(self.gyro_bias_rw, "gyro_bias_rw", generic.gyro_bias_rw),
            "accel_bias_sigma": scaled(self.accel_bias_sigma, "accel_bias_sigma", generic.accel_bias_sigma),
            "gyro_bias_sigma": scaled(self.gyro_bias_sigma, "gyro_bias_sigma", generic.gyro_bias_sigma),
        }

    def _zaru_mask(self, stream: ImuStream, zv: np.ndarray, period: float) -> np.ndarray:
        """(N,) bool: the samples whose ZUPT also carries the ZARU rows (class docstring)."""
        if not self.zaru:
            return np.zeros(len(zv), bool)
        if self.zaru_samples == "stance":
            return np.asarray(zv, bool).copy()
        half = max(1, int(round(STILL_HALF_WINDOW_S / period)))
        f = np.linalg.norm(stream.accel, axis=1)
        g = float(np.median(f[zv])) if zv.any() else float(self.gravity)
        still = still_samples(stream.gyro, stream.accel, g, self.still_gyro, self.still_accel, half)
        return np.asarray(zv, bool) & still

    def _zaru_variance(self, mask: np.ndarray, period: float) -> np.ndarray:
        """(N,) variance of each sample's ZARU rows, rad²/s². ``"stance"``:
        ``zaru_sigma²`` per sample. ``"still"``: a still run of ``n`` samples (``T = n
        Δt``) carries what the graph's one no-motion factor over it says, the
        attitude unchanged to ``still_sigma_rot``: a mean rate of σ = σ_rot / T, so
        each of its samples gets ``σ² n = σ_rot² / (n Δt²)``. Per-sample updates at a
        fixed σ would instead count the foot's slow micro-rotation, which is not
        white, once per sample."""
        var = np.full(len(mask), float(self.zaru_sigma) ** 2)
        if self.zaru_samples == "still":
            for a, b in intervals(mask):
                var[a:b] = float(self.still_sigma_rot) ** 2 / ((b - a) * period**2)
        return var

    def _inputs(self, recording: Recording) -> dict:
        """Everything both backends need, checked (bad input → DataError/EstimationError)."""
        stream: ImuStream = recording.primary
        where = recording.source.path or stream.name
        n = stream.n_samples
        if n < max(self.init_samples, 2):
            raise DataError(f"{n} samples are too few for the EKF (needs at least {max(self.init_samples, 2)})", path=where)
        data = np.hstack([stream.gyro, stream.accel])
        bad = ~np.isfinite(data).all(axis=1)
        if bad.any():
            raise DataError("non-finite IMU sample", path=where, sample=int(np.flatnonzero(bad)[0]))
        diffs = np.diff(stream.t)
        if not (diffs > 0).all():
            raise DataError("timestamps are not strictly increasing", path=where, sample=int(np.flatnonzero(diffs <= 0)[0]) + 1)
        period = float(np.median(diffs))
        if self.timing == "nominal":
            if not stream.nominal_rate_hz:
                raise ConfigError(f"{self.name}: timing='nominal' needs the stream's nominal_rate_hz, which "
                                  f"{where} does not give; use timing='median' or 'timestamps'")
            period = 1.0 / float(stream.nominal_rate_hz)
        if self.timing in ("median", "nominal"):  # one period, except across real gaps (> 1.5 periods)
            diffs = np.where(diffs > 1.5 * period, diffs, period)
        dt = np.concatenate([[period], diffs])
        pipe = None
        if self.stance is not None:  # the shared stance pipeline supplies flags and the trust mask
            pipe = self.stance.prepare(recording, sensor=self.sensor_model or "auto").run(stream)
            det = pipe.detector
            zv = np.asarray(pipe.stance_, bool)
            try:
                metric = np.asarray(det.statistic(stream), float)
            except NotImplementedError:
                metric = np.zeros(n)
        else:
            det = self.detector.prepare(recording)
            metric = np.asarray(det.statistic(stream), float)
            zv = np.asarray(det.detect(stream), bool)
        if zv.shape != (n,):
            raise EstimationError(f"detector {det.name!r} returned {zv.shape} flags for {n} samples")
        if not zv[1:].any():
            raise EstimationError(
                f"detector {det.name!r} found no stance in {where}; raise its threshold (now {getattr(det, 'threshold', '?')})"
            )

        integration = self.integration
        if integration == "auto":
            integration = "increment" if stream.sampling == "interval" else "quadratic"
        gscale = np.ones((n, 3))
        limit = self._gyro_limit(recording) if pipe is None else pipe.trust_limit_
        beyond = np.zeros((n, 3), bool)
        scale = float(self.gyro_limit_scale if pipe is None else pipe.trust_scale)
        if limit is not None:
            # sample k's interval uses samples k-1 and k (trapezoid) or k (hold)
            over = np.abs(stream.gyro) > limit
            beyond = over.copy()
            if integration != "hold":
                beyond[1:] |= over[:-1]
            if integration == "quadratic":
                beyond[2:] |= over[:-2]
            gscale[beyond] = scale ** 2
        qv_add = np.zeros(n)
        qa_add = np.zeros(n)
        gaps = np.zeros(n, bool)
        moving_gaps = np.zeros(n, bool)
        gap_dt = dt.copy()  # the true intervals, for the notes
        bridge = np.zeros(n, np.int8)
        if self.gap_limit is not None:
            gaps[1:] = dt[1:] > self.gap_limit
            moving_gaps[1:] = gaps[1:] & ~(zv[1:] & zv[:-1])  # a gap between two stance samples: the foot stood
            # beyond JOIN_GAP_S the motion in a gap is unknown: integrating the IMU
            # across it would invent a displacement, so the filter joins its two ends
            # (one JOIN_GAP_S step) with the covariance of that step
            dt = np.where(gaps & (dt > JOIN_GAP_S), JOIN_GAP_S, dt)
            qv_add[moving_gaps] = (self.gap_accel_sigma * dt[moving_gaps]) ** 2
            qa_add[moving_gaps] = (self.gap_rate_sigma * dt[moving_gaps]) ** 2
            # what the foot did over each gap (footnav.preprocessing.gaps, as the graph):
            # the mean of its two ends, or, where that is unknown, attitude and velocity kept
            k = np.flatnonzero(gaps)
            bridge[k] = 1
            bridge[k[unknown_gaps(stream.gyro, k - 1, dt[k], gap_dt[k] > JOIN_GAP_S)]] = 2

        f0 = stream.accel[: self.init_samples].mean(axis=0)
        q0 = level_attitude(f0, 0.0)
        terms = self.noise_terms()
        biases = bool(self.estimate_biases)
        P0 = np.zeros((15, 15))
        P0[0:3, 0:3] = np.eye(3) * self.init_position_sigma**2
        P0[3:6, 3:6] = np.eye(3) * self.init_velocity_sigma**2
        P0[6:9, 6:9] = np.eye(3) * self.init_attitude_sigma**2
        if biases:
            P0[9:12, 9:12] = np.eye(3) * terms["accel_bias_sigma"] ** 2
            P0[12:15, 12:15] = np.eye(3) * terms["gyro_bias_sigma"] ** 2
        noise = np.array([
            terms["accel_noise_density"] ** 2,
            terms["gyro_noise_density"] ** 2,
            terms["accel_bias_rw"] ** 2 if biases else 0.0,
            terms["gyro_bias_rw"] ** 2 if biases else 0.0,
        ])

        mag = np.zeros((n, 3))
        mag_sched = np.zeros(n, bool)
        heading_ref = dip_ref = 0.0
        dip_tol, mag_var = float(self.mag_dip_tolerance), float(self.mag_heading_sigma) ** 2
        self.mag_stances_ = None
        if self.mag_heading:
            if stream.mag is None:
                raise ConfigError(f"{self.name}: mag_heading is on but stream {stream.name!r} has no magnetometer")
            norms = np.linalg.norm(stream.mag, axis=1)
            if not (np.isfinite(norms).all() and (norms > 0).all()):
                raise DataError("magnetometer has zero or non-finite samples", path=where)
        if self.mag_heading == "stance":
            sh = stance_heading_inputs(stream, zv, q0, self.gravity, self.mag_gate,
                                       piece_samples(self.mag_piece_s, period))
            mag, mag_sched, q0 = sh.mag, sh.sched, sh.q0
            dip_tol, mag_var = math.pi, float(self.mag_stance_sigma) ** 2  # the gate already tested the dip
            if sh.accepted:
                P0[8, 8] = max(P0[8, 8], INITIAL_YAW_SIGMA**2)
            self.mag_stances_ = (sh.accepted, sh.stances)
        elif self.mag_heading:
            mag = stream.mag / norms[:, None]
            ref_norm = float(norms[: self.init_samples].mean())
            m0 = quat_to_matrix(q0) @ mag[: self.init_samples].mean(axis=0)
            heading_ref = float(np.arctan2(m0[1], m0[0]))
            dip_ref = float(np.arctan2(m0[2], np.hypot(m0[0], m0[1])))
            every = max(1, int(round(self.mag_update_interval / period)))
            norm_ok = np.abs(norms / ref_norm - 1.0) <= self.mag_norm_tolerance
            mag_sched = zv & norm_ok & (np.arange(n) % every == 0)
        zaru = self._zaru_mask(stream, zv, period)
        return {
            "stream": stream, "gyro": np.ascontiguousarray(stream.gyro), "accel": np.ascontiguousarray(stream.accel),
            "dt": dt, "zv": zv, "zaru": zaru, "zaru_var": self._zaru_variance(zaru, period), "metric": metric, "mag": np.ascontiguousarray(mag), "mag_sched": mag_sched,
            "q0": q0, "P0": P0, "noise": noise, "heading_ref": heading_ref, "dip_ref": dip_ref,
            "dip_tol": dip_tol, "mag_var": mag_var,
            "n_active": 15 if biases else 9, "period": period,
            "gscale": gscale, "qv_add": qv_add, "qa_add": qa_add, "gaps": gaps, "gap_dt": gap_dt, "moving_gaps": moving_gaps, "bridge": bridge, "beyond": beyond,
            "gyro_limit": limit, "pipe": pipe, "gate": self._gate(pipe), "integration": integration,
        }

    def _gate(self, pipe) -> float:
        """The chi-square gate applied: ``zupt_gate``, or with ``"pipeline"`` the
        stance pipeline's rejection rule as a gate (0 when it has none)."""
        if self.zupt_gate != "pipeline":
            return float(self.zupt_gate)
        return float(pipe.rejection.chi2_gate()) if pipe is not None and pipe.rejection is not None else 0.0

    def _gyro_limit(self, recording: Recording) -> float | None:
        if self.gyro_trust_limit != "auto":
            return None if self.gyro_trust_limit is None else float(self.gyro_trust_limit)
        name = self.sensor_model or str(recording.metadata.get("sensor_model", ""))
        try:
            limit = lookup_sensor_model(name).gyro_trust_limit if name else None
        except ConfigError:
            limit = None
        if limit is None:  # no stated limit: the top of what this recording reached
            peak = float(np.abs(recording.primary.gyro).max())
            limit = AUTO_LIMIT_FRACTION * peak if peak > AUTO_LIMIT_MIN else None
        return limit

    def _segment_params(self, period: float) -> tuple[int, int]:
        return 1, 1

    def _gate_allow(self, zv: np.ndarray, period: float) -> np.ndarray:
        """Per sample, how many ZUPTs the gate may reject in its stance:
        ``gate_max_rejected`` (s) but never more than ``gate_stance_fraction`` of
        that stance, so every flagged stance keeps some ZUPTs (a run's brief stance
        is real; without this a filter whose velocity has drifted rejects every
        ZUPT that could bring it back)."""
        allow = np.zeros(zv.shape[0], np.int64)
        cap = int(round(self.gate_max_rejected / period))
        protect = self.gate_protect / period
        for a, b in intervals(zv):
            allow[a:b] = min(cap, int(self.gate_stance_fraction * (b - a))) if b - a >= protect else b - a
        return allow

    def _keep_after(self, zv: np.ndarray, dt: np.ndarray) -> float:
        """s without an applied ZUPT after which the gate rejects nothing:
        ``gate_keep_ratio`` × the typical swing (median of the flagged swings of at
        least ``gate_protect`` s), the filter's form of the graph's rule that a
        stance is kept when dropping it would join two swings into one too long."""
        if not self.gate_keep_ratio:
            return 0.0
        t = np.cumsum(dt)
        swings = [t[b - 1] - t[a] for a, b in intervals(~zv) if b - a >= 2]
        swings = [s for s in swings if s >= self.gate_protect]
        return float(self.gate_keep_ratio * np.median(swings)) if swings else 0.0

    def _record(self, inp: dict, status: np.ndarray, stance: np.ndarray) -> None:
        """Results of the last run: ``gaps_`` (bridged intervals: count, longest s),
        ``zupts_rejected_`` (gated ZUPT samples), ``gyro_limit_`` and
        ``beyond_limit_`` (samples with an axis past the trust limit); ``stance`` the
        reported flags (:func:`used_stances`)."""
        gaps = inp["gaps"]
        self.gaps_ = (int(gaps.sum()), float(inp["gap_dt"][gaps].max()) if gaps.any() else 0.0)
        self.joined_gaps_ = int((gaps & (inp["gap_dt"] > JOIN_GAP_S)).sum())
        self.moving_gaps_ = int(inp["moving_gaps"].sum())
        self.zupts_rejected_ = int((status == 2).sum())
        self.stances_rejected_ = int(len(intervals(inp["zv"])) - len(intervals(stance)))
        self.zupts_applied_ = int((status == 1).sum())
        self.gyro_limit_ = inp["gyro_limit"]
        self.gate_ = inp["gate"]
        self.stance_notes_ = list(inp["pipe"].notes_) if inp["pipe"] is not None else []
        self.beyond_limit_ = int(inp["beyond"].any(axis=1).sum())
        self.integration_ = inp["integration"]

    def notes(self) -> list[str]:
        out = []
        if self.integration == "auto" and getattr(self, "integration_", None) == "increment":
            out.append("the stream's samples are interval means (sampling 'interval'): each is held over its own "
                       "interval with coning and sculling terms (integration='increment')")
        n_gaps, longest = getattr(self, "gaps_", (0, 0.0))
        if n_gaps:
            out.append(f"{n_gaps} timestamp gap(s) longer than {self.gap_limit:g} s (longest {longest:.3f} s) "
                       f"bridged; {self.moving_gaps_} outside a stance with inflated velocity and tilt covariance")
        if getattr(self, "joined_gaps_", 0):
            out.append(f"{self.joined_gaps_} gap(s) longer than {JOIN_GAP_S:g} s: the motion in them is unknown, "
                       "the trajectory joins each gap's two ends instead of integrating across it")
        out += list(getattr(self, "stance_notes_", []))
        out += list(getattr(self, "anchor_notes_", []))
        if getattr(self, "zupts_rejected_", 0):
            out.append(f"the chi-square gate ({self.gate_:g}) rejected {self.zupts_rejected_} of "
                       f"{self.zupts_rejected_ + self.zupts_applied_} ZUPT samples (zupt_gate=0 turns it off)"
                       + (f"; {self.stances_rejected_} flagged stance(s) lost every ZUPT and are not "
                          "reported as stances" if getattr(self, "stances_rejected_", 0) else ""))
        if getattr(self, "mag_stances_", None) is not None:
            ok, total = self.mag_stances_
            what = "stances" if self.mag_piece_s is None else f"{self.mag_piece_s:g}-s pieces of stances"
            out.append(f"magnetic heading (the smoother's per-stance headings): {ok} of {total} {what} passed the "
                       "disturbance gate" + ("; no heading update, the yaw is dead reckoned" if not ok else ""))
        if getattr(self, "beyond_limit_", 0):
            out.append(f"{self.beyond_limit_} sample(s) beyond the gyro trust limit {self.gyro_limit_:g} rad/s; "
                       f"process noise inflated x{self.gyro_limit_scale if self.stance is None else self.stance.trust_scale:g} on those axes (gyro_trust_limit=null turns this off)")
        return out

    # -------------------------------------------------------------- estimate
    def estimate(self, recording: Recording, constraints=None) -> Trajectory:
        """Trajectory of ``recording`` (origin at the first sample), or with anchors
        in ``constraints`` their map frame (:mod:`.ekf_anchors`)."""
        from footnav.estimators import ekf_anchors

        cons = constraints if constraints is not None and not constraints.empty else None
        recording = desaturate_recording(recording, self.desaturation)
        if self.stance is not None:
            recording = self.stance.desaturate(recording)
        inp = self._inputs(recording)
        n = inp["zv"].shape[0]
        plan = None
        rp = ekf_anchors.RevisitPlan.none(n)
        cum = np.zeros(n)
        self.anchor_notes_, self.rejected_constraints_ = [], []
        if cons is not None:
            # the dead-reckoned path the map frame is fitted to: the forward filter alone
            p_dr = self._run(inp, smooth=False)[0]
            where = str(recording.source.path or inp["stream"].name)
            if cons.anchors:
                plan = ekf_anchors.plan(cons, inp["stream"].t, inp["zv"], p_dr, where)
                cum = plan.cum
                inp["P0"][0:2, 0:2] = np.eye(2) * plan.prior_sigma**2
                if not plan.fit.pin_height:
                    inp["P0"][2, 2] = plan.prior_sigma**2
                if plan.yaw_sigma is not None:
                    inp["P0"][8, 8] = plan.yaw_sigma**2
            else:
                cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p_dr[:, :2], axis=0), axis=1))]
            if cons.revisits or cons.closed_loop or cons.laps is not None:
                rp = ekf_anchors.plan_revisits(cons, inp["stream"].t, inp["zv"], self.name, where)
                inp["P0"] = ekf_anchors.widen_covariance(inp["P0"], rp.n_clones)
        anc = ((plan.idx, plan.pos, plan.var, cum) if plan is not None else
               (np.full(n, -1, np.int64), np.zeros((0, 3)), np.zeros(0), cum))
        (pos, vel, quat, ba, bg, pos_cov, bias_var, status, anc_status, anc_nis, rev_status,
         rev_nis) = self._run(inp, self._smooth, *anc, rp)
        stance = used_stances(inp["zv"], status)
        self._record(inp, status, stance)
        if not (np.isfinite(pos).all() and np.isfinite(pos_cov).all()):
            bad = int(np.flatnonzero(~np.isfinite(pos).all(axis=1))[0]) if not np.isfinite(pos).all() else 0
            raise EstimationError(f"{self.name} diverged (non-finite state from sample {bad}); check units and noise settings")
        if plan is not None:
            pos, vel, quat, pos_cov = ekf_anchors.to_map(plan, pos, vel, quat, pos_cov)
            self.anchor_notes_, self.rejected_constraints_ = ekf_anchors.notes(plan, anc_status, anc_nis,
                                                                               float(self.anchor_gate))
            self.anchor_status_ = anc_status
        else:
            pos = pos - pos[0]
        if rp.labels:
            rn, rr = ekf_anchors.revisit_notes(rp, rev_status, rev_nis, float(self.anchor_gate))
            self.anchor_notes_ += rn
            self.rejected_constraints_ += rr
            self.revisit_status_ = rev_status
        name = inp["stream"].name
        sig = np.sqrt(np.maximum(bias_var, 0.0))
        extras = {
            "metric": inp["metric"],
            "zupt_status": status.astype(np.int8),
            f"accel_bias/{name}": ba,
            f"gyro_bias/{name}": bg,
            f"accel_bias_sigma/{name}": sig[:, 0:3],
            f"gyro_bias_sigma/{name}": sig[:, 3:6],
        }
        return Trajectory(
            t=inp["stream"].t, position=pos, velocity=vel, attitude=quat, stance=stance,
            position_cov=pos_cov, estimator=self.name, settings=_jsonable(self.get_params()), extras=extras,
        )

    def _run(self, inp: dict, smooth: bool, anc_idx=None, anc_pos=None, anc_var=None, anc_cum=None, revisits=None):
        """One call of the backend's ``run_filter``; returns its outputs plus the
        anchors' and the revisits' status (1 applied, 2 gated) and normalised
        innovations (``revisits``: an :class:`~footnav.estimators.ekf_anchors.RevisitPlan`,
        whose clones ``inp["P0"]`` must already carry)."""
        from footnav.estimators import ekf_anchors

        n = inp["zv"].shape[0]
        if anc_idx is None:
            anc_idx, anc_pos, anc_var, anc_cum = np.full(n, -1, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(n)
        rp = revisits if revisits is not None else ekf_anchors.RevisitPlan.none(n)
        P0 = inp["P0"] if inp["P0"].shape[0] == 15 + 3 * rp.n_clones else inp["P0"][:15, :15]
        anc_status = np.zeros(len(anc_var), np.int8)
        anc_nis = np.zeros(len(anc_var))
        rev_status = np.zeros(len(rp.var), np.int8)
        rev_nis = np.zeros(len(rp.var))
        act = np.r_[np.arange(inp["n_active"]), np.arange(15, P0.shape[0])].astype(np.int64)

        cut, max_seg = self._segment_params(inp["period"])
        args = (
            inp["gyro"], inp["accel"], inp["dt"], inp["zv"], inp["mag"], inp["mag_sched"], inp["q0"], np.ascontiguousarray(P0),
            inp["noise"], float(self.gravity), float(self.zupt_sigma) ** 2, inp["zaru"], inp["zaru_var"],
            inp["heading_ref"], inp["dip_ref"], inp["dip_tol"], inp["mag_var"],
            inp["n_active"], bool(smooth), cut, max_seg, self.position_update == "pyshoe",
            INTEGRATION_ORDERS[inp["integration"]], inp["gscale"], inp["qv_add"], inp["qa_add"], inp["gate"],
            self._gate_allow(inp["zv"], inp["period"]), self._keep_after(inp["zv"], inp["dt"]),
            np.ascontiguousarray(anc_idx, np.int64), np.ascontiguousarray(anc_pos, float),
            np.ascontiguousarray(anc_var, float),
            np.array([float(self.anchor_gate), ekf_anchors.GATE_SLACK_FLOOR_M, ekf_anchors.GATE_SLACK_PER_M, 0.0, 0.0,
                      float(self.anchor_drift) if len(anc_var) or len(rp.var) else 0.0]),
            np.ascontiguousarray(anc_cum, float), anc_status, anc_nis,
            np.ascontiguousarray(rp.at, np.int64), np.ascontiguousarray(rp.rows, np.int64),
            np.ascontiguousarray(rp.var, float), ekf_anchors.CLONE_TIE_SIGMA_M**2, rev_status, rev_nis, act,
            inp["bridge"],
        )
        if self.backend == "numba":
            from footnav.estimators.ekf_kernel import run_filter
        else:
            from footnav.estimators.ekf_reference import run_filter
        return (*run_filter(*args), anc_status, anc_nis, rev_status, rev_nis)


@dataclass
class ZuptEKFRTS(ZuptEKF):
    """:class:`ZuptEKF` followed by a full-walk RTS smoother over the error state
    (:mod:`footnav.estimators.rts` has the recursion), so heading, attitude and
    bias information flows back across stances over the whole walk.

    Extra parameters (memory and work layout only; the result is the full-walk
    smoother either way)
    ----------------
    segment_stance: s, a stance at least this long closes a segment at its last
        sample (default 0.05 s); the backward pass re-filters one segment at a
        time from a stored 15 × 15 checkpoint.
    max_segment: s, a segment is closed regardless after this long (bounds the
        buffer: 5 × 15 × 15 doubles per sample of the longest segment, 54 MB for
        30 s at 200 Hz).
    """

    name: ClassVar[str] = "ekf-rts"
    kind: ClassVar[str] = "smoother"
    presets: ClassVar[dict] = {"pyshoe": PYSHOE_PRESET}
    _smooth: ClassVar[bool] = True

    segment_stance: float = 0.05
    max_segment: float = 30.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.segment_stance >= 0 and self.max_segment > 0):
            raise ConfigError(f"{self.name}: segment_stance must be ≥ 0 and max_segment > 0 (seconds)")

    def _segment_params(self, period: float) -> tuple[int, int]:
        return max(1, int(round(self.segment_stance / period))), max(2, int(round(self.max_segment / period)))


def used_stances(zv: np.ndarray, status: np.ndarray) -> np.ndarray:
    """The stance flags an EKF reports: ``zv`` without the flagged stances whose
    every ZUPT the gate rejected (``status`` 2; sample 0 has no update, the initial
    rest still counts): :func:`~footnav.detectors.stance_pipeline.supported_stances`,
    the rule the graph applies to the stances its rejection emptied."""
    zv = np.asarray(zv, bool)
    applied = np.asarray(status) == 1
    applied[0] = bool(zv[0])
    return supported_stances(zv, applied)


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _jsonable(params: dict) -> dict:
    out = {}
    for k, v in params.items():
        if isinstance(v, dict):
            out[k] = _jsonable(v)
        elif isinstance(v, (np.floating, np.integer)):
            out[k] = v.item()
        else:
            out[k] = v
    return out


__all__ = ["ZuptEKF", "ZuptEKFRTS", "PYSHOE_PRESET", "PYSHOE_SHOE_THRESHOLD", "used_stances"]
