"""Timestamps and sample values: monotonic time, duplicates, gaps and rate drops,
NaN/inf, and resampling onto a uniform grid."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from footnav.data.model import ImuStream, Recording, intervals
from footnav.errors import DataError


def check_finite(values: np.ndarray, what: str, path=None, columns: list[str] | None = None) -> None:
    """Raise :class:`DataError` at the first NaN/inf of ``values`` (N, k)."""
    values = np.asarray(values)
    bad = ~np.isfinite(values)
    if bad.any():
        flat = np.flatnonzero(bad.reshape(len(values), -1).any(axis=1))
        i = int(flat[0])
        col = None
        if values.ndim == 2:
            j = int(np.flatnonzero(bad[i])[0])
            col = columns[j] if columns is not None and j < len(columns) else f"{what}[{j}]"
        raise DataError(
            f"{what} is {values[i].tolist() if values.ndim == 1 else values[i][j]} "
            f"({len(flat)} non-finite samples in all)",
            path=path,
            sample=i,
            column=col,
        )



#: m/s²: beyond any accelerometer a foot wears (the widest MEMS ranges are ±400 g);
#: a larger reading is a corrupt sample, which would otherwise throw the walk away
MAX_ACCEL = 4000.0
#: rad/s: beyond any gyro's range (the widest MEMS gyros read ±6000 °/s ≈ 105 rad/s)
MAX_GYRO = 150.0


def check_range(values: np.ndarray, limit: float, what: str, unit: str, path=None,
                columns: list[str] | None = None) -> None:
    """Raise :class:`DataError` at the first component of ``values`` (N, k) beyond
    ±``limit``: a value no sensor of the kind can read (a corrupt sample)."""
    values = np.asarray(values)
    bad = np.abs(values) > limit
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        i = int(rows[0])
        j = int(np.flatnonzero(bad[i])[0])
        col = columns[j] if columns is not None and j < len(columns) else f"{what}[{j}]"
        raise DataError(f"{what} is {values[i, j]:.6g} {unit}, beyond any such sensor's range (±{limit:g} {unit}): "
                        f"a corrupt sample? ({len(rows)} such samples in all)", path=path, sample=i, column=col)


#: a magnetometer sample this many times the stream's median field is corrupt: indoor
#: disturbances reach a few times Earth's field, not a thousand (unit-free, as the
#: magnetometer's unit varies)
MAX_MAG_RATIO = 1000.0


def check_mag_range(mag: np.ndarray, what: str, path=None) -> None:
    """Raise :class:`DataError` at the first sample whose field magnitude exceeds
    :data:`MAX_MAG_RATIO` × the median magnitude (a corrupt sample)."""
    norm = np.linalg.norm(np.asarray(mag, float), axis=1)
    med = float(np.median(norm)) if len(norm) else 0.0
    if med <= 0:
        return
    bad = np.flatnonzero(norm > MAX_MAG_RATIO * med)
    if len(bad):
        i = int(bad[0])
        raise DataError(f"{what} magnitude {norm[i]:.6g} is {norm[i] / med:.3g}× the stream's median "
                        f"{med:.3g}: a corrupt sample? ({len(bad)} such samples in all)", path=path, sample=i)


def check_timestamps(t: np.ndarray, path=None, first_line: int | None = None) -> None:
    """Timestamps must be finite and strictly increasing; :class:`DataError` names
    the first offending sample (and its text line when ``first_line`` is given:
    the file line of sample 0)."""
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 2:
        raise DataError(f"only {len(t)} sample(s); a recording needs at least 2", path=path)
    check_finite(t, "timestamp", path)
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        kind = "duplicate" if dt[bad[0]] == 0 else "decreasing"
        n_dup = int(np.count_nonzero(dt == 0))
        n_dec = int(np.count_nonzero(dt < 0))
        raise DataError(
            f"{kind} timestamp {float(t[i])!r} after {float(t[i - 1])!r} ({n_dup} duplicate, {n_dec} decreasing in all)",
            path=path,
            sample=i,
            line=None if first_line is None else first_line + i,
        )



def merge_duplicate_times(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Merge rows with equal timestamps into their mean (a documented policy for
    loggers that repeat samples).

    Returns (t_unique, merged values, rows removed, groups whose rows differed).
    ``t`` must be non-decreasing.
    """
    new = np.concatenate([[True], np.diff(t) != 0])
    if new.all():
        return t, values, 0, 0
    group = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    counts = np.diff(np.append(starts, len(t)))
    merged = np.add.reduceat(values, starts, axis=0) / counts[:, None]
    differ = np.any(values != values[starts][group], axis=1)
    return t[starts], merged, int(len(t) - len(starts)), int(len(np.unique(group[differ])))



