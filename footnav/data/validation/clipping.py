"""Gyro range clipping found in the data (detection only; the restoration is
:class:`footnav.preprocessing.saturation.GyroDesaturation`, whose module docstring
gives the model). Lives in the data layer so that validation can warn about
clipped channels without depending on the preprocessing layer. Units: rad/s.
"""

from __future__ import annotations

import numpy as np

from footnav.data.model import intervals

#: defaults shared by :class:`~footnav.preprocessing.saturation.GyroDesaturation`
#: and the validation warning (see that class for why each value)
BAND = 0.3
MIN_PEAKS = 3
PILE_RATIO = 2.0
MIN_LEVEL = 2.0
MIN_EXCESS = 0.15
NEIGHBOURS = 3

#: channel order of ``levels`` and ``levels_``: (axis, sign)
CHANNELS = ((0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1))


def clip_level(x: np.ndarray, band: float, min_peaks: int, pile_ratio: float, min_level: float,
               neighbours: int = 3, shape: str = "gaussian", degree: int = 2, min_excess: float = 0.15) -> float | None:
    """The clip level of one signed channel ``x`` (its values, rad/s, positive
    towards the extreme examined): ``max(x) - band`` when the samples pile up below
    the maximum as described in the module docstring, else None.

    Besides the pile-up, the peaks must be cut: the curve fitted to the flanks of
    each run reaching the band (as in the restoration) must rise above the run's
    highest sample by a median of at least ``min_excess`` rad/s. A smooth peak's
    flanks predict its top; a clipped one's predict a higher top. This keeps
    peaks of equal height (a metronome gait, a synthetic sine) from passing as
    clipped, which the pile-up alone would not."""
    x = np.asarray(x, float)
    if x.size == 0:
        return None
    top = float(np.max(x))
    if not top > min_level:
        return None
    level = top - band
    in_band = x > level
    below = int(np.count_nonzero((x > level - band) & ~in_band))
    n_band = int(np.count_nonzero(in_band))
    runs = intervals(in_band)
    if len(runs) < min_peaks or n_band < pile_ratio * max(below, 1):
        return None
    excess = []
    for s, e in runs:
        fit = _flank_fit(x, s, e, neighbours, degree, shape)
        if fit is not False:
            excess.append(-np.inf if fit is None else float(np.max(fit) - np.max(x[s:e])))
    if len(excess) < min_peaks or not np.median(excess) >= min_excess:
        return None
    return level


def _extrapolate(idx: np.ndarray, y: np.ndarray, at: np.ndarray, degree: int, shape: str) -> np.ndarray | None:
    """Values at ``at`` of the curve fitted to ``(idx, y)``: a polynomial of
    ``degree``, or for ``shape="gaussian"`` a parabola in log(y) (a Gaussian pulse,
    exact for a bell-shaped peak; None when a neighbour is not positive or the fit
    does not curve down)."""
    idx = idx.astype(float)
    if shape == "polynomial":
        return np.polyval(np.polyfit(idx, y, degree), at)
    if np.any(y <= 0):
        return None
    c = np.polyfit(idx, np.log(y), 2)
    if not c[0] < 0:
        return None
    return np.exp(np.polyval(c, at))


def _flank_fit(x: np.ndarray, s: int, e: int, neighbours: int, degree: int, shape: str):
    """The curve fitted to the ``neighbours`` samples on each side of the run
    ``x[s:e]``, evaluated on the run: an array, None when the shape does not fit
    (:func:`_extrapolate`), False when the run has too few neighbours (at the very
    start or end of the recording)."""
    idx = np.r_[max(0, s - neighbours):s, e:min(x.shape[0], e + neighbours)]
    if len(idx) < (degree if shape == "polynomial" else 2) + 2:
        return False
    return _extrapolate(idx, x[idx], np.arange(s, e, dtype=float), degree, shape)


def find_clip_levels(gyro: np.ndarray, band: float = BAND, min_peaks: int = MIN_PEAKS,
                     pile_ratio: float = PILE_RATIO, min_level: float = MIN_LEVEL, neighbours: int = NEIGHBOURS,
                     shape: str = "gaussian", degree: int = 2, min_excess: float = MIN_EXCESS) -> np.ndarray:
    """(6,) clip level per channel of ``gyro`` (N, 3) rad/s in :data:`CHANNELS`
    order (magnitudes, NaN where unclipped)."""
    gyro = np.asarray(gyro, float)
    return np.array([
        np.nan if (lv := clip_level(sign * gyro[:, axis], band, int(min_peaks), pile_ratio, min_level,
                                    int(neighbours), shape, int(degree), min_excess)) is None else lv
        for axis, sign in CHANNELS
    ])


__all__ = ["BAND", "CHANNELS", "clip_level", "find_clip_levels"]
