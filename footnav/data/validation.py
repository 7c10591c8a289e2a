"""Checks shared by the readers: timestamps, finiteness, units, saturation, statics.

Hard problems (a recording that would give a silently wrong answer) raise
:class:`~footnav.errors.DataError` naming the file and sample; soft ones (gaps,
rate drops, saturation) are returned as warning strings, which ``footnav info``
prints and readers keep in ``Recording.metadata["warnings"]``.

Units are checked from physics: at rest the specific force has the magnitude of
gravity (9.81 m/s² — a median near 1 means the file is in g), and a foot's angular
rate peaks at a few rad/s (tens of "rad/s" means deg/s).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from footnav.data.model import ImuStream, Recording, intervals
from footnav.errors import DataError

GRAVITY = 9.80665

#: accelerometer magnitude at rest must be within this fraction of gravity
UNIT_TOLERANCE = 0.15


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
    med = float(np.median(dt))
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
    rep = timing_report(stream.t, stream.nominal_rate_hz)
    out = []
    gaps = rep["gaps"]
    if gaps:
        worst = max(gaps, key=lambda g: g["dt"])
        out.append(
            f"stream {stream.name!r}: {len(gaps)} timestamp gap(s), longest {worst['dt']:.3f} s "
            f"before sample {worst['sample']} (t={worst['t']:.3f} s); resample_uniform() can regrid"
        )
    dt = np.diff(stream.t)
    if len(dt):
        period = np.median(dt)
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


def _moving_mean(x: np.ndarray, w: int) -> np.ndarray:
    w = max(1, min(int(w), len(x)))
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    m = (c[w:] - c[:-w]) / w
    pad_lo = (w - 1) // 2
    pad_hi = len(x) - len(m) - pad_lo
    return np.concatenate([np.repeat(m[:1], pad_lo, axis=0), m, np.repeat(m[-1:], pad_hi, axis=0)])


@numba.njit(cache=True, nogil=True)
def _quiet_kernel(a, w, rel):
    """Centred ``w``-sample window over (N, 3) ``a``: True where the summed
    per-axis standard deviation is below ``rel`` × the norm of the window mean.
    Windows are clipped to the series at both ends (same as :func:`_moving_mean`)."""
    n = a.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    w = min(w, n)
    lo_pad = (w - 1) // 2
    s = np.zeros(3)
    q = np.zeros(3)
    for i in range(w):
        for k in range(3):
            s[k] += a[i, k]
            q[k] += a[i, k] * a[i, k]
    last_start = n - w
    for i in range(n):
        start = min(max(i - lo_pad, 0), last_start)
        # slide the window from its previous start to ``start``
        if i > 0:
            prev = min(max(i - 1 - lo_pad, 0), last_start)
            if start != prev:
                for k in range(3):
                    s[k] += a[start + w - 1, k] - a[prev, k]
                    q[k] += a[start + w - 1, k] ** 2 - a[prev, k] ** 2
        var = 0.0
        m2 = 0.0
        for k in range(3):
            m = s[k] / w
            var += max(q[k] / w - m * m, 0.0)
            m2 += m * m
        norm = np.sqrt(m2)
        out[i] = norm > 0 and np.sqrt(var) < rel * norm
    return out


def _accel_quiet(stream: ImuStream, window_s: float) -> np.ndarray:
    """Samples whose accelerometer barely moves (relative to its own magnitude):
    unit-agnostic, so it also works when the units are wrong."""
    fs = stream.measured_rate_hz if np.isfinite(stream.measured_rate_hz) else 100.0
    w = max(3, int(round(window_s * fs)))
    return _quiet_kernel(np.ascontiguousarray(stream.accel, dtype=np.float64), w, 0.025)


def find_static_periods(
    stream: ImuStream,
    min_duration_s: float = 0.4,
    window_s: float = 0.2,
    gyro_threshold: float = 0.2,
) -> np.ndarray:
    """(K, 2) [start, stop) sample intervals where the IMU is at rest.

    At rest means: over a ``window_s`` moving window the accelerometer's spread is
    below 2 % of its typical magnitude and the mean angular-rate norm is below
    ``gyro_threshold`` rad/s, for at least ``min_duration_s``. Foot stance phases
    of normal walking (0.3-0.6 s) qualify when long enough.
    """
    if stream.n_samples < 3:
        return np.zeros((0, 2), dtype=np.int64)
    fs = stream.measured_rate_hz
    w = max(3, int(round(window_s * fs)))
    quiet = _accel_quiet(stream, window_s)
    gyro_norm = _moving_mean(np.linalg.norm(stream.gyro, axis=1)[:, None], w)[:, 0]
    iv = intervals(quiet & (gyro_norm < gyro_threshold))
    keep = (iv[:, 1] - iv[:, 0]) >= max(2, min_duration_s * fs)
    return iv[keep].astype(np.int64)


def rest_gravity(stream: ImuStream) -> float | None:
    """Median accelerometer magnitude over the first static period (``None`` if
    no quiet period is found)."""
    iv = _quiet_intervals(stream)
    if not len(iv):
        return None
    a, b = iv[0]
    return float(np.median(np.linalg.norm(stream.accel[a:b], axis=1)))


def _quiet_intervals(stream: ImuStream) -> np.ndarray:
    fs = stream.measured_rate_hz
    iv = intervals(_accel_quiet(stream, 0.2))
    return iv[(iv[:, 1] - iv[:, 0]) >= max(3, 0.3 * fs)]


def check_units(stream: ImuStream, path=None, rest: float | None | str = "compute") -> None:
    """:class:`DataError` when the accelerometer is evidently not in m/s² or the
    gyro evidently not in rad/s, saying which unit was probably meant.
    ``rest``: the stream's :func:`rest_gravity` if already known."""
    g = rest_gravity(stream) if rest == "compute" else rest
    where = f"stream {stream.name!r}"
    if g is None:
        # no rest period: only a magnitude that cannot be m/s² in any motion is an error
        g = float(np.median(np.linalg.norm(stream.accel, axis=1)))
        if g > 3.0 and g < 300.0:
            g = GRAVITY
    if abs(g - GRAVITY) > UNIT_TOLERANCE * GRAVITY:
        if abs(g - 1.0) < 0.15:
            hint = "this looks like g, not m/s² (multiply by 9.80665)"
        elif abs(g / 1000.0 - 1.0) < 0.15:
            hint = "this looks like milli-g (mg)"
        elif abs(g / 100.0 - GRAVITY) < 0.15 * GRAVITY:
            hint = "this looks like cm/s²"
        else:
            hint = "expected about 9.81 m/s² (wrong scale or unit?)"
        raise DataError(f"{where}: accelerometer magnitude at rest is {g:.3g}; {hint}", path=path)
    peak = float(np.percentile(np.linalg.norm(stream.gyro, axis=1), 99.5))
    if peak > 60.0:
        raise DataError(
            f"{where}: angular rate reaches {peak:.0f} rad/s; this looks like deg/s, not rad/s (multiply by π/180)",
            path=path,
        )