#: plausible median sample rates of a body-worn IMU, Hz: outside them the time
#: column is almost surely in another unit (ms read as s gives 1000x too slow)
MIN_RATE_HZ = 5.0
MAX_RATE_HZ = 50_000.0

#: an interval longer than this many nominal (or median) periods is a gap
GAP_PERIODS = 1.75
#: a gap longer than this (s) must not be integrated across: estimators bridge it
#: (with a note) and ``footnav run`` warns; 0.25 s, a quarter stride, leaves the
#: ordinary dropped samples of the datasets (tens of ms) integrated as before
LONG_GAP_S = 0.25
#: s; a gap longer than this is joined, not integrated across: no foot-mounted IMU
#: dead-reckons a second of unseen motion usefully, and a longer step would turn the
#: residual acceleration into an invented displacement (the EKF and the graph)
JOIN_GAP_S = 1.0


@dataclasses.dataclass(frozen=True)
class Gap:
    """A timestamp gap: samples ``sample - 1`` and ``sample`` are ``dt`` s apart
    (``t`` is the time of ``sample``, the first sample after the gap)."""

    sample: int
    t: float
    dt: float

    def as_dict(self) -> dict:
        return {"sample": self.sample, "t": self.t, "dt": self.dt}


def find_gaps(t: np.ndarray, nominal_rate_hz: float | None = None, min_dt: float = 0.0) -> list[Gap]:
    """Every interval of ``t`` longer than :data:`GAP_PERIODS` periods (the nominal
    period if given, else the median, whichever is longer) and than ``min_dt`` s,
    in order. This is the one gap definition: ``info``, the warnings and the
    estimators (which must bridge or refuse them, never integrate across) use it."""
    t = np.asarray(t, float)
    if len(t) < 2:
        return []
    dt = np.diff(t)
    med = float(np.median(dt))
    period = 1.0 / nominal_rate_hz if nominal_rate_hz else med
    idx = np.flatnonzero((dt > GAP_PERIODS * max(period, med)) & (dt > min_dt))
    return [Gap(int(i + 1), float(t[i + 1]), float(dt[i])) for i in idx]


def bridged_time(t: np.ndarray, gaps, step: float | None = None) -> np.ndarray:
    """``t`` with the interval of every gap in ``gaps`` (:class:`Gap`) shortened to
    ``step`` s (None: the median sample period): the integration clock, on which the
    samples after a gap follow those before it after ``step``."""
    t = np.asarray(t, float)
    if not gaps:
        return t
    dt = np.diff(t)
    step = float(np.median(dt)) if step is None else float(step)
    for g in gaps:
        dt[g.sample - 1] = step
    return t[0] + np.concatenate([[0.0], np.cumsum(dt)])


def recording_gaps(rec: Recording, min_dt: float = 0.0) -> list[Gap]:
    """:func:`find_gaps` of the recording's primary stream (the one whose sample
    indices trajectories and truth use)."""
    s = rec.primary
    return find_gaps(s.t, s.nominal_rate_hz, min_dt)


def check_rate(stream: ImuStream, path=None) -> None:
    """:class:`DataError` when the median sample rate is outside
    [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`]: the time column is in another
    unit than it was read in (the hint says which)."""
    rate = stream.measured_rate_hz
    if not np.isfinite(rate):
        return
    where = f"stream {stream.name!r}"
    if rate < MIN_RATE_HZ:
        hint = ("timestamps in milliseconds read as seconds? (generic-csv: --format 'generic-csv?units=t=ms')"
                if 1000 * rate >= MIN_RATE_HZ else "timestamps in the wrong unit?")
        raise DataError(f"{where}: median sample rate {rate:.3g} Hz is implausibly low for an IMU "
                        f"(below {MIN_RATE_HZ:g} Hz); {hint}", path=path)
    if rate > MAX_RATE_HZ:
        raise DataError(f"{where}: median sample rate {rate:.3g} Hz is implausibly high for an IMU "
                        f"(above {MAX_RATE_HZ:g} Hz); timestamps in seconds read as milli- or microseconds?",
                        path=path)


def timing_report(t: np.ndarray, nominal_rate_hz: float | None = None) -> dict:
    """Rate statistics and gaps: ``{median, min, max}`` rate in Hz and the list of
    gaps (intervals longer than 1.75 nominal periods) as ``{sample, t, dt}``."""
    t = np.asarray(t, float)
    dt = np.diff(t)
    if len(dt) == 0:
        return {"rate_hz": {"median": float("nan"), "min": float("nan"), "max": float("nan")}, "gaps": []}
    return _timing_report(t, dt, float(np.median(dt)), nominal_rate_hz)


