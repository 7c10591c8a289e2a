"""Scoring stance flags against reference labels.

``score_stance(flags, reference, rate_hz)`` compares per-sample stance flags with a
reference given either as per-sample flags (pyshoe-vicon's ``zv_vicon_opt``) or as
(K, 2) ``[start, stop)`` sample intervals (step events, e.g. voisard-gait):

* sample-wise precision ``TP/(TP+FP)``, recall ``TP/(TP+FN)`` and F1, stance being
  the positive class;
* event-wise timing: each reference stance is matched to the detected stance that
  overlaps it most; onset error = detected start - reference start, offset error
  = detected stop - reference stop (positive: late), in samples and seconds.
  Reference stances without an overlapping detection count as missed, detected
  stances overlapping no reference stance as false.

Reference labels derived from motion capture flicker (pyshoe-vicon's
``zv_vicon_opt`` splits a stance into many pieces); ``merge_gap_s`` closes gaps
shorter than that in both the flags and the reference before the event matching
(the sample-wise scores always use the flags as given).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from footnav.data.model import intervals
from footnav.errors import DataError


@dataclass(frozen=True)
class StanceScore:
    """Result of :func:`score_stance`; times in seconds, ``nan`` when undefined."""

    precision: float
    recall: float
    f1: float
    n_reference: int
    n_detected: int
    n_matched: int
    n_missed: int
    n_false: int
    onset_error_mean_s: float
    onset_error_mad_s: float
    offset_error_mean_s: float
    offset_error_mad_s: float

    def to_dict(self) -> dict:
        return asdict(self)


def _as_flags(reference, n: int) -> np.ndarray:
    ref = np.asarray(reference)
    if ref.ndim == 1:
        if ref.shape[0] != n:
            raise DataError(f"reference labels have {ref.shape[0]} samples, flags have {n}")
        return ref.astype(bool)
    if ref.ndim == 2 and ref.shape[1] == 2:
        iv = ref.astype(np.int64)
        if iv.size and (iv.min() < 0 or iv.max() > n or np.any(iv[:, 1] < iv[:, 0])):
            raise DataError(f"reference intervals must satisfy 0 ≤ start ≤ stop ≤ {n}")
        diff = np.zeros(n + 1, np.int64)
        np.add.at(diff, iv[:, 0], 1)
        np.add.at(diff, iv[:, 1], -1)
        return np.cumsum(diff[:n]) > 0
    raise DataError(f"reference must be (N,) flags or (K, 2) intervals, got shape {ref.shape}")


def match_intervals(detected: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(K_ref,) index of the detected interval overlapping each reference interval
    most, -1 when none overlaps. Both are (K, 2) ``[start, stop)`` arrays."""
    if len(reference) == 0 or len(detected) == 0:
        return np.full(len(reference), -1)
    lo = np.maximum(reference[:, None, 0], detected[None, :, 0])
    hi = np.minimum(reference[:, None, 1], detected[None, :, 1])
    overlap = np.maximum(hi - lo, 0)
    best = np.argmax(overlap, axis=1)
    return np.where(overlap[np.arange(len(reference)), best] > 0, best, -1)


def merge_gaps(flags: np.ndarray, max_gap: int) -> np.ndarray:
    """``flags`` with interior False runs of at most ``max_gap`` samples set True."""
    out = np.asarray(flags, bool).copy()
    if max_gap <= 0:
        return out
    gaps = intervals(~out)
    interior = (gaps[:, 0] > 0) & (gaps[:, 1] < out.shape[0]) & (gaps[:, 1] - gaps[:, 0] <= max_gap)
    for a, b in gaps[interior]:  # loops over gaps, not samples
        out[a:b] = True
    return out


def score_stance(flags, reference, rate_hz: float, merge_gap_s: float = 0.0) -> StanceScore:
    """Score stance ``flags`` (N,) against ``reference`` (module docstring)."""
    det = np.asarray(flags, bool)
    if det.ndim != 1:
        raise DataError(f"stance flags must be (N,), got shape {det.shape}")
    if not rate_hz > 0:
        raise DataError(f"rate_hz must be positive, got {rate_hz!r}")
    ref = _as_flags(reference, det.shape[0])
    tp = int(np.sum(det & ref))
    fp = int(np.sum(det & ~ref))
    fn = int(np.sum(~det & ref))
    precision = tp / (tp + fp) if tp + fp else float("nan")
    recall = tp / (tp + fn) if tp + fn else float("nan")
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else float("nan")

    gap = int(round(merge_gap_s * rate_hz))
    det_iv, ref_iv = intervals(merge_gaps(det, gap)), intervals(merge_gaps(ref, gap))
    match = match_intervals(det_iv, ref_iv)
    ok = match >= 0
    hit = det_iv[match[ok]]
    onset = (hit[:, 0] - ref_iv[ok, 0]) / rate_hz
    offset = (hit[:, 1] - ref_iv[ok, 1]) / rate_hz
    used = np.zeros(len(det_iv), bool)
    if len(det_iv) and len(ref_iv):
        lo = np.maximum(det_iv[:, None, 0], ref_iv[None, :, 0])
        hi = np.minimum(det_iv[:, None, 1], ref_iv[None, :, 1])
        used = (hi > lo).any(axis=1)

    def mean(x):
        return float(np.mean(x)) if len(x) else float("nan")

    return StanceScore(
        precision=precision, recall=recall, f1=f1,
        n_reference=len(ref_iv), n_detected=len(det_iv), n_matched=int(ok.sum()),
        n_missed=int((~ok).sum()), n_false=int((~used).sum()),
        onset_error_mean_s=mean(onset), onset_error_mad_s=mean(np.abs(onset)),
        offset_error_mean_s=mean(offset), offset_error_mad_s=mean(np.abs(offset)),
    )


__all__ = ["StanceScore", "score_stance", "match_intervals", "merge_gaps"]
