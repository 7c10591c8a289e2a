"""Physics checks on the motion: rest (static) periods, units from the gravity
magnitude and the angular-rate range, saturation, and whether gyro and
accelerometer share one frame."""

from __future__ import annotations

import numba
import numpy as np

from footnav.data.model import ImuStream, intervals
from footnav.errors import DataError

GRAVITY = 9.80665

#: accelerometer magnitude at rest must be within this fraction of gravity
UNIT_TOLERANCE = 0.15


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
    iv = np.zeros((0, 2), dtype=np.int64)
    if stream.duration_s > 120.0:  # the first rest is usually near the start: look there first
        iv = _quiet_intervals(stream.slice(0, int(60.0 * stream.measured_rate_hz)))
    if not len(iv):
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
    if len(stream.gyro) and np.abs(stream.gyro).max() * np.sqrt(3.0) <= 60.0:
        return  # every |ω| ≤ √3·max|ω_i| ≤ 60 rad/s, so its 99.5th percentile is too (no sort needed)
    peak = float(np.percentile(np.linalg.norm(stream.gyro, axis=1), 99.5))
    if peak > 60.0:
        raise DataError(
            f"{where}: angular rate reaches {peak:.0f} rad/s; this looks like deg/s, not rad/s (multiply by π/180)",
            path=path,
        )



#: largest median angular rate, rad/s, of a gyro while the accelerometer says the
#: sensor is still: MEMS turn-on biases stay below ~0.05 rad/s (3 deg/s), so 0.35
#: leaves a 7x margin and still catches deg/s read as rad/s (a 0.35 deg/s bias)
MAX_REST_RATE = 0.35
#: smallest 99.5th-percentile angular rate, rad/s, of a gyro on a body that moves
#: (foot swing peaks at 5-10 rad/s; rad/s declared as deg/s divides that by 57)
MIN_MOVING_RATE = 0.35
#: spread of the accelerometer magnitude (99th percentile of |‖a‖ - median|, m/s²)
#: above which the sensor certainly moved
MOVING_ACCEL_SPREAD = 3.0


def check_gyro(stream: ImuStream, path=None) -> None:
    """:class:`DataError` when the gyro cannot be a working rad/s gyro:

    - every axis exactly zero in every sample: a dead sensor or columns filled
      with zeros (one dead axis is a warning, :func:`gyro_warnings`: ideal
      synthetic planar motion has them);
    - the accelerometer still (≥ 0.3 s) but the median rate about horizontal axes
      there above :data:`MAX_REST_RATE` (a tilt would move gravity in the sensor
      frame): deg/s read as rad/s, its bias alone then reads as rad/s;
    - the accelerometer clearly moving but the rate never above
      :data:`MIN_MOVING_RATE`: rad/s declared as deg/s (divided by 57.3).
    """
    where = f"stream {stream.name!r}"
    gyro = np.asarray(stream.gyro, float)
    if stream.n_samples < 10:
        return
    zero = ~np.any(gyro != 0.0, axis=0)
    if zero.all():
        raise DataError(f"{where}: the gyro reads exactly 0 on every axis in all {stream.n_samples} samples "
                        "(dead sensor, or a missing gyro column filled with zeros)", path=path)
    norm = np.linalg.norm(gyro, axis=1)
    iv = _quiet_intervals(stream)
    if len(iv):
        # only the rate about horizontal axes: spinning about gravity (a turntable, a
        # foot pivoting flat) keeps the accelerometer still, tilting cannot
        idx = np.concatenate([np.arange(a, b) for a, b in iv])
        acc = np.asarray(stream.accel, float)[idx]
        up = acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-12)
        w = gyro[idx]
        still = np.linalg.norm(w - np.sum(w * up, axis=1, keepdims=True) * up, axis=1)
        at_rest = float(np.median(still))
        if at_rest > MAX_REST_RATE:
            secs = float(sum(stream.t[b - 1] - stream.t[a] for a, b in iv))
            hint = ("this looks like deg/s, not rad/s (multiply by π/180)" if at_rest / 57.2958 < 0.05
                    else "a gyro at rest reads below 0.05 rad/s: wrong unit or scale?")
            raise DataError(f"{where}: the accelerometer is still for {secs:.1f} s but the gyro says it tilts at "
                            f"{at_rest:.3g} rad/s there (median); {hint}", path=path)
    an = np.linalg.norm(np.asarray(stream.accel, float), axis=1)
    spread = float(np.percentile(np.abs(an - np.median(an)), 99.0))
    peak = float(np.percentile(norm, 99.5))
    if spread > MOVING_ACCEL_SPREAD and peak < MIN_MOVING_RATE:
        raise DataError(f"{where}: the accelerometer shows motion (its magnitude varies by {spread:.1f} m/s²) but the "
                        f"angular rate never exceeds {peak:.3g} rad/s; a moving foot turns at several rad/s: "
                        "rad/s declared as deg/s (divided by 57.3)?", path=path)