def _timing_report(t: np.ndarray, dt: np.ndarray, med: float, nominal_rate_hz: float | None) -> dict:
    """:func:`timing_report` given ``dt = diff(t)`` (non-empty) and its median."""
    period = 1.0 / nominal_rate_hz if nominal_rate_hz else med
    gap_idx = np.flatnonzero(dt > GAP_PERIODS * max(period, med))
    gaps = [{"sample": int(i + 1), "t": float(t[i + 1]), "dt": float(dt[i])} for i in gap_idx]
    pos = dt[dt > 0]
    return {
        "rate_hz": {
            "median": 1.0 / med if med > 0 else float("nan"),
            "min": float(1.0 / pos.max()) if len(pos) else float("nan"),
            "max": float(1.0 / pos.min()) if len(pos) else float("nan"),
        },
        "gaps": gaps,
    }



def timing_warnings(stream: ImuStream) -> list[str]:
    """Gaps and a measured rate far from the nominal one."""
    t = np.asarray(stream.t, float)
    dt = np.diff(t)
    period = np.median(dt) if len(dt) else None
    rep = _timing_report(t, dt, float(period), stream.nominal_rate_hz) if len(dt) else timing_report(t)
    out = []
    gaps = rep["gaps"]
    if gaps:
        worst = max(gaps, key=lambda g: g["dt"])
        hint = ("resample_uniform() can regrid" if worst["dt"] <= LONG_GAP_S else
                f"the motion in gaps over {LONG_GAP_S:g} s is unknown: estimators must bridge them, not integrate")
        out.append(
            f"stream {stream.name!r}: {len(gaps)} timestamp gap(s), longest {worst['dt']:.3f} s "
            f"before sample {worst['sample']} (t={worst['t']:.3f} s); {hint}"
        )
    if len(dt):
        slow = (dt > 1.2 * period) & (dt <= 1.75 * period)
        runs = intervals(slow)
        runs = runs[(runs[:, 1] - runs[:, 0]) >= 3]
        if len(runs):
            lowest = min(1.0 / float(np.median(dt[a:b])) for a, b in runs)
            out.append(
                f"stream {stream.name!r}: {len(runs)} rate drop(s) of 3+ consecutive slow intervals, "
                f"down to {lowest:.1f} Hz (median {1.0 / period:.1f} Hz), first at sample {int(runs[0, 0]) + 1}"
            )
    med = rep["rate_hz"]["median"]
    if stream.nominal_rate_hz and abs(med - stream.nominal_rate_hz) > 0.05 * stream.nominal_rate_hz:
        out.append(
            f"stream {stream.name!r}: measured rate {med:.1f} Hz differs from nominal {stream.nominal_rate_hz:g} Hz"
        )
    return out



#: most samples a resampled stream may have (10 columns of float64: 8 GB)
MAX_RESAMPLED_SAMPLES = 100_000_000


