"""Semi-real co-located arrays: one real recording seen through several units' errors.

A real single-IMU recording (its foot dynamics, impacts, its own sensor's noise
and clipping) is treated as the ideal input ``x(τ)`` of ``M`` co-located units on
one rigid bracket. Unit ``i`` reports, at the ticks of its own clock::

    y_i(t_k) = sat( K_i x(τ_i,k) + b_i + β_i(τ_i,k) + w_i,k ),   K_i = (I + E_i)(I + S_i)

* ``S_i`` diagonal scale-factor errors, ``E_i`` off-diagonal misalignment (1-σ
  ``*_scale_sigma``, ``misalignment_sigma``), drawn per sensor type;
* ``b_i`` constant (turn-on) bias, 1-σ ``*_bias_sigma``; ``β_i`` bias instability
  (flicker, Allan floor ``*_bias_instability``,
  :func:`footnav.data.simulate.sensors.bias_process`);
* ``w_i`` white noise, per-sample σ ``*_noise`` *at ``noise_rate_hz``* (the density
  ``σ/√noise_rate_hz`` is kept at other rates);
* ``sat`` clipping at ``±range`` per axis: ``None`` takes the largest magnitude in
  the recording, so whatever the real sensor clipped stays clipped at the same
  level (the range of the real device is at least that) and a unit whose scale
  factor pushes a peak beyond it is clipped there too.

Clocks: unit ``i``'s ``k``-th sample reads the recording at fractional sample
``u = (k − o_i) / (1 + d_i)`` (offset ``o_i`` in samples, drift ``d_i`` in ppm) and
is stamped with the recording's ``k``-th stamp, so its clock runs ``o_i`` samples
ahead and ``d_i`` fast, ticking like the recording's own logger (jitter included).
Between samples the real signal is a cubic spline through the recorded samples
(exact at them: a whole-sample offset without drift reuses the recorded samples
unchanged). Samples falling outside the recording are dropped, so units cover
different stretches, as loggers started at different times do. Unit 0 must have offset 0 and drift 0: its clock is the truth's.

One unit (``degraded``, default the last) has every error term multiplied by
``degraded_factor``. All units sit at the same point (lever arm 0, identity
mounting): the recording has one point's motion only.

Truth: the recording's truth unchanged (on unit 0's time base), and per unit the
true total bias ``b_i + β_i`` at unit 0's timestamps in
``GroundTruth.extras["true_accel_bias/<stream>"]`` / ``["true_gyro_bias/<stream>"]``
(sensor frame = body frame). ``metadata["units"]`` holds each unit's error facts
(offset, drift, scale/misalignment matrices, turn-on biases, degraded flag).

The default error levels are those of issue 16 (a 1 % / 0.01 rad unit with 0.1 m/s²
and 0.01 rad/s turn-on bias and 0.05 m/s², 0.01 rad/s noise per 200-Hz sample):
large against the MicroStrain that recorded pyshoe-vicon, so that the units' own
errors, not the common real sensor's, decide each unit's accuracy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording
from footnav.data.simulate.sensors import UnitErrors, _imperfections, bias_process
from footnav.errors import ConfigError, DataError

#: issue 16's clock offsets, samples of the recording
DEFAULT_OFFSETS = (0, 37, -52, 91)
#: clock drifts, ppm (a few tens of ppm: ordinary crystal oscillators)
DEFAULT_DRIFTS = (0.0, 30.0, -20.0, 45.0)


@dataclass(frozen=True)
class SemiRealErrors:
    """Per-unit error levels of a good unit (SI; see module docstring)."""

    gyro_scale_sigma: float = 0.01
    accel_scale_sigma: float = 0.01
    misalignment_sigma: float = 0.01
    gyro_bias_sigma: float = 0.01
    accel_bias_sigma: float = 0.1
    gyro_bias_instability: float = 5e-4
    accel_bias_instability: float = 5e-3
    gyro_noise: float = 0.01
    accel_noise: float = 0.05
    noise_rate_hz: float = 200.0
    gyro_range: float | None = None
    accel_range: float | None = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None and not (isinstance(v, (int, float)) and v >= 0 and math.isfinite(v)):
                raise ConfigError(f"semi-real errors: {f.name} must be a finite number >= 0, got {v!r}")
        if self.noise_rate_hz <= 0:
            raise ConfigError("semi-real errors: noise_rate_hz must be > 0")

    def scaled(self, factor: float) -> "SemiRealErrors":
        """Every error term × ``factor`` (ranges unchanged): a degraded unit."""
        keep = ("noise_rate_hz", "gyro_range", "accel_range")
        return dataclasses.replace(self, **{f.name: getattr(self, f.name) * factor
                                            for f in dataclasses.fields(self) if f.name not in keep})


def _triad(x, tau, t_ref, scale_sigma, misalign, bias_sigma, instability, noise, full_range, rng):
    K = _imperfections(scale_sigma, misalign, rng)
    b0 = rng.normal(0.0, bias_sigma, 3)
    grid = UnitErrors()
    # one bias process over the union of the unit's instants and the reference's
    both = np.concatenate([tau, t_ref])
    order = np.argsort(both, kind="stable")
    beta = np.empty((len(both), 3))
    beta[order] = bias_process(both[order], instability, 0.0, grid, rng)
    bias = b0 + beta[: len(tau)]
    y = x @ K.T + bias + rng.normal(0.0, noise, x.shape)
    y = np.clip(y, -full_range, full_range)
    return y, b0 + beta[len(tau):], {"matrix": K.tolist(), "turn_on_bias": b0.tolist()}


def semireal_array(recording: Recording, n_units: int = 4, seed: int = 0, errors: SemiRealErrors | None = None,
                   offsets_samples=DEFAULT_OFFSETS, drift_ppm=DEFAULT_DRIFTS, degraded: int | None = -1,
                   degraded_factor: float = 5.0) -> Recording:
    """An ``n_units`` co-located array made from ``recording``'s primary stream (module
    docstring). ``degraded``: index of the poor unit (negative from the end, None:
    none). Same arguments, same array; unit 0's gyro errors are drawn before
    anything that depends on the recording's length, so one ``seed`` gives the same
    unit-0 gyro on every recording: seed per recording for independent cases."""
    errors = errors or SemiRealErrors()
    if n_units < 1:
        raise ConfigError(f"semi-real array: n_units must be >= 1, got {n_units}")
    offsets = tuple(offsets_samples)[:n_units]
    drifts = tuple(drift_ppm)[:n_units]
    if len(offsets) < n_units or len(drifts) < n_units:
        raise ConfigError(f"semi-real array: {n_units} units need {n_units} clock offsets and drifts")
    if offsets[0] != 0 or drifts[0] != 0:
        raise ConfigError("semi-real array: unit 0 carries the truth's clock (offset 0, drift 0)")
    bad = None if degraded is None else range(n_units)[degraded]
    src = recording.primary
    t = src.t
    if src.n_samples < 10 or not np.all(np.diff(t) > 0):
        raise DataError(f"semi-real array: stream {src.name!r} needs >= 10 strictly increasing samples",
                        path=recording.source.path or None)
    if not (np.all(np.isfinite(src.gyro)) and np.all(np.isfinite(src.accel))):
        raise DataError(f"semi-real array: stream {src.name!r} has non-finite samples", path=recording.source.path or None)
    from scipy.interpolate import CubicSpline

    dt = float(np.median(np.diff(t)))
    rate = 1.0 / dt
    g_range = errors.gyro_range or float(np.max(np.abs(src.gyro)))
    a_range = errors.accel_range or float(np.max(np.abs(src.accel)))
    spline = None
    n = src.n_samples
    idx = np.arange(n, dtype=float)
    rng = np.random.default_rng(seed)
    streams, units = [], []
    extras: dict[str, np.ndarray] = {}
    noise_k = math.sqrt(rate / errors.noise_rate_hz)  # same density at another rate
    for i in range(n_units):
        e = errors.scaled(degraded_factor) if i == bad else errors
        # the unit's sample k reads the recording at fractional sample u_k (the unit
        # ticks like the recording's logger, stamped with the recording's stamps)
        u = (idx - offsets[i]) / (1.0 + drifts[i] * 1e-6)
        keep = (u >= -1e-9) & (u <= n - 1 + 1e-9)
        u = u[keep]
        j = np.round(u).astype(np.int64)
        if np.allclose(u, j, rtol=0, atol=1e-9):  # whole samples: the recorded samples themselves
            xg, xa, tau = src.gyro[j], src.accel[j], t[j]
        else:
            spline = spline or CubicSpline(idx, np.hstack([src.gyro, src.accel]), axis=0)
            xs = spline(u)
            xg, xa, tau = xs[:, :3], xs[:, 3:], np.interp(u, idx, t)
        gy, bg_ref, fg = _triad(xg, tau, t, e.gyro_scale_sigma, e.misalignment_sigma, e.gyro_bias_sigma,
                                e.gyro_bias_instability, e.gyro_noise * noise_k, g_range, rng)
        ac, ba_ref, fa = _triad(xa, tau, t, e.accel_scale_sigma, e.misalignment_sigma, e.accel_bias_sigma,
                                e.accel_bias_instability, e.accel_noise * noise_k, a_range, rng)
        name = f"imu{i}"
        streams.append(ImuStream(name=name, t=t[keep], gyro=gy, accel=ac, placement=src.placement,
                                 nominal_rate_hz=src.nominal_rate_hz))
        extras[f"true_accel_bias/{name}"] = ba_ref
        extras[f"true_gyro_bias/{name}"] = bg_ref
        units.append({"name": name, "offset_samples": int(offsets[i]), "offset_s": float(offsets[i] * dt),
                      "drift_ppm": float(drifts[i]), "degraded": i == bad, "gyro": fg, "accel": fa})
    truth = recording.truth or GroundTruth()
    truth = dataclasses.replace(truth, extras={**dict(truth.extras), **extras})
    meta = dict(recording.metadata)
    meta["units"] = units
    meta["semireal"] = {"source_stream": src.name, "seed": int(seed), "gyro_range": g_range, "accel_range": a_range,
                        "errors": dataclasses.asdict(errors), "degraded_factor": float(degraded_factor)}
    return dataclasses.replace(recording, streams=tuple(streams), truth=truth, metadata=meta)


__all__ = ["DEFAULT_DRIFTS", "DEFAULT_OFFSETS", "SemiRealErrors", "semireal_array"]
