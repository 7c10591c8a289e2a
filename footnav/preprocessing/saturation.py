"""Gyro range clipping: find it in the data and restore the clipped peaks.

A foot-mounted gyro meets its range in every swing of a brisk walk: the pitch rate
of a foot peaks at 8-12 rad/s, and common MEMS ranges end near 5.2, 8.7 or 10.5
rad/s (±300, ±500, ±600 °/s). Clipped samples lose rotation: a run of 20 samples
at 200 Hz clipped 2 rad/s below the true peak loses ~0.2 rad of pitch. Stance
updates restore the tilt, but when the foot is rolled or yawed the lost rotation
also has a heading part, which nothing observes: one saturated stride after another
bends the path.

**Detection** (per axis and sign, from the recording itself): after factory
calibration a clipped channel is not flat but piles up in a narrow band just
below its extreme. The channel is taken as clipped when at least ``min_peaks``
separate runs of samples reach the band ``(max - band, max]``, that band holds
at least ``pile_ratio`` × as many samples as the band of the same width below it,
and the curve fitted to the flanks of those runs rises above their highest
samples (by a median of ``min_excess``). A smooth, unclipped tail has fewer
samples near its extreme than below it, its few highest peaks differ in height,
and their flanks predict their tops. ``levels`` can instead give the clip
levels explicitly.

**Restoration**: each run of samples beyond ``max - band`` is replaced, where the
fit exceeds the measurement, by a curve fitted to the ``neighbours`` samples on
each side of the run (least squares, sample index as abscissa), capped at
``max_gain`` × the level. The default curve is a Gaussian pulse (a parabola in
the log of the rate, the classic peak interpolation), which fits the bell-shaped
rate peaks of a swing; a parabola in the rate itself under-restores them (its
flanks curve less than the peak). It does
not know the true peak, so it restores most, not all, of the lost angle.

Units: rad/s throughout; the stream's other channels pass through unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, Sequence

import numpy as np

from footnav.base import Algorithm, as_parameter_object
from footnav.data.model import ImuStream, intervals
from footnav.data.validation import clipping
from footnav.data.validation.clipping import CHANNELS, _flank_fit, clip_level
from footnav.errors import ConfigError

def _restore_runs(x: np.ndarray, level: float, neighbours: int, degree: int, cap: float,
                  shape: str = "gaussian") -> tuple[np.ndarray, int]:
    """``x`` (signed so the clip is at +level) with every run beyond ``level``
    re-fitted; returns the new channel and the number of samples raised."""
    out = x.copy()
    raised = 0
    for s, e in intervals(x > level):
        fit = _flank_fit(x, s, e, neighbours, degree, shape)
        if fit is None or fit is False:
            continue
        fit = np.minimum(fit, cap)
        up = fit > out[s:e]
        out[s:e] = np.where(up, fit, out[s:e])
        raised += int(np.count_nonzero(up))
    return out, raised


@dataclass
class GyroDesaturation(Algorithm):
    """Restore gyro peaks clipped at the sensor's range (module docstring).

    Parameters
    ----------
    levels: ``"auto"`` (detect per channel), or six clip levels in rad/s in the
        order x+, x-, y+, y- , z+, z- (magnitudes; ``None`` for an unclipped channel).
    band: width of the pile-up band below a channel's extreme, rad/s.
    min_peaks: separate runs that must reach the band.
    pile_ratio: band count over the count of the band below, at least.
    min_level: channels whose extreme stays below this (rad/s) are never clipped.
    min_excess: median rise, rad/s, of the flank-fitted peaks above the measured
        ones that marks the peaks as cut (:func:`clip_level`).
    neighbours: samples on each side of a run the curve is fitted to.
    shape: ``"gaussian"`` (a parabola in log rate: a bell-shaped pulse) or
        ``"polynomial"`` (of ``degree``) for the restored peak.
    degree: polynomial degree (``shape="polynomial"``).
    max_gain: restored magnitudes are capped at this × the level (1.3: on
        pyshoe-vicon and llio-own higher caps made the paths worse, a sign that
        the extrapolated peaks then overshoot).

    Results (after :meth:`run`): ``stream_`` (the restored stream), ``levels_``
    ((6,) clip levels found or given, NaN where none), ``saturated_`` ((N, 3) bool,
    samples beyond a level), ``restored_`` (number of samples raised).
    """

    name: ClassVar[str] = "gyro-desaturation"
    levels: str | Sequence[float | None] = "auto"
    band: float = clipping.BAND
    min_peaks: int = clipping.MIN_PEAKS
    pile_ratio: float = clipping.PILE_RATIO
    min_level: float = clipping.MIN_LEVEL
    min_excess: float = clipping.MIN_EXCESS
    neighbours: int = clipping.NEIGHBOURS
    shape: str = "gaussian"
    degree: int = 2
    max_gain: float = 1.3

    def __post_init__(self) -> None:
        if isinstance(self.levels, str):
            if self.levels != "auto":
                raise ConfigError(f"gyro-desaturation: levels must be 'auto' or six numbers, got {self.levels!r}")
        else:
            lv = list(self.levels)
            if len(lv) != 6 or any(v is not None and not (np.isfinite(v) and v > 0) for v in lv):
                raise ConfigError(
                    "gyro-desaturation: levels must be six positive rad/s values (x+, x-, y+, y-, z+, z-) "
                    f"or None for unclipped channels, got {self.levels!r}"
                )
        for key in ("band", "min_level", "max_gain"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"gyro-desaturation: {key} must be > 0, got {getattr(self, key)!r}")
        if int(self.neighbours) < 1 or int(self.degree) < 0 or int(self.min_peaks) < 1:
            raise ConfigError("gyro-desaturation: neighbours and min_peaks must be ≥ 1 and degree ≥ 0")
        if self.shape not in ("gaussian", "polynomial"):
            raise ConfigError(f"gyro-desaturation: shape must be 'gaussian' or 'polynomial', got {self.shape!r}")
        if not self.max_gain >= 1:
            raise ConfigError(f"gyro-desaturation: max_gain must be ≥ 1, got {self.max_gain!r}")

    def find_levels(self, gyro: np.ndarray) -> np.ndarray:
        """(6,) clip level per channel (rad/s magnitudes, NaN where unclipped)."""
        gyro = np.asarray(gyro, float)
        if not isinstance(self.levels, str):
            return np.array([np.nan if v is None else float(v) for v in self.levels])
        return clipping.find_clip_levels(gyro, self.band, int(self.min_peaks), self.pile_ratio, self.min_level,
                                         int(self.neighbours), self.shape, int(self.degree), self.min_excess)

    def apply(self, stream: ImuStream) -> ImuStream:
        """``stream`` with its clipped gyro peaks restored (itself when none)."""
        gyro = np.asarray(stream.gyro, float)
        levels = self.find_levels(gyro)
        new = gyro.copy()
        saturated = np.zeros(gyro.shape, bool)
        restored = 0
        for (axis, sign), level in zip(CHANNELS, levels):
            if not np.isfinite(level):
                continue
            x = sign * new[:, axis]
            saturated[:, axis] |= x > level
            x, raised = _restore_runs(x, level, int(self.neighbours), int(self.degree), self.max_gain * level, self.shape)
            new[:, axis] = sign * x
            restored += raised
        self.levels_, self.saturated_, self.restored_ = levels, saturated, restored
        if not restored:
            return stream
        return dataclasses.replace(stream, gyro=new)

    def run(self, stream: ImuStream):
        self.stream_ = self.apply(stream)
        return self


def as_desaturation(value, owner: str) -> GyroDesaturation | None:
    """An estimator's ``desaturation`` setting from what a user may give: None or
    False (off), True (on with defaults), a dict of :class:`GyroDesaturation`
    parameters (from ``--set desaturation='{"band": 0.2}'``) or the object
    (:func:`footnav.base.as_parameter_object`)."""
    return as_parameter_object(value, GyroDesaturation, owner, "desaturation")


def desaturate_recording(recording, desaturation: GyroDesaturation | None):
    """``recording`` with every stream's gyro restored by ``desaturation`` (the
    recording itself when None or when nothing was clipped). The object's results
    (``levels_``, ...) then describe the last stream."""
    if desaturation is None:
        return recording
    streams = [desaturation.apply(s) for s in recording.streams]
    if all(a is b for a, b in zip(streams, recording.streams)):
        return recording
    return recording.with_streams(streams)


__all__ = ["CHANNELS", "GyroDesaturation", "as_desaturation", "clip_level", "desaturate_recording"]
