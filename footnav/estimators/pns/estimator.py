"""The thesis baseline: the complementary-filter personal navigation system (PNS).

C. C. Johnson, "A personal inertial-navigation system based on multiple
distributed, nine-degrees-of-freedom, inertial measurement units", M.S. thesis,
NPS 2016, after J. Calusdian's PNS (2010) and Yun's FQA.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from footnav.data.model import Recording, Trajectory, intervals
from footnav.data.validation.timing import LONG_GAP_S, bridged_time, find_gaps
from footnav.detectors.angular_rate import AngularRateDetector, angular_rate_metric, hysteresis
from footnav.detectors.base import ZeroVelocityDetector
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator
from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording
from footnav.estimators.pns.complementary import BLENDS, RATE_PRODUCTS, attitude_loop
from footnav.estimators.pns.fqa import ORDERS, fqa, level_field_direction
from footnav.estimators.pns.presets import PRESETS
from footnav.estimators.pns.zupt import integrate_position, nav_acceleration, zupt_velocity
from footnav.sensors import check_gravity

CF_METRICS = ("xy", "xyz", "detector")


#: timestamp gaps longer than this (s) are bridged, not integrated across: the motion
#: in a gap is unknown, and integrating a 1e6 s gap moves the foot by ~1e6 m
BRIDGE_GAP_S = LONG_GAP_S


@dataclass
class PNS(Estimator):
    """Complementary-filter PNS: angular-rate gait phase, FQA + gyro attitude with
    adaptive gains, per-swing linear ZUPT (Johnson 2016, §III.B; Calusdian 2010).

    Units: SI (gyro rad/s, specific force m/s², NED); the magnetometer in any unit
    (only its direction is used).

    Pipeline per recording (primary stream):

    1. Gait phase: ``detector`` (default the thesis's
       :class:`~footnav.detectors.angular_rate.AngularRateDetector`, metric 3.14,
       threshold 0.35, N = 5) → stance flags.
    2. Attitude (:mod:`.complementary`): start from the FQA of the mean sample of
       the first stance; propagate with the gyro (3.11); blend towards the FQA
       (:mod:`.fqa`) with gain ``k_s`` where the complementary-filter metric
       (``cf_metric``, see below) is below ``cf_threshold``, else ``k_d``.
    3. ``a_n = R(q) f + (0, 0, gravity)``, trapezoidal integration, per-swing
       linear drift removal with a window starting ``samples_to_save`` samples
       before the detected swing onset, zero velocity in stance (:mod:`.zupt`).
    4. Positions (and velocities) multiplied by ``scale`` (path-length scale
       factor); with ``fit_path_length`` and a known ``truth.path_length_m`` the
       factor is instead chosen so the step-plot path has that length.

    Parameters
    ----------
    detector: zero-velocity detector (any :class:`ZeroVelocityDetector`).
    desaturation: restore gyro peaks clipped at the sensor's range before
        estimating (:class:`~footnav.preprocessing.GyroDesaturation`; ``true`` or
        a dict of its settings from the command line); None (default) off.
    cf_threshold: complementary-filter angular-rate threshold, in ``cf_metric``'s
        unit.
    cf_metric: metric compared with ``cf_threshold``: ``"xy"`` (3.13, rad/s; the
        thesis says the squared 3-D metric (3.14) "is used in gait-phase detection
        only"), ``"xyz"`` (3.14, (rad/s)²) or ``"detector"`` (the detector's own
        statistic). Interpretation.
    cf_n_consecutive: hysteresis of the complementary-filter flag (samples on the
        other side of ``cf_threshold`` to switch gain); None → the detector's
        ``n_consecutive`` (1 for detectors without one), 1 → per-sample switching.
        Interpretation: without it, the brief zero crossings of the rate in
        mid-swing would apply the stance gain to a moving foot.
    k_s, k_d: stance and swing gains of the blend.
    blend: ``"ode"`` (k in 1/s: each sample moves ``k·dt`` of the way to the FQA) or
        ``"per-sample"`` (k is the per-sample weight of the FQA). Interpretation.
    rate_product: ``"right"`` (``q ⊗ (0, ω)``, body rates on a body → NED
        quaternion) or ``"left"`` ((3.12) as printed). Interpretation.
    fqa_order: ``"yun"`` (``q_yaw ⊗ q_pitch ⊗ q_roll``, verified against ahrs) or
        ``"printed"`` ((3.2) as printed).
    use_magnetometer: use the magnetometer for heading when the stream has one.
        Without one (or with False) the **yaw-free variant** runs: the FQA only
        corrects roll and pitch, the heading comes from the gyro alone and drifts
        with its bias; the start heading is 0.
    declination: None → heading reference is the horizontal field direction of
        the first stance, so the start heading is 0 (trajectory axes: x along the
        initial heading); a number (rad, east positive) → reference is magnetic
        north rotated by it, so headings are relative to true north.
    samples_to_save: correction-window lead before each detected swing onset.
    gravity: local gravity, m/s².
    scale, fit_path_length: path-length scale factor (see 4.).
    """

    name: ClassVar[str] = "pns"
    presets: ClassVar[dict[str, dict[str, Any]]] = PRESETS
    supports_arrays: ClassVar[bool] = False

    detector: ZeroVelocityDetector = field(default_factory=AngularRateDetector)
    desaturation: GyroDesaturation | None = None
    cf_threshold: float = 0.35
    cf_metric: str = "xy"
    cf_n_consecutive: int | None = None
    k_s: float = 1.0
    k_d: float = 0.00075
    blend: str = "ode"
    rate_product: str = "right"
    fqa_order: str = "yun"
    use_magnetometer: bool = True
    declination: float | None = None
    samples_to_save: int = 20
    gravity: float = 9.80665
    scale: float = 1.0
    fit_path_length: bool = False

    def __post_init__(self) -> None:
        self.desaturation = as_desaturation(self.desaturation, self.name)
        if not isinstance(self.detector, ZeroVelocityDetector):
            raise ConfigError(f"detector must be a zero-velocity detector, got {self.detector!r}")
        for name, options in (("cf_metric", CF_METRICS), ("blend", tuple(BLENDS)),
                              ("rate_product", tuple(RATE_PRODUCTS)), ("fqa_order", tuple(ORDERS))):
            if getattr(self, name) not in options:
                raise ConfigError(f"pns setting {name} must be one of {options}, got {getattr(self, name)!r}")
        for name in ("cf_threshold", "k_s", "k_d", "gravity", "scale"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not np.isfinite(val):
                raise ConfigError(f"pns setting {name} must be a finite number, got {val!r}")
            setattr(self, name, float(val))
        if self.k_s < 0 or self.k_d < 0:
            raise ConfigError(f"pns gains must be ≥ 0, got k_s={self.k_s}, k_d={self.k_d}")
        if not 1e-3 <= self.scale <= 1e3:  # a path-length factor: a sign would mirror the walk
            raise ConfigError(f"pns scale must be a path-length factor between 0.001 and 1000, got {self.scale!r}")
        if self.cf_threshold <= 0:
            raise ConfigError(f"pns setting cf_threshold must be positive, got {self.cf_threshold!r}")
        check_gravity("pns", self.gravity)
        if isinstance(self.samples_to_save, bool) or int(self.samples_to_save) != self.samples_to_save or self.samples_to_save < 0:
            raise ConfigError(f"pns samples_to_save must be an integer ≥ 0, got {self.samples_to_save!r}")
        self.samples_to_save = int(self.samples_to_save)
        if self.cf_n_consecutive is not None:
            if isinstance(self.cf_n_consecutive, bool) or int(self.cf_n_consecutive) != self.cf_n_consecutive or self.cf_n_consecutive < 1:
                raise ConfigError(f"pns cf_n_consecutive must be a positive integer or null, got {self.cf_n_consecutive!r}")
            self.cf_n_consecutive = int(self.cf_n_consecutive)
        if self.declination is not None:
            if isinstance(self.declination, bool) or not isinstance(self.declination, (int, float)):
                raise ConfigError(f"pns declination must be a number (rad) or null, got {self.declination!r}")
            self.declination = float(self.declination)
        for name in ("use_magnetometer", "fit_path_length"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"pns setting {name} must be true or false, got {getattr(self, name)!r}")

    # ------------------------------------------------------------------ helpers
    def _cf_metric(self, gyro: np.ndarray, det_metric: np.ndarray) -> np.ndarray:
        if self.cf_metric == "detector":
            return det_metric
        return angular_rate_metric(gyro, self.cf_metric)

    @staticmethod
    def _check(rec: Recording):
        s = rec.primary
        where = rec.source.path or None
        if s.n_samples < 2:
            raise DataError(f"stream {s.name!r} has {s.n_samples} samples; the PNS needs at least 2", path=where)
        dt = np.diff(s.t)
        if np.any(dt <= 0) or not np.all(np.isfinite(dt)):
            k = int(np.flatnonzero(~(dt > 0))[0]) + 1
            raise DataError(f"stream {s.name!r}: timestamps not strictly increasing", path=where, sample=k)
        for label, arr in (("accel", s.accel), ("gyro", s.gyro)) + ((("mag", s.mag),) if s.mag is not None else ()):
            if np.isfinite(np.add.reduce(arr, axis=None)):
                continue  # fast path: a NaN or inf anywhere makes the sum non-finite
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise DataError(f"stream {s.name!r}: {label} is not finite", path=where, sample=int(np.flatnonzero(bad)[0]))
        return s

    # --------------------------------------------------------------- interface
    def estimate(self, recording: Recording) -> Trajectory:
        recording = desaturate_recording(recording, self.desaturation)
        s = self._check(recording)
        det = self.detector.prepare(recording)
        metric = np.asarray(det.statistic(s), dtype=float)
        if isinstance(det, AngularRateDetector):
            stance = hysteresis(metric < det.threshold, det.n_consecutive)  # = det.detect(s), metric once
        else:
            stance = np.asarray(det.detect(s), dtype=bool)
        if not stance.any():
            raise EstimationError(
                f"{recording.name}: no stance detected by {getattr(det, 'name', type(det).__name__)!r} "
                f"(threshold {getattr(det, 'threshold', '?')}); raise the threshold or check the gyro units"
            )
        t_out = np.ascontiguousarray(s.t, dtype=float)
        self.gaps_ = find_gaps(t_out, s.nominal_rate_hz, min_dt=BRIDGE_GAP_S)
        t = bridged_time(t_out, self.gaps_)
        gyro = np.ascontiguousarray(s.gyro, dtype=float)
        accel = np.ascontiguousarray(s.accel, dtype=float)
        use_mag = bool(self.use_magnetometer and s.mag is not None)
        mag = np.ascontiguousarray(s.mag, dtype=float) if use_mag else accel

        first = intervals(stance)[0]
        self.first_stance_s_ = float(t_out[first[0]] - t_out[0])
        f0 = accel[first[0]:first[1]].mean(axis=0)
        if use_mag:
            m0 = mag[first[0]:first[1]].mean(axis=0)
            if self.declination is None:
                nx, ny = level_field_direction(f0[0], f0[1], f0[2], m0[0], m0[1], m0[2])
            else:
                nx, ny = float(np.cos(self.declination)), float(np.sin(self.declination))
            q0 = fqa(f0, m0, (nx, ny), self.fqa_order)[0]
        else:
            nx, ny = 1.0, 0.0
            q0 = fqa(f0, None, (nx, ny), self.fqa_order)[0]

        n_cf = self.cf_n_consecutive or int(getattr(det, "n_consecutive", 1))
        cf_stance = hysteresis(self._cf_metric(gyro, metric) < self.cf_threshold, n_cf)
        # the method starts at rest: from the first stance, whose attitude q0 is; a
        # recording that starts in motion holds its samples before it at the start
        a = int(first[0])
        q = attitude_loop(t[a:], gyro[a:], accel[a:], mag[a:], use_mag, nx, ny, cf_stance[a:], self.k_s, self.k_d,
                          q0, BLENDS[self.blend], RATE_PRODUCTS[self.rate_product], ORDERS[self.fqa_order])
        acc_n = nav_acceleration(q, accel[a:], self.gravity)
        vel = zupt_velocity(t[a:], acc_n, stance[a:], self.samples_to_save)
        pos = integrate_position(t[a:], vel)
        if a:
            q = np.concatenate([np.tile(q[:1], (a, 1)), q])
            vel = np.concatenate([np.zeros((a, 3)), vel])
            pos = np.concatenate([np.zeros((a, 3)), pos])
        scale = self.scale
        t = t_out  # the trajectory keeps the recording's own timestamps
        traj = self._trajectory(t, pos, vel, q, stance, metric, scale)
        if self.fit_path_length:
            known = recording.truth.path_length_m if recording.truth is not None else None
            if known is None:
                raise ConfigError(f"{recording.name}: fit_path_length needs the recording's known path length (truth.path_length_m)")
            est = traj.path_length()
            if est <= 0:
                raise EstimationError(f"{recording.name}: estimated path length is 0; cannot fit a scale factor")
            traj = self._trajectory(t, pos, vel, q, stance, metric, known / est)
        return traj

    def notes(self) -> list[str]:
        out = []
        late = getattr(self, "first_stance_s_", 0.0)
        if late > 0:
            out.append(f"the recording starts in motion: the path starts at the first stance ({late:.2f} s), where "
                       "the initial attitude is taken, and the samples before it are held there (the method "
                       "starts at rest)")
        gaps = getattr(self, "gaps_", [])
        if not gaps:
            return out
        worst = max(gaps, key=lambda g: g.dt)
        return out + [f"bridged {len(gaps)} timestamp gap(s) longer than {BRIDGE_GAP_S:g} s (longest {worst.dt:.3g} s "
                f"before sample {worst.sample}, t={worst.t:.3f} s): the motion in a gap is unknown, the trajectory "
                "joins its two ends instead of integrating across it"]

    def _trajectory(self, t, pos, vel, q, stance, metric, scale) -> Trajectory:
        settings = self.get_params()
        settings["applied_scale"] = float(scale)
        if scale != 1.0:
            pos, vel = pos * scale, vel * scale
        return Trajectory(t=t, position=pos, velocity=vel, attitude=q, stance=stance,
                          estimator=self.name, settings=settings, extras={"metric": metric})

    def plot_names(self, recording_name: str) -> list[str]:
        return [f"{recording_name}_pns_steps.png", f"{recording_name}_pns_gait.png"]

    def plots(self, recording: Recording, trajectory: Trajectory, outdir, force: bool = False) -> list[Path]:
        """Step-plot (thesis Figs. 24-31) and gait-phase plot (Figs. 17-18) as PNG
        files ``<recording>_pns_steps.png`` and ``<recording>_pns_gait.png``."""
        from footnav.estimators.pns.plots import gait_phase_plot, step_plot

        outdir = Path(outdir)
        stem = recording.name
        steps_name, gait_name = self.plot_names(stem)
        det = self.detector
        thr = getattr(det, "threshold", None)
        metric = trajectory.extras.get("metric")
        paths = [step_plot(trajectory, outdir / steps_name, title=f"PNS step-plot: {stem}",
                           closed_loop=bool(recording.truth and recording.truth.closed_loop), force=force)]
        if metric is not None:
            paths.append(gait_phase_plot(trajectory.t, metric, trajectory.stance, thr,
                                         outdir / gait_name,
                                         title=f"Gait phase: {stem} ({getattr(det, 'name', '')})",
                                         ylabel=_metric_label(det), force=force))
        return paths


def _metric_label(det) -> str:
    if isinstance(det, AngularRateDetector):
        return "w_xyz (rad/s)² (3.14)" if det.metric == "xyz" else "w_xy rad/s (3.13)"
    return f"{getattr(det, 'name', 'detector')} statistic"