def unit_warnings(stream: ImuStream, rest: float | None | str = "compute") -> list[str]:
    """A rest magnitude a few per cent off gravity: a scale-factor error."""
    g = rest_gravity(stream) if rest == "compute" else rest
    if g is None:
        return [f"stream {stream.name!r}: no rest period found (≥ 0.3 s still); accelerometer units not checked at rest"]
    if abs(g / GRAVITY - 1.0) > 0.02:
        return [
            f"stream {stream.name!r}: accelerometer magnitude at rest is {g:.3f} m/s² "
            f"({100 * (g / GRAVITY - 1):+.1f} % from gravity): accelerometer scale-factor error?"
        ]
    return []


def saturation_warnings(stream: ImuStream, min_run: int = 3) -> list[str]:
    """Flat-topped channels: runs of ≥ ``min_run`` equal samples at the channel's
    extreme value, when the extreme is reached repeatedly (a clipped range)."""
    out = []
    for what, data, unit in (("accelerometer", stream.accel, "m/s²"), ("gyro", stream.gyro, "rad/s")):
        for axis in range(3):
            x = data[:, axis]
            for extreme in (x.max(), x.min()):
                if extreme == 0:
                    continue
                at = x == extreme
                if at.sum() < min_run:
                    continue
                runs = intervals(at)
                long_runs = runs[(runs[:, 1] - runs[:, 0]) >= min_run]
                if len(long_runs):
                    out.append(
                        f"stream {stream.name!r}: {what} axis {'xyz'[axis]} is flat at {extreme:.4g} {unit} "
                        f"for {int(at.sum())} samples from sample {int(long_runs[0, 0])}: saturated?"
                    )
    return out


def validate_stream(stream: ImuStream, path=None, check_unit: bool = True) -> list[str]:
    """All checks for one stream; raises on hard problems, returns warnings."""
    check_timestamps(stream.t, path)
    check_finite(stream.gyro, f"stream {stream.name!r} gyro", path, ["gyro_x", "gyro_y", "gyro_z"])
    check_finite(stream.accel, f"stream {stream.name!r} accel", path, ["accel_x", "accel_y", "accel_z"])
    if stream.mag is not None:
        check_finite(stream.mag, f"stream {stream.name!r} mag", path, ["mag_x", "mag_y", "mag_z"])
    rest = rest_gravity(stream) if check_unit else None
    if check_unit:
        check_units(stream, path, rest)
    return (timing_warnings(stream) + saturation_warnings(stream) + (unit_warnings(stream, rest) if check_unit else [])
            + frame_warnings(stream))


