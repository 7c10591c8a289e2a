"""Timestamps and sample values: monotonic time, duplicates, gaps and rate drops,
NaN/inf, and resampling onto a uniform grid."""

from __future__ import annotations

import dataclasses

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
    gap_idx = np.flatnonzero(dt > 1.75 * max(period, med))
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
        out.append(
            f"stream {stream.name!r}: {len(gaps)} timestamp gap(s), longest {worst['dt']:.3f} s "
            f"before sample {worst['sample']} (t={worst['t']:.3f} s); resample_uniform() can regrid"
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



def resample_uniform(stream: ImuStream, rate_hz: float) -> ImuStream:
    """The stream linearly interpolated onto a uniform grid at ``rate_hz`` from its
    first timestamp (gaps are bridged by interpolation; check the warnings first)."""
    if not rate_hz or rate_hz <= 0 or not np.isfinite(rate_hz):
        raise DataError(f"resampling rate must be a positive number of Hz, got {rate_hz!r}")
    t0, t1 = float(stream.t[0]), float(stream.t[-1])
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    t = t0 + np.arange(n) / rate_hz

    def interp(x):
        return None if x is None else np.column_stack([np.interp(t, stream.t, x[:, k]) for k in range(x.shape[1])])

    return dataclasses.replace(
        stream, t=t, gyro=interp(stream.gyro), accel=interp(stream.accel), mag=interp(stream.mag),
        nominal_rate_hz=float(rate_hz),
    )



def resample_recording(rec: Recording, rate_hz: float) -> Recording:
    """Every stream on a uniform ``rate_hz`` grid (:func:`resample_uniform`), with the
    truth's sample indices (footprints, step events) moved to the nearest new
    sample of the primary stream and zero-velocity labels resampled by nearest
    neighbour. Time-stamped truth (positions) is unchanged."""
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
