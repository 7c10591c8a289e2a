"""Synthetic foot-mounted IMU recordings with truth: gait, scenarios, sensor error
models and co-located arrays.

:func:`simulate` builds a :class:`~footnav.data.model.Recording` with one stream per
unit. Everything is drawn from one seeded :class:`numpy.random.Generator`, so the
same arguments give the same recording.

Time bases: unit 0 (the primary stream, ``imu0``) defines the truth clock (offset 0,
drift 0). Every other unit has its own logger: a clock ``t_unit = (1 + d) t + o``
with offset ``o`` uniform in ±``clock_offset_max_s`` and drift ``d`` uniform in
±``clock_drift_max_ppm``, its own sample-rate behaviour (:class:`SampleTiming`) and
start/stop delays of up to one second. With ``synchronous=True`` all units share
unit 0's sample instants and clock (one logger for the whole bracket).

Truth (:class:`~footnav.data.model.GroundTruth`): the primary sensor's NED position
at every primary sample, zero-velocity labels ``"truth"`` (foot flat and still),
``closed_loop`` and ``path_length_m`` of the scenario, step events (stance
intervals). ``recording.metadata["units"]`` holds the per-unit truth: clock offset
(s) and drift (ppm), true mounting and lever arm, turn-on biases, bias means,
scale-factor/misalignment matrices, hard/soft iron, whether the unit is degraded;
``truth.extras["true_accel_bias/imuK"]`` / ``["true_gyro_bias/imuK"]`` each unit's
bias ``b(t)`` (turn-on + instability + random walk, sensor frame) at the primary's
samples.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, step_events_from_flags
from footnav.data.simulate.array import Bracket, default_bracket
from footnav.data.simulate.gait import FootMotion, Gait, ideal_imu, interval_imu
from footnav.data.simulate.scenarios import SCENARIOS, Path, scenario_path
from footnav.data.simulate.sensors import (
    MagneticEnvironment,
    SampleTiming,
    UnitErrors,
    corrupt_mag,
    corrupt_triad,
    indoor_environment,
)
from footnav.data.validation.timing import MAX_RATE_HZ, MIN_RATE_HZ
from footnav.errors import ConfigError
from footnav.rotations import quat_multiply, quat_to_matrix
from footnav.sensors import ImuNoiseModel, sensor_model

__all__ = [
    "Bracket",
    "FootMotion",
    "Gait",
    "MagneticEnvironment",
    "Path",
    "SCENARIOS",
    "SampleTiming",
    "UnitErrors",
    "ideal_imu",
    "interval_imu",
    "simulate",
]


def simulate(
    scenario: str | Path = "track",
    n_imus: int = 1,
    bracket: str | Bracket | None = None,
    degraded: int = 0,
    seed: int = 0,
    *,
    sensor: str | ImuNoiseModel = "yei-3space",
    gait: Gait | None = None,
    errors: UnitErrors | None = None,
    timing: SampleTiming | None = SampleTiming(),
    rate_hz: float = 100.0,
    synchronous: bool = False,
    clock_offset_max_s: float = 2.0,
    clock_drift_max_ppm: float = 200.0,
    degraded_factor: float = 5.0,
    ideal: bool = False,
    duration_s: float | None = None,
    magnetic: MagneticEnvironment | None = None,
    laps: int = 1,
    sampling: str = "point",
) -> Recording:
    """Simulate ``n_imus`` units on one bracket walking ``scenario``.

    Parameters
    ----------
    scenario: ``"track"``, ``"corridor"``, ``"stairs"``, ``"static"`` or a :class:`Path`.
    n_imus: number of units; ``bracket``: layout name (``"2x1"``, ``"2x2"``) or a
        :class:`Bracket` (default: the smallest layout that holds them).
    degraded: how many units (the last ones) are of degraded quality: noise, bias
        terms, scale-factor, non-linearity and misalignment × ``degraded_factor``.
    seed: seed of the random generator.
    sensor: noise model name in :data:`footnav.sensors.SENSOR_MODELS` or a model.
    gait, errors: :class:`Gait`, :class:`UnitErrors` (defaults: YEI-like unit).
    timing: sample timing of each logger; ``None`` samples uniformly at ``rate_hz``.
    synchronous: all units sampled at unit 0's instants on one clock.
    ideal: no sensor errors at all (exact specific force, rate, field).
    duration_s: length of a ``"static"`` recording, s (at least 1; other scenarios
        last as long as their path takes, so passing it for them is an error).
    rate_hz: with ``timing=None``, within the plausible IMU rates of
        :mod:`footnav.data.validation.timing`.
    magnetic: magnetic environment (default: clean outdoors, dipoles indoors).
    laps: walk a closed level scenario this many times; the truth's ``lap_times``
        are the middles of the stances on the start point (first: the start).
    sampling: ``"point"`` (default: rate and specific force at each stamp, the
        data every test was written against) or ``"interval"``: each sample the
        mean over its own interval ``(t_{k-1}, t_k]`` (:func:`interval_imu`; the
        first over the interval of the same length before ``t_0``), what an IMU
        that integrates internally delivers; the streams' ``sampling`` says which.
        Sensor errors apply to either alike; the magnetometer stays a point sample.
    """
    if sampling not in ("point", "interval"):
        raise ConfigError(f"sampling must be 'point' or 'interval', got {sampling!r}")
    if n_imus < 1:
        raise ConfigError(f"n_imus must be at least 1, got {n_imus}")
    path = scenario if isinstance(scenario, Path) else scenario_path(scenario)
    if timing is None and not (isinstance(rate_hz, (int, float)) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        raise ConfigError(f"rate must be a sample rate between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, got {rate_hz!r}")
    if duration_s is not None:
        if path.name != "static":
            raise ConfigError(f"duration applies to the static scenario only; the {path.name!r} scenario lasts "
                              f"as long as its {path.length:.1f} m path takes to walk")
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s >= 1.0):
            raise ConfigError(f"duration must be at least 1 s, got {duration_s!r}")
    if not 0 <= degraded <= n_imus:
        raise ConfigError(f"degraded must be between 0 and n_imus={n_imus}, got {degraded}")
    rng = np.random.default_rng(seed)
    path = path.repeated(laps)
    gait = gait or Gait()
    if path.name == "static":
        gait = dataclasses.replace(gait, static_start_s=float(duration_s or 600.0), static_end_s=0.0)
    model = sensor if isinstance(sensor, ImuNoiseModel) else sensor_model(sensor)
    errors = errors or UnitErrors()
    if bracket is None or isinstance(bracket, str):
        bracket = default_bracket(n_imus, bracket)
    motion = FootMotion(path, gait, rng)  # first draw: the walk depends on the seed only
    geometry = bracket.units(n_imus, rng)
    if magnetic is None:
        magnetic = indoor_environment(path, rng) if path.indoor else MagneticEnvironment()
    total = motion.duration

    streams, units = [], []
    t_primary = None
    true_bias: dict[str, np.ndarray] = {}
    for i, geo in enumerate(geometry):
        is_bad = i >= n_imus - degraded
        if i == 0 or synchronous:
            offset, drift, delay_a, delay_b = 0.0, 0.0, 0.0, 0.0
        else:
            offset = float(rng.uniform(-clock_offset_max_s, clock_offset_max_s))
            drift = float(rng.uniform(-clock_drift_max_ppm, clock_drift_max_ppm)) * 1e-6
            delay_a, delay_b = rng.uniform(0.0, 1.0, 2)
        if synchronous and t_primary is not None:
            t_unit = t_primary
        elif timing is None:
            t_unit = np.arange((1 + drift) * delay_a + offset, (1 + drift) * (total - delay_b) + offset, 1.0 / rate_hz)
        else:
            t_unit = timing.timestamps((1 + drift) * delay_a + offset, (1 + drift) * (total - delay_b) + offset, rng)
        t_true = (t_unit - offset) / (1 + drift)
        if i == 0:
            t_primary = t_unit
        ideal_body = ideal_imu(motion, t_true, geo["lever_arm"])
        if sampling == "interval":
            h = np.diff(t_true)
            t_prev = np.concatenate([[t_true[0] - (h[0] if len(h) else 1.0 / rate_hz)], t_true[:-1]])
            ideal_body.update(interval_imu(motion, t_true, t_prev, geo["lever_arm"]))
        R_m = quat_to_matrix(geo["mounting_true"])  # sensor → body
        gyro = ideal_body["gyro"] @ R_m  # R_mᵀ ω_b, row-wise
        accel = ideal_body["accel"] @ R_m
        q_ns = quat_multiply(ideal_body["quat"], geo["mounting_true"])
        field_n = magnetic.field(ideal_body["position"])
        mag = np.einsum("nji,nj->ni", quat_to_matrix(q_ns), field_n)
        facts: dict[str, Any] = {}
        if not ideal:
            m = model.scaled(degraded_factor) if is_bad else model
            e = errors.scaled(degraded_factor) if is_bad else errors
            gyro, facts["gyro"], bg = corrupt_triad(
                gyro, t_true, m.gyro_arw, m.gyro_bias_instability, m.gyro_bias_rw, m.gyro_bias_sigma,
                e.gyro_scale_sigma, e.misalignment_sigma, e.gyro_nonlinearity, e.gyro_range, e.gyro_lsb, e, rng, True)
            accel, facts["accel"], ba = corrupt_triad(
                accel, t_true, m.accel_vrw, m.accel_bias_instability, m.accel_bias_rw, m.accel_bias_sigma,
                e.accel_scale_sigma, e.misalignment_sigma, e.accel_nonlinearity, e.accel_range, e.accel_lsb, e, rng, True)
            # per-unit true biases on the primary's (= true) time base, sensor frame
            true_bias[f"true_gyro_bias/imu{i}"] = np.stack([np.interp(t_primary, t_true, bg[:, k]) for k in range(3)], 1)
            true_bias[f"true_accel_bias/imu{i}"] = np.stack([np.interp(t_primary, t_true, ba[:, k]) for k in range(3)], 1)
            mag, facts["mag"] = corrupt_mag(mag, e, rng)
        name = f"imu{i}"
        streams.append(ImuStream(
            name=name, t=t_unit, gyro=gyro, accel=accel, mag=mag, mag_unit="gauss", placement="right_foot",
            mounting=geo["mounting"], lever_arm=geo["lever_arm"],
            nominal_rate_hz=None if timing is None else float(np.mean(timing.rates_hz)), sampling=sampling,
        ))
        units.append({
            "name": name, "degraded": bool(is_bad), "clock_offset_s": offset, "clock_drift_ppm": drift * 1e6,
            "start_delay_s": float(delay_a), "stop_early_s": float(delay_b),
            "mounting_true": geo["mounting_true"].tolist(), "mounting_nominal": geo["mounting"].tolist(),
            "lever_arm": geo["lever_arm"].tolist(), "noise_model": dataclasses.asdict(model.scaled(degraded_factor) if is_bad else model),
            **facts,
        })
        if i == 0:
            truth_pos = ideal_body["position"]
            still = motion.still(t_true)

    truth = GroundTruth(
        position_t=t_primary, position=truth_pos, closed_loop=path.closed,
        path_length_m=float(path.length), zero_velocity={"truth": still},
        step_events=step_events_from_flags(still), frame="simulation-ned", extras=true_bias,
        lap_times=_lap_times(motion, path),
    )
    meta = {
        "simulated": True, "scenario": path.name, "seed": int(seed), "n_imus": int(n_imus),
        "bracket": bracket.layout, "sensor": model.name, "ideal": bool(ideal), "synchronous": bool(synchronous),
        "gait": dataclasses.asdict(gait), "sampling": sampling, "n_strides": int(len(motion.stride_start)), "units": units,
    }
    src = SourceInfo(path=f"simulated:{path.name}:seed{seed}", format="simulated", licence="generated by footnav",
                     attribution="footnav simulator")
    return Recording(streams=tuple(streams), truth=truth, source=src, metadata=meta)


def _lap_times(motion: FootMotion, path: Path) -> np.ndarray | None:
    """(laps + 1,) true times (s) of the stances on the lap start point: the middle
    of the flat phase of each stride that starts there, the last after the walk."""
    if path.lap_length <= 0:
        return None
    ff = motion.footfalls
    laps = int(round(path.length / path.lap_length))
    flat = motion.gait.flat_fraction
    out = []
    for j in range(laps + 1):
        k = int(np.argmin(np.abs(ff - j * path.lap_length)))
        if k < len(motion.stride_start):
            out.append(motion.stride_start[k] + 0.5 * flat * motion.stride_period[k])
        else:  # the final stance, after the last stride
            end = motion.stride_start[-1] + motion.stride_period[-1]
            out.append(0.5 * (end + motion.duration) if motion.duration > end else end)
    return np.array(out)