def frame_warnings(stream: ImuStream) -> list[str]:
    """A warning when the gyro turns gravity the wrong way (see :func:`gyro_accel_agreement`)."""
    if stream.n_samples < 10:
        return []
    d = gyro_accel_agreement(stream, max_pairs=60)
    if d["pairs"] >= 10 and d["as_read"] > 1.5 * d["negated"]:
        return [
            f"stream {stream.name!r}: the gyro turns the measured gravity direction the wrong way "
            f"(median error {d['as_read']:.1f}° as read vs {d['negated']:.1f}° negated over {d['pairs']} "
            "rest-to-rest intervals): mirrored axis, swapped axes or a sign convention mismatch?"
        ]
    return []


def validate_recording(rec: Recording, check_unit: bool = True) -> list[str]:
    """Validate every stream and the truth's indices; returns the warnings (the
    reader's own ``metadata["warnings"]`` first)."""
    path = rec.source.path or None
    warnings = list(rec.metadata.get("warnings", []))
    for s in rec.streams:
        for w in validate_stream(s, path, check_unit):
            if w not in warnings:
                warnings.append(w)
    tr = rec.truth
    n = rec.primary.n_samples
    if tr is not None:
        for key in ("footprint_indices", "step_events"):
            idx = getattr(tr, key)
            if idx is not None and len(idx) and (idx.min() < 0 or idx.max() >= n):
                raise DataError(f"truth {key} index {int(idx.max())} outside the {n} samples", path=path)
        for label, flags in tr.zero_velocity.items():
            if len(flags) != n:
                raise DataError(f"zero-velocity label {label!r} has {len(flags)} samples, stream has {n}", path=path)
    return warnings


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


__all__ = [
    "GRAVITY",
    "check_finite",
    "check_timestamps",
    "check_units",
    "find_static_periods",
    "gyro_accel_agreement",
    "merge_duplicate_times",
    "resample_recording",
    "resample_uniform",
    "rest_gravity",
    "saturation_warnings",
    "timing_report",
    "timing_warnings",
    "validate_recording",
    "validate_stream",
]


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


@numba.njit(cache=True, nogil=True)
def _integrate_rotation(gyro, t, a, b, sign):
    """Rotation matrix R = Π exp([sign·ω dt]×) over samples a..b-1 (body frame at
    ``a`` → body frame at ``b``)."""
    R = np.eye(3)
    for k in range(a, b):
        dt = t[k + 1] - t[k]
        wx, wy, wz = sign * gyro[k, 0] * dt, sign * gyro[k, 1] * dt, sign * gyro[k, 2] * dt
        th = np.sqrt(wx * wx + wy * wy + wz * wz)
        K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
        if th < 1e-12:
            E = np.eye(3) + K
        else:
            E = np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / (th * th) * (K @ K)
        R = R @ E
    return R


def gyro_accel_agreement(stream: ImuStream, max_gap_s: float = 3.0, max_pairs: int = 200) -> dict:
    """Do gyro and accelerometer share one right-handed frame with consistent signs?

    Between consecutive rest periods the gyro, integrated, must turn the gravity
    direction seen at the first rest into the one seen at the next:
    ``f_b2 ≈ Rᵀ f_b1`` with ``R = Π exp([ω dt]×)``. Returns the median angle error
    (degrees) with the gyro as read (``as_read``) and with the gyro negated
    (``negated``, what a mirrored axis or a gravity-instead-of-specific-force sign
    flip on one sensor would look like), and the number of rest-to-rest pairs
    used. ``as_read`` far above ``negated`` means the axes or signs disagree.
    """
    t, g, a = stream.t, np.ascontiguousarray(stream.gyro), stream.accel
    fs = stream.measured_rate_hz
    w = max(1, int(round(0.05 * fs)))
    gn = _moving_mean(np.linalg.norm(g, axis=1)[:, None], w)[:, 0]
    an = np.linalg.norm(a, axis=1)
    iv = intervals((gn < 0.6) & (np.abs(an - np.median(an[gn < 0.6]) if np.any(gn < 0.6) else an) < 0.6))
    iv = iv[(iv[:, 1] - iv[:, 0]) >= max(3, int(0.05 * fs))]
    errs = {1.0: [], -1.0: []}
    pairs = 0
    for (s0, e0), (s1, e1) in zip(iv[:-1], iv[1:]):
        if t[s1] - t[e0 - 1] > max_gap_s:
            continue
        f1 = a[max(s0, e0 - 5) : e0].mean(axis=0)
        f2 = a[s1 : min(e1, s1 + 5)].mean(axis=0)
        # only pairs where the foot's attitude changed measurably carry information
        if np.degrees(np.arccos(np.clip(f1 @ f2 / np.linalg.norm(f1) / np.linalg.norm(f2), -1, 1))) < 2.0:
            continue
        for sign in (1.0, -1.0):
            R = _integrate_rotation(g, t, e0 - 1, s1, sign)
            p = R.T @ f1
            cosang = p @ f2 / np.linalg.norm(p) / np.linalg.norm(f2)
            errs[sign].append(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))))
        pairs += 1
        if pairs >= max_pairs:
            break
    med = {k: float(np.median(v)) if v else float("nan") for k, v in errs.items()}
    return {"as_read": med[1.0], "negated": med[-1.0], "pairs": pairs}