def check_resample_rate(stream: ImuStream, rate_hz, path=None) -> None:
    """:class:`DataError` unless resampling ``stream`` at ``rate_hz`` gives a usable
    stream: a finite rate within [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`], at
    least 10 samples and at most :data:`MAX_RESAMPLED_SAMPLES` (checked before any
    memory is allocated), and no gap over :data:`LONG_GAP_S` to interpolate across."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        rate = float("nan")
    if not np.isfinite(rate) or rate <= 0:
        raise DataError(f"resampling rate must be a positive number of Hz, got {rate_hz!r}", path=path)
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise DataError(f"resampling rate {rate:g} Hz is outside the usable {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz "
                        "of an IMU recording", path=path)
    n = math.floor(stream.duration_s * rate + 1e-9) + 1
    if n < 10:
        raise DataError(f"resampling {stream.duration_s:.3g} s at {rate:g} Hz gives {n} sample(s); "
                        "a usable recording needs at least 10", path=path)
    if n > MAX_RESAMPLED_SAMPLES:
        raise DataError(f"resampling {stream.duration_s:.3g} s at {rate:g} Hz gives {n:.3g} samples "
                        f"(more than {MAX_RESAMPLED_SAMPLES:.0e}); choose a lower rate", path=path)
    gaps = find_gaps(stream.t, stream.nominal_rate_hz, min_dt=LONG_GAP_S)
    if gaps:
        g = max(gaps, key=lambda gap: gap.dt)
        raise DataError(f"stream {stream.name!r} has a {g.dt:.3g} s gap after t = {stream.t[g.sample - 1]:.3f} s; "
                        f"resampling would invent the motion across it (gaps over {LONG_GAP_S:g} s are left to the "
                        "estimators, which bridge them)", path=path, sample=g.sample)


#: anti-aliasing before a lower rate: the low-pass cutoff as a fraction of the new
#: Nyquist frequency (a common choice, leaving the filter's roll-off below it) and
#: the Butterworth order, run forwards and backwards (zero phase, so no delay)
ANTI_ALIAS_FRACTION = 0.8
ANTI_ALIAS_ORDER = 4


def anti_alias(stream: ImuStream, rate_hz: float) -> ImuStream:
    """``stream`` low-passed for resampling at ``rate_hz`` below its own rate: a
    zero-phase Butterworth at :data:`ANTI_ALIAS_FRACTION` of the new Nyquist
    frequency, run over the samples as a uniform sequence at their median period
    (a logger's stamp jitter is mostly its clock's, not the sampling's: moving the
    samples onto their stamps first distorts every impact). Point samples taken at
    the lower rate would fold a heel strike's energy (tens of Hz) into the band
    the estimators integrate (``benchmarks/bench_resample.py`` measures what that
    costs). Streams at or below ``rate_hz`` are returned as they are."""
    from scipy import signal

    fs = 1.0 / float(np.median(np.diff(stream.t)))
    if rate_hz >= fs or stream.n_samples < 4:
        return stream
    sos = signal.butter(ANTI_ALIAS_ORDER, ANTI_ALIAS_FRACTION * 0.5 * float(rate_hz), fs=fs, output="sos")
    pad = min(3 * (2 * len(sos) + 1), stream.n_samples - 1)

    def low(x):
        return None if x is None else signal.sosfiltfilt(sos, x, axis=0, padlen=pad)

    return dataclasses.replace(stream, gyro=low(stream.gyro), accel=low(stream.accel), mag=low(stream.mag))


def resample_uniform(stream: ImuStream, rate_hz: float) -> ImuStream:
    """The stream on a uniform grid at ``rate_hz`` from its first timestamp: low-passed
    first when the rate is lower than its own (:func:`anti_alias`), then linearly
    interpolated (no gap over :data:`LONG_GAP_S` is interpolated across:
    :func:`check_resample_rate`)."""
    check_resample_rate(stream, rate_hz)
    t0, t1 = float(stream.t[0]), float(stream.t[-1])
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    t = t0 + np.arange(n) / rate_hz
    src = anti_alias(stream, rate_hz)

    def interp(x):
        return None if x is None else np.column_stack([np.interp(t, src.t, x[:, k]) for k in range(x.shape[1])])

    return dataclasses.replace(
        stream, t=t, gyro=interp(src.gyro), accel=interp(src.accel), mag=interp(src.mag),
        nominal_rate_hz=float(rate_hz),
    )


def resample_recording(rec: Recording, rate_hz: float) -> Recording:
    """Every stream on a uniform ``rate_hz`` grid (:func:`resample_uniform`), with the
    truth's sample indices (footprints, step events) moved to the nearest new
    sample of the primary stream and zero-velocity labels resampled by nearest
    neighbour. Time-stamped truth (positions) is unchanged."""
    for s in rec.streams:  # every stream before any work
        check_resample_rate(s, rate_hz, path=rec.source.path or None)
    streams = [resample_uniform(s, rate_hz) for s in rec.streams]
    old_t, new_t = rec.primary.t, streams[0].t

    def remap(idx):
        if idx is None:
            return None
        tt = old_t[np.asarray(idx)]
        j = np.clip(np.round((tt - new_t[0]) * rate_hz).astype(np.int64), 0, len(new_t) - 1)
        return j

    truth = rec.truth
    if truth is not None:
        nearest = np.clip(np.searchsorted(old_t, new_t), 0, len(old_t) - 1)
        prev = np.clip(nearest - 1, 0, len(old_t) - 1)
        nearest = np.where(np.abs(old_t[prev] - new_t) <= np.abs(old_t[nearest] - new_t), prev, nearest)
        truth = dataclasses.replace(
            truth,
            footprint_indices=remap(truth.footprint_indices),
            step_events=remap(truth.step_events),
            zero_velocity={k: v[nearest] for k, v in truth.zero_velocity.items()},
        )
    meta = dict(rec.metadata)
    meta["resampled_hz"] = float(rate_hz)
    return dataclasses.replace(rec, streams=tuple(streams), truth=truth, metadata=meta)