def gyro_warnings(stream: ImuStream) -> list[str]:
    """A gyro axis that reads exactly 0 in every sample (but not all axes, which
    :func:`check_gyro` refuses)."""
    zero = ~np.any(np.asarray(stream.gyro) != 0.0, axis=0)
    if stream.n_samples < 10 or not zero.any() or zero.all():
        return []
    axes = "".join("xyz"[k] for k in np.flatnonzero(zero))
    return [f"stream {stream.name!r}: gyro axis {axes} reads exactly 0 in all {stream.n_samples} samples "
            "(dead axis, or a missing column filled with zeros?)"]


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
    extreme value, when the extreme is reached repeatedly (a clipped range); and
    gyro channels whose peaks pile up just below their extreme, the softer clip of
    a calibrated sensor (:func:`footnav.data.validation.clipping.clip_level`).
    No remedy is suggested: desaturation helps some clipped walks and makes others
    worse (measured in the README), so it is the user's call."""
    flat = _flat_top_warnings(stream, min_run)
    flat_gyro_axes = {axis for what, axis, _ in flat if what == "gyro"}
    return [message for *_, message in flat] + _gyro_pile_up_warnings(stream, skip=flat_gyro_axes)


def _gyro_pile_up_warnings(stream: ImuStream, skip=()) -> list[str]:
    from footnav.data.validation.clipping import BAND, CHANNELS, find_clip_levels

    gyro = np.asarray(stream.gyro, float)
    out = []
    for (axis, sign), level in zip(CHANNELS, find_clip_levels(gyro)):
        if axis in skip or not np.isfinite(level):
            continue
        n = int(np.count_nonzero(sign * gyro[:, axis] > level))
        out.append(
            f"stream {stream.name!r}: gyro axis {'xyz'[axis]} piles up beyond {sign * level:+.3g} rad/s "
            f"({n} samples within {BAND:g} rad/s of its extreme): clipped at the sensor's range?"
        )
    return out


def _flat_top_warnings(stream: ImuStream, min_run: int) -> list[tuple[str, int, str]]:
    """(sensor, axis, message) of each channel sitting on its extreme value."""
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
                    out.append((what, axis,
                        f"stream {stream.name!r}: {what} axis {'xyz'[axis]} is flat at {extreme:.4g} {unit} "
                        f"for {int(at.sum())} samples from sample {int(long_runs[0, 0])}: saturated?"
                    ))
    return out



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



def frame_warnings(stream: ImuStream) -> list[str]:
    """A warning when the gyro turns gravity the wrong way (see :func:`gyro_accel_agreement`)."""
    if stream.n_samples < 10:
        return []
    fs = stream.measured_rate_hz
    head = stream if stream.duration_s <= 180.0 else stream.slice(0, int(180.0 * fs))  # enough pairs, bounded cost
    d = gyro_accel_agreement(head, max_pairs=60)
    if d["pairs"] >= 10 and d["as_read"] > 1.5 * d["negated"]:
        return [
            f"stream {stream.name!r}: the gyro turns the measured gravity direction the wrong way "
            f"(median error {d['as_read']:.1f}° as read vs {d['negated']:.1f}° negated over {d['pairs']} "
            "rest-to-rest intervals): mirrored axis, swapped axes or a sign convention mismatch?"
        ]
    return []
