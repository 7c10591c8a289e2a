"""Time alignment of several recordings of the same motion (co-located IMUs).

Every unit logs on its own clock. For a unit ``u`` against the reference (the
first stream) we estimate the clock map ``t_u = t_ref + δ(t_ref)`` where ``δ`` is
piecewise linear in ``t_ref`` (a single line: offset + drift; with
``segment_s`` set: knots every ``segment_s`` seconds).

Method:

1. The angular-rate magnitude ``|ω|`` of each stream (it does not depend on how the
   unit is mounted) is resampled onto a uniform grid at ``grid_hz`` on the stream's
   own clock and standardised.
2. Coarse offset: the peak of the FFT cross-correlation of the whole signals within
   ±``max_offset_s``.
3. Sliding windows of ``window_s`` every ``step_s`` on the reference: the normalised
   cross-correlation within ±``search_s`` of the coarse lag, refined to a fraction
   of a grid step by a parabola through the peak. Windows without motion (low
   variance) or with a peak correlation below ``min_correlation`` are skipped.
4. ``δ(t)`` is fitted to the window lags by least squares with the hinge basis of
   the knots, iteratively dropping windows more than 4 robust σ (and > 1 ms) off.
5. Each unit's samples get reference times by inverting the map (fixed point
   ``t_ref = t_u − δ(t_ref)``) and are interpolated with a cubic spline at the
   reference stream's timestamps, over the interval all units cover.

Short recordings: the window shrinks to what the recording has, ``min(window_s,
0.4 × the shortest stream)`` (at least :data:`MIN_WINDOW_S`), and then the step to at
most a quarter of the window, so a 5-s recording still gives a few windows (a window needs
a couple of strides of motion to correlate on; 0.4 of the recording leaves room for
the offsets and several windows for the drift).

Report per stream: ``offset_s`` = δ at the reference's first sample (the unit's
clock minus the reference clock, s), ``drift_ppm`` = mean slope of δ × 10⁶,
``residual_samples`` = RMS and max of window lag minus model, in reference
samples, ``windows`` used / total.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from footnav.base import Algorithm
from footnav.data.model import GroundTruth, ImuStream, Recording, step_events_from_flags
from footnav.errors import ConfigError, DataError

#: shortest correlation window, s (about two strides of walking)
MIN_WINDOW_S = 2.0


@dataclass(frozen=True)
class ClockModel:
    """``t_unit = t_ref + δ(t_ref)``, δ linear between ``knots`` (reference time, s)
    and extrapolated linearly beyond them."""

    knots: np.ndarray
    delta: np.ndarray

    def unit_time(self, t_ref: np.ndarray) -> np.ndarray:
        return np.asarray(t_ref, float) + self.delta_at(t_ref)

    def delta_at(self, t_ref: np.ndarray) -> np.ndarray:
        t = np.asarray(t_ref, float)
        k, d = self.knots, self.delta
        if len(k) == 1:
            return np.full(t.shape, d[0])
        inner = np.interp(t, k, d)
        lo = d[0] + (t - k[0]) * (d[1] - d[0]) / (k[1] - k[0])
        hi = d[-1] + (t - k[-1]) * (d[-1] - d[-2]) / (k[-1] - k[-2])
        return np.where(t < k[0], lo, np.where(t > k[-1], hi, inner))

    def ref_time(self, t_unit: np.ndarray) -> np.ndarray:
        """Inverse map (fixed-point iteration; δ changes slowly so 4 steps suffice)."""
        t_unit = np.asarray(t_unit, float)
        t = t_unit - self.delta_at(t_unit)
        for _ in range(4):
            t = t_unit - self.delta_at(t)
        return t

    @property
    def drift(self) -> float:
        if len(self.knots) < 2:
            return 0.0
        return float((self.delta[-1] - self.delta[0]) / (self.knots[-1] - self.knots[0]))


def _rate_signal(s: ImuStream, fs: float) -> tuple[np.ndarray, float]:
    grid = np.arange(s.t[0], s.t[-1], 1.0 / fs)
    mag = np.interp(grid, s.t, np.linalg.norm(s.gyro, axis=1))
    if not np.all(np.isfinite(mag)):
        raise DataError(f"stream {s.name!r}: gyro has non-finite values; cannot align")
    return mag - mag.mean(), float(grid[0])


def _parabola(c: np.ndarray, i: int) -> float:
    if i <= 0 or i >= len(c) - 1:
        return 0.0
    den = c[i - 1] - 2 * c[i] + c[i + 1]
    return 0.0 if den >= 0 else 0.5 * (c[i - 1] - c[i + 1]) / den


@dataclass
class TimeAligner(Algorithm):
    """Offsets, drift and resampling of co-located streams (see module docstring).

    ``grid_hz`` None uses the highest stream rate (so whole-sample shifts of a
    uniformly sampled recording are found exactly). ``min_motion``: a window is used
    only if the reference's ``|ω|`` varies by at least this much (std, rad/s).
    """

    grid_hz: float | None = None
    max_offset_s: float = 10.0
    window_s: float = 20.0
    step_s: float = 10.0
    search_s: float = 0.3
    segment_s: float | None = None
    min_correlation: float = 0.6
    min_motion: float = 0.2

    def __post_init__(self) -> None:
        for key in ("grid_hz", "max_offset_s", "window_s", "step_s", "search_s", "segment_s"):
            v = getattr(self, key)
            if v is None and key in ("grid_hz", "segment_s"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"time alignment: {key} must be a positive number of "
                                  f"{'Hz' if key == 'grid_hz' else 's'}, got {v!r}")
        for key in ("min_correlation", "min_motion"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"time alignment: {key} must be a number >= 0, got {v!r}")

    def fit(self, streams: list[ImuStream] | tuple[ImuStream, ...], paths=None) -> "TimeAligner":
        """Estimate one :class:`ClockModel` per stream (the first is the reference).
        ``paths``: the file of each stream, named in errors. Sets ``clocks_``,
        ``report_``, ``window_lags_`` (list of (t_ref, lag) arrays) and
        ``window_s_`` / ``step_s_`` (the window and step used)."""
        streams = list(streams)
        paths = list(paths) if paths is not None else [None] * len(streams)
        if len(streams) < 2:
            raise DataError("alignment needs at least two streams", path=paths[0] if paths else None)
        for s, path in zip(streams, paths):
            if s.n_samples < 2 or s.duration_s < 2 * MIN_WINDOW_S:
                raise DataError(f"stream {s.name!r} lasts {s.duration_s:.2f} s; alignment needs at least "
                                f"{2 * MIN_WINDOW_S:g} s of motion", path=path)
        shortest = min(s.duration_s for s in streams)
        window = min(self.window_s, max(MIN_WINDOW_S, 0.4 * shortest))
        step = self.step_s if window >= self.window_s else min(self.step_s, 0.25 * window)
        self.window_s_, self.step_s_ = window, step
        fs = self.grid_hz or max(s.measured_rate_hz for s in streams)
        try:
            ref, ref0 = _rate_signal(streams[0], fs)
        except DataError as exc:
            raise DataError(exc.message, path=paths[0]) from None
        clocks, reports, lags = [ClockModel(np.array([streams[0].t[0]]), np.zeros(1))], [], []
        reports.append({"name": streams[0].name, "offset_s": 0.0, "drift_ppm": 0.0, "residual_samples_rms": 0.0,
                        "residual_samples_max": 0.0, "windows": [0, 0]})
        ref_rate = streams[0].measured_rate_hz
        for s, path in zip(streams[1:], paths[1:]):
            try:
                sig, s0 = _rate_signal(s, fs)
                coarse = self._coarse(ref, ref0, sig, s0, fs, s.name)
            except DataError as exc:
                raise DataError(exc.message, path=path) from None
            tw, lw = self._window_lags(ref, ref0, sig, s0, fs, coarse, window, step)
            if len(tw) == 0:
                raise DataError(
                    f"stream {s.name!r}: no {window:g}-s window with enough common motion with the reference "
                    f"{streams[0].name!r}{' (' + str(paths[0]) + ')' if paths[0] and paths[0] != path else ''} "
                    f"to align on (need |ω| std ≥ {self.min_motion} rad/s and correlation ≥ {self.min_correlation})",
                    path=path)
            clock, used = self._fit_clock(tw, lw, streams[0].t[0], coarse)
            resid = (lw - clock.delta_at(tw))[used] * ref_rate
            clocks.append(clock)
            lags.append(np.stack([tw, lw], 1))
            reports.append({
                "name": s.name,
                "offset_s": float(clock.delta_at(np.array([streams[0].t[0]]))[0]),
                "drift_ppm": clock.drift * 1e6,
                "residual_samples_rms": float(np.sqrt(np.mean(resid**2))) if len(resid) else float("nan"),
                "residual_samples_max": float(np.max(np.abs(resid))) if len(resid) else float("nan"),
                "windows": [int(used.sum()), int(len(tw))],
            })
        self.clocks_ = clocks
        self.report_ = reports
        self.window_lags_ = lags
        self.grid_hz_ = fs
        return self

    def _coarse(self, ref, ref0, sig, s0, fs, name) -> float:
        from scipy.signal import correlate, correlation_lags

        c = correlate(sig, ref, mode="full", method="fft")
        k = correlation_lags(len(sig), len(ref), mode="full")
        delta = s0 - ref0 + k / fs
        ok = np.abs(delta) <= self.max_offset_s if self.max_offset_s else np.ones(len(k), bool)
        if not np.any(ok):
            raise DataError(f"stream {name!r}: no overlap with the reference within ±{self.max_offset_s} s")
        i = np.flatnonzero(ok)[np.argmax(c[ok])]
        return float(delta[i] + _parabola(c, i) / fs)

    def _window_lags(self, ref, ref0, sig, s0, fs, coarse, window_s, step_s):
        w = int(round(window_s * fs))
        step = max(1, int(round(step_s * fs)))
        S = int(round(self.search_s * fs))
        starts = np.arange(0, max(1, len(ref) - w + 1), step)
        shift = np.arange(-S, S + 1)
        t_out, lag_out, quality = [], [], []
        for i0 in starts:
            seg = ref[i0:i0 + w]
            if seg.std() < self.min_motion:
                continue
            # index in sig of the unit sample matching ref[i0] under the coarse lag
            j0 = (ref0 + i0 / fs + coarse - s0) * fs
            base = int(np.floor(j0))
            idx = base + shift[:, None] + np.arange(len(seg))[None, :]
            if idx.min() < 0 or idx.max() >= len(sig):
                continue
            cand = sig[idx]
            cz = cand - cand.mean(axis=1, keepdims=True)
            sz = seg - seg.mean()
            corr = cz @ sz / (np.linalg.norm(cz, axis=1) * np.linalg.norm(sz) + 1e-12)
            b = int(np.argmax(corr))
            if corr[b] < self.min_correlation:
                continue
            frac = _parabola(corr, b)
            t_mid = ref0 + (i0 + 0.5 * (len(seg) - 1)) / fs
            lag_out.append(s0 + (base + shift[b] + frac) / fs - (ref0 + i0 / fs))
            t_out.append(t_mid)
            quality.append(corr[b])
        return np.array(t_out), np.array(lag_out)

    def _fit_clock(self, tw, lw, t_first, coarse) -> tuple[ClockModel, np.ndarray]:
        if len(tw) < 2:
            return ClockModel(np.array([t_first]), np.array([coarse])), np.ones(len(tw), bool)
        lo, hi = float(tw.min()), float(tw.max())
        n_seg = 1 if not self.segment_s else max(1, int(round((hi - lo) / self.segment_s)))
        n_seg = min(n_seg, max(1, len(tw) // 3))
        knots = np.linspace(lo, hi, n_seg + 1)
        # hat-function basis: δ(t) = Σ δ_k φ_k(t)
        basis = np.stack([np.interp(tw, knots, np.eye(len(knots))[k]) for k in range(len(knots))], 1)
        used = np.ones(len(tw), bool)
        for _ in range(5):
            coef, *_ = np.linalg.lstsq(basis[used], lw[used], rcond=None)
            r = lw - basis @ coef
            sigma = 1.4826 * np.median(np.abs(r[used] - np.median(r[used])))
            new = np.abs(r) <= max(4 * sigma, 1e-3)
            if new.sum() < 2 or np.array_equal(new, used):
                break
            used = new
        return ClockModel(knots, coef), used

    # ---------------------------------------------------------------- resampling
    def transform(self, recording: Recording) -> Recording:
        """The recording's streams resampled onto the reference stream's timestamps
        (those inside the interval every unit covers); truth sliced to match."""
        if not hasattr(self, "clocks_"):
            raise DataError("TimeAligner.transform before fit")
        from scipy.interpolate import CubicSpline

        streams = recording.streams
        ref = streams[0]
        t_ref_of = [c.ref_time(s.t) for c, s in zip(self.clocks_, streams)]
        lo = max(t[0] for t in t_ref_of)
        hi = min(t[-1] for t in t_ref_of)
        keep = (ref.t >= lo) & (ref.t <= hi)
        i0, i1 = int(np.argmax(keep)), int(len(keep) - np.argmax(keep[::-1]))
        t_common = ref.t[i0:i1]
        out = [ref.slice(i0, i1)]
        for s, tr in zip(streams[1:], t_ref_of[1:]):
            def res(x):
                return None if x is None else CubicSpline(tr, x, axis=0)(t_common)
            out.append(dataclasses.replace(s, t=t_common, gyro=res(s.gyro), accel=res(s.accel), mag=res(s.mag)))
        meta = dict(recording.metadata)
        meta["alignment"] = {"reference": ref.name, "streams": self.report_, "grid_hz": self.grid_hz_,
                             "window_s": self.window_s_,
                             "trimmed_samples": [i0, int(len(ref.t) - i1)]}
        truth = slice_truth(recording.truth, i0, i1, len(ref.t))
        return dataclasses.replace(recording, streams=tuple(out), truth=truth, metadata=meta)

    def fit_transform(self, recording: Recording) -> Recording:
        paths = [recording.source.path or None] * len(recording.streams)
        return self.fit(recording.streams, paths).transform(recording)


def slice_truth(truth: GroundTruth | None, i0: int, i1: int, n: int) -> GroundTruth | None:
    """Truth restricted to primary samples ``i0:i1`` (of ``n``)."""
    if truth is None or (i0 == 0 and i1 == n):
        return truth
    kw = {}
    if truth.position is not None and len(truth.position_t) == n:
        kw.update(position_t=truth.position_t[i0:i1], position=truth.position[i0:i1])
    zv = {k: v[i0:i1] for k, v in truth.zero_velocity.items() if len(v) == n}
    kw["extras"] = {k: (v[i0:i1] if v.ndim and len(v) == n else v) for k, v in truth.extras.items()}
    if truth.footprint_indices is not None:
        m = (truth.footprint_indices >= i0) & (truth.footprint_indices < i1)
        kw.update(footprint_indices=truth.footprint_indices[m] - i0, footprints=truth.footprints[m])
    steps = None
    if truth.step_events is not None:
        ev = truth.step_events
        steps = ev[(ev[:, 0] >= i0) & (ev[:, 1] < i1)] - i0  # end inclusive
    if "truth" in zv:
        steps = step_events_from_flags(zv["truth"])
    return dataclasses.replace(truth, zero_velocity=zv, step_events=steps, **kw)


def align_recordings(recordings: list[Recording], aligner: TimeAligner | None = None) -> Recording:
    """Merge the streams of several recordings of one motion into one aligned array
    recording (reference: the first stream of the first recording, whose truth and
    metadata are kept). Stream names are made unique (``imuK``) when they collide."""
    if not recordings:
        raise DataError("no recordings to align")
    streams: list[ImuStream] = []
    paths: list[str | None] = []
    owner: dict[str, str] = {}  # stream name -> the file it came from, for the errors
    for k, rec in enumerate(recordings):
        for j, s in enumerate(rec.streams):
            name = s.name if all(s.name != o.name for o in streams) else f"imu{k}_{j}"
            streams.append(dataclasses.replace(s, name=name))
            paths.append(rec.source.path or None)
            owner[name] = rec.source.path
    merged = dataclasses.replace(recordings[0], streams=tuple(streams))
    aligner = aligner or TimeAligner()
    try:
        return aligner.fit(merged.streams, paths).transform(merged)
    except DataError as exc:
        if exc.path is not None:
            raise
        named = [n for n in owner if f"stream {n!r}" in exc.message]
        path = owner[named[0]] if named and owner[named[0]] else "; ".join(p for p in owner.values() if p)
        raise DataError(exc.message, path=path or None, sample=exc.sample) from None


__all__ = ["ClockModel", "TimeAligner", "align_recordings", "slice_truth"]
