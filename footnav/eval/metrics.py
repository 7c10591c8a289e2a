"""Accuracy metrics of an estimated trajectory against whatever truth a recording has.

All distances are in metres and horizontal (x, y) unless said otherwise: foot
navigation is judged on the floor plan, and the vertical is observable from
gravity. Angles are in radians inside; :func:`evaluate` reports a few in degrees
with the unit in the key name.

Array metrics take per-sample positions of the *same instants* (``(N, 2|3)``,
estimate first, truth second); :func:`estimate_at_truth` resamples a trajectory at
the truth's times. Alignment (rotation about the vertical plus translation) is in
:mod:`footnav.eval.alignment`.

=====================  ====================================================================
metric                 definition
=====================  ====================================================================
``pyshoe_error``       the pyshoe authors' evaluation: paths shifted to start at the origin,
                       estimate turned about the vertical so its first sample ≥ 0.8 m from
                       the start points like the truth's sample of the same index, then
                       ``mean_i sqrt((dx_i² + dy_i²) / 2)``
``ate_horizontal``     RMSE ``sqrt(mean_i (dx_i² + dy_i²))`` after the least-squares (Umeyama)
                       yaw + translation over the whole path
``relative_error``     RMSE of the displacement over every stretch of ``distance_m`` of truth
                       path, estimate displacements turned by the whole-path alignment yaw
``end_error``          horizontal distance of the last sample from the first (closed loops),
                       also in % of the distance travelled
``footprint_rmse``     RMSE of the estimate at the footprint samples (the mean position of
                       the stance containing the sample, else the sample) against the
                       measured footprints, after yaw + translation alignment
``pyshoe_yaw_offset``  the pyshoe alignment's yaw minus the whole-path (Umeyama) yaw, rad in
                       (-π, π]: how far the early path's heading differs from the path's
                       overall heading. Explains a pyshoe error far above the ATE
``heading_drift``      slope (rad/s) of the heading difference between estimated and true
                       displacement directions over ~1 m stretches, Theil-Sen line
``step_count_error``   estimated number of stances minus the truth's number of steps
=====================  ====================================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from footnav.data.model import GroundTruth, Recording, Trajectory, intervals
from footnav.errors import DataError
from footnav.eval.alignment import _as_points, _paired, align_first_distance, align_yaw_translation

PYSHOE_ALIGN_DISTANCE_M = 0.8
RELATIVE_ERROR_DISTANCE_M = 5.0
TRUTH_DECIMATION_S = 0.2
HEADING_DRIFT_MAX_SEGMENTS = 1500


# --------------------------------------------------------------------------- arrays
def pyshoe_error(est, true, distance_m: float = PYSHOE_ALIGN_DISTANCE_M) -> float:
    """The pyshoe-style error, m (see the module table): the published ``trial_error``.

    ``est`` (N, 2|3) estimated and ``true`` (N, 2|3) reference positions of the same
    N samples. Only x and y enter the error: per sample ``sqrt(((dx² + dy²) / 2))``
    (the root of the mean over the two horizontal axes), averaged over samples.
    """
    e, g = _paired(est, true)
    aligned = align_first_distance(e, g, distance_m).apply(e)
    d = aligned[:, :2] - g[:, :2]
    return float(np.mean(np.sqrt(np.mean(d**2, axis=1))))


def pyshoe_yaw_offset(est, true, distance_m: float = PYSHOE_ALIGN_DISTANCE_M) -> float:
    """Yaw of :func:`pyshoe_error`'s first-``distance_m`` alignment minus the yaw of
    the whole-path least-squares alignment, rad, wrapped to (-π, π]. Zero when the
    estimate is a rigid copy of the truth; a gradual heading drift shows as an
    offset of the early heading, which the pyshoe error then spreads over the
    whole path (≈ offset × distance from the start)."""
    e, g = _paired(est, true)
    d = align_first_distance(e, g, distance_m).yaw - align_yaw_translation(e, g).yaw
    return float(np.arctan2(np.sin(d), np.cos(d)))


def horizontal_errors(est, true) -> np.ndarray:
    """(N,) horizontal error per sample after whole-path yaw + translation alignment."""
    e, g = _paired(est, true)
    aligned = align_yaw_translation(e, g).apply(e)
    return np.linalg.norm(aligned[:, :2] - g[:, :2], axis=1)


def ate_horizontal(est, true) -> float:
    """Absolute trajectory error, m: horizontal RMSE after the least-squares rotation
    about the vertical plus translation (Umeyama, no scale)."""
    err = horizontal_errors(est, true)
    return float(np.sqrt(np.mean(err**2)))


def _cumulative_length(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1))])


def relative_error(est, true, distance_m: float = RELATIVE_ERROR_DISTANCE_M) -> float | None:
    """Relative error over ``distance_m`` of walked (truth) distance, m.

    For every start sample ``i`` the end ``j`` is the first sample with at least
    ``distance_m`` of truth path after it; the error of the stretch is
    ``|R (e_j - e_i) - (g_j - g_i)|`` with ``R`` the whole-path alignment rotation.
    Returns the RMSE over all stretches, or None when the truth path is shorter.
    """
    if distance_m <= 0:
        raise DataError(f"relative error distance must be positive, got {distance_m}")
    e, g = _paired(est, true)
    s = _cumulative_length(g)
    i = np.arange(len(g))
    j = np.searchsorted(s, s + distance_m, side="left")
    ok = j < len(g)
    if not np.any(ok):
        return None
    i, j = i[ok], j[ok]
    R = align_yaw_translation(e, g).matrix[:2, :2]
    de = (e[j, :2] - e[i, :2]) @ R.T
    dg = g[j, :2] - g[i, :2]
    return float(np.sqrt(np.mean(np.sum((de - dg) ** 2, axis=1))))


def heading_drift(est, true, t, segment_m: float = 1.0) -> float | None:
    """Heading drift rate, rad/s (positive: the estimate turns clockwise seen from
    above, i.e. towards +y of NED, faster than the truth).

    The truth path is cut into consecutive stretches of at least ``segment_m``; the
    angle between the estimated and the true displacement of each stretch, unwrapped,
    is fitted by a robust (Theil-Sen) line against the stretch's mid time, so a few
    stretches cut across a sharp turn do not steer it. Its constant part is the
    initial heading offset (irrelevant), the slope is the drift. None when fewer than
    three stretches exist.
    """
    e, g = _paired(est, true)
    t = np.asarray(t, dtype=float)
    if t.shape != (len(e),):
        raise DataError(f"heading drift needs one time per sample: {t.shape} for {len(e)} samples")
    s = _cumulative_length(g)
    marks = np.arange(0.0, s[-1] + 1e-12, segment_m)
    k = np.unique(np.searchsorted(s, marks, side="left"))
    k = k[k < len(g)]
    if len(k) < 4:
        return None
    de = np.diff(e[k, :2], axis=0)
    dg = np.diff(g[k, :2], axis=0)
    moved = (np.linalg.norm(de, axis=1) > 0) & (np.linalg.norm(dg, axis=1) > 0)
    if np.count_nonzero(moved) < 3:
        return None
    diff = np.arctan2(de[:, 1], de[:, 0]) - np.arctan2(dg[:, 1], dg[:, 0])
    diff = np.unwrap(np.arctan2(np.sin(diff), np.cos(diff))[moved])
    tm = 0.5 * (t[k[:-1]] + t[k[1:]])[moved]
    if np.ptp(tm) == 0:
        return None
    if len(tm) > HEADING_DRIFT_MAX_SEGMENTS:  # Theil-Sen is quadratic in the number of stretches
        keep = np.linspace(0, len(tm) - 1, HEADING_DRIFT_MAX_SEGMENTS).round().astype(int)
        tm, diff = tm[keep], diff[keep]
    from scipy.stats import theilslopes

    return float(theilslopes(diff, tm - tm[0])[0])


def path_length(path, decimate: int = 1) -> float:
    """Horizontal distance travelled, m.

    ``path`` is a :class:`Trajectory` (its stance-to-stance step length,
    :meth:`Trajectory.path_length`) or (N, 2|3) positions (sum of horizontal
    segment lengths over every ``decimate``-th sample, which keeps motion-capture
    jitter from adding length).
    """
    if isinstance(path, Trajectory):
        return path.path_length()
    p = _as_points(path, "path")
    if len(p) < 2:
        return 0.0
    idx = np.unique(np.concatenate([np.arange(0, len(p), max(1, int(decimate))), [len(p) - 1]]))
    return float(_cumulative_length(p[idx])[-1])


# --------------------------------------------------------------------- trajectories
def end_error(traj: Trajectory, distance_m: float | None = None) -> tuple[float, float | None]:
    """Loop-closure error of a walk that ends where it started.

    Returns (metres, percent of ``distance_m``): the horizontal distance of the last
    sample from the first. ``distance_m`` defaults to the estimate's own path length;
    the percentage is None when the distance is zero.
    """
    p = traj.position
    metres = float(np.linalg.norm(p[-1, :2] - p[0, :2]))
    dist = path_length(traj) if distance_m is None else float(distance_m)
    return metres, (100.0 * metres / dist if dist > 0 else None)


def stance_positions_at(traj: Trajectory, indices) -> np.ndarray:
    """(K, 3) the estimate at sample ``indices``: the mean position of the stance
    containing each sample, or the sample's own position when it is in no stance."""
    idx = np.asarray(indices, dtype=np.int64)
    n = traj.n_samples
    if np.any((idx < 0) | (idx >= n)):
        bad = int(idx[(idx < 0) | (idx >= n)][0])
        raise DataError(f"footprint sample index {bad} is outside the trajectory's {n} samples")
    iv = traj.stance_intervals()
    out = traj.position[idx].copy()
    if len(iv):
        k = np.searchsorted(iv[:, 0], idx, side="right") - 1
        inside = (k >= 0) & (idx < iv[np.maximum(k, 0), 1])
        out[inside] = traj.step_positions()[k[inside]]
    return out


def footprint_rmse(traj: Trajectory, truth: GroundTruth) -> float | None:
    """Horizontal RMSE of the estimated footprints against the measured ones after
    yaw + translation alignment, m; None when the truth has no footprints (or fewer
    than two)."""
    if truth is None or truth.footprints is None or len(truth.footprints) < 2:
        return None
    est = stance_positions_at(traj, truth.footprint_indices)
    return ate_horizontal(est[:, :2], truth.footprints[:, :2])


def true_step_count(truth: GroundTruth | None) -> int | None:
    """Number of steps the truth knows of: step events, else measured footprints,
    else stances of a zero-velocity label (``vicon`` preferred); None otherwise."""
    if truth is None:
        return None
    if truth.step_events is not None:
        return int(len(truth.step_events))
    if truth.footprints is not None:
        return int(len(truth.footprints))
    if truth.zero_velocity:
        return int(len(intervals(truth.zero_velocity[preferred_label(truth)])))
    return None


def preferred_label(truth: GroundTruth) -> str | None:
    """The zero-velocity label to trust most: one named after motion capture
    (``vicon``...), else the first by name; None without labels."""
    if not truth.zero_velocity:
        return None
    names = sorted(truth.zero_velocity)
    return next((n for n in names if n.startswith("vicon")), names[0])


def step_count_error(traj: Trajectory, truth: GroundTruth | None) -> int | None:
    """Estimated number of stances minus :func:`true_step_count`; None without truth."""
    n_true = true_step_count(truth)
    return None if n_true is None else int(len(traj.stance_intervals()) - n_true)


def estimate_at_truth(traj: Trajectory, truth: GroundTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, est, true): the estimate linearly interpolated at the truth's position
    times within the trajectory's time span, and the finite truth positions there."""
    if truth is None or truth.position is None:
        raise DataError("the recording has no truth positions")
    tt = truth.position_t
    keep = (tt >= traj.t[0]) & (tt <= traj.t[-1]) & np.all(np.isfinite(truth.position), axis=1)
    if truth.position_valid is not None:  # truth glitches masked by data.validation.mask_truth_glitches
        keep &= truth.position_valid
    if np.count_nonzero(keep) < 2:
        raise DataError("the truth positions do not overlap the trajectory in time")
    tt = tt[keep]
    est = np.column_stack([np.interp(tt, traj.t, traj.position[:, k]) for k in range(3)])
    return tt, est, truth.position[keep]


def error_over_time(traj: Trajectory, recording: Recording) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, horizontal error) after whole-path alignment against the truth positions,
    else against the footprints (at their sample times); None without such truth."""
    truth = recording.truth
    if truth is not None and truth.position is not None:
        tt, est, true = estimate_at_truth(traj, truth)
        return tt, horizontal_errors(est, true)
    if truth is not None and truth.footprints is not None and len(truth.footprints) >= 2:
        est = stance_positions_at(traj, truth.footprint_indices)
        return traj.t[truth.footprint_indices], horizontal_errors(est[:, :2], truth.footprints[:, :2])
    return None


def truth_distance(recording: Recording) -> tuple[float | None, str | None]:
    """(distance walked, source): the stated path length, else the truth positions'
    horizontal length (decimated to ``TRUTH_DECIMATION_S``), else the footprints'."""
    truth = recording.truth
    if truth is None:
        return None, None
    if truth.path_length_m is not None:
        return float(truth.path_length_m), "truth_path_length"
    if truth.position is not None:
        fin = np.all(np.isfinite(truth.position), axis=1)
        if np.count_nonzero(fin) >= 2:
            tt = truth.position_t[fin]
            step = max(1, int(round(TRUTH_DECIMATION_S / max(np.median(np.diff(tt)), 1e-9))))
            return path_length(truth.position[fin], decimate=step), "truth_position"
    if truth.footprints is not None and len(truth.footprints) >= 2:
        return path_length(truth.footprints[:, :2]), "footprints"
    return None, None


# ---------------------------------------------------------------------- everything
def evaluate(traj: Trajectory, recording: Recording) -> dict[str, Any]:
    """Every metric the recording's truth allows, as a JSON-ready dict (None where not).

    Keys: ``ate_m`` (trajectory error: only against dense truth positions such as
    motion capture; ``ate_source`` is ``"position"`` then), ``footprint_rmse_m``
    (only against sparse measured footprints), ``truth_kind`` (``"trajectory"``
    when the truth has positions, else ``"footprints"``, else None) and
    ``primary_metric`` (``"ate_m"`` or ``"footprint_rmse_m"`` accordingly: the error
    a comparison ranks by). The two are never merged into one key: a median over
    recordings must not mix VICON-grade positions with a handful of surveyed
    footprints. Further keys: ``pyshoe_m``, ``rpe_5m_m``, ``end_error_m`` and
    ``end_error_pct`` (closed loop: last vs first sample; otherwise the aligned last
    position against the truth's), ``end_error_kind``, ``distance_m`` (truth's
    distance when known, else the estimate's; ``distance_source``),
    ``path_length_m`` (the estimate's), ``steps``, ``steps_true``,
    ``step_count_error``, ``heading_drift_deg_per_min``, ``n_samples``,
    ``duration_s``, ``pyshoe_yaw_offset_deg`` (:func:`pyshoe_yaw_offset`),
    ``frame_warning`` (a message when the estimate's mirror image fits
    the truth far better: a handedness error in a reader; else None).
    """
    if traj.n_samples != recording.primary.n_samples:
        raise DataError(
            f"trajectory has {traj.n_samples} samples but the recording's primary stream has "
            f"{recording.primary.n_samples}", path=recording.source.path or None)
    truth = recording.truth
    out: dict[str, Any] = dict.fromkeys(
        ["ate_m", "ate_source", "truth_kind", "primary_metric", "pyshoe_m", "rpe_5m_m", "footprint_rmse_m",
         "end_error_m",
         "end_error_pct", "end_error_kind", "steps_true", "step_count_error", "heading_drift_deg_per_min",
         "pyshoe_yaw_offset_deg"])
    dist, source = truth_distance(recording)
    out["path_length_m"] = path_length(traj)
    if dist is None:
        dist, source = out["path_length_m"], "estimate"
    out["distance_m"], out["distance_source"] = dist, source
    out["steps"] = int(len(traj.stance_intervals()))
    out["steps_true"] = true_step_count(truth)
    out["step_count_error"] = step_count_error(traj, truth)
    out["n_samples"] = traj.n_samples
    out["duration_s"] = float(traj.t[-1] - traj.t[0])
    drift = None
    if truth is not None and truth.position is not None:
        tt, est, true = estimate_at_truth(traj, truth)
        out["ate_m"], out["ate_source"] = ate_horizontal(est, true), "position"
        out["truth_kind"], out["primary_metric"] = "trajectory", "ate_m"
        out["pyshoe_m"] = pyshoe_error(est, true)
        out["pyshoe_yaw_offset_deg"] = float(np.degrees(pyshoe_yaw_offset(est, true)))
        out["rpe_5m_m"] = relative_error(est, true, RELATIVE_ERROR_DISTANCE_M)
        drift = heading_drift(est, true, tt)
        if not truth.closed_loop:
            aligned = align_yaw_translation(est, true).apply(est)
            out["end_error_m"] = float(np.linalg.norm(aligned[-1, :2] - true[-1, :2]))
            out["end_error_kind"] = "aligned_end_vs_truth"
    if truth is not None and truth.footprints is not None and len(truth.footprints) >= 2:
        out["footprint_rmse_m"] = footprint_rmse(traj, truth)
        est_fp = stance_positions_at(traj, truth.footprint_indices)
        if out["truth_kind"] is None:
            out["truth_kind"], out["primary_metric"] = "footprints", "footprint_rmse_m"
            drift = heading_drift(est_fp[:, :2], truth.footprints[:, :2],
                                  traj.t[truth.footprint_indices], segment_m=0.5)
            if not truth.closed_loop:
                aligned = align_yaw_translation(est_fp[:, :2], truth.footprints[:, :2]).apply(est_fp[:, :2])
                out["end_error_m"] = float(np.linalg.norm(aligned[-1] - truth.footprints[-1, :2]))
                out["end_error_kind"] = "aligned_last_footprint"
    if truth is not None and truth.closed_loop:
        out["end_error_m"], _ = end_error(traj, dist)
        out["end_error_kind"] = "loop_closure"
    if out["end_error_m"] is not None and dist:
        out["end_error_pct"] = 100.0 * out["end_error_m"] / dist
    if drift is not None:
        out["heading_drift_deg_per_min"] = float(np.degrees(drift) * 60.0)
    primary = out[out["primary_metric"]] if out["primary_metric"] else None
    out["frame_warning"] = _handedness_warning(traj, truth, primary)
    return out


def mirrored_ate(traj: Trajectory, truth: GroundTruth) -> float | None:
    """ATE of the estimate mirrored (y → -y) against the truth: a diagnostic only.
    Truth and estimate must share handedness (both right-handed, z down); when the
    mirror image fits far better, a reader converted one of them wrongly."""
    if truth is None:
        return None
    if truth.position is not None:
        _, est, true = estimate_at_truth(traj, truth)
    elif truth.footprints is not None and len(truth.footprints) >= 3:
        est = stance_positions_at(traj, truth.footprint_indices)[:, :2]
        true = truth.footprints[:, :2]
    else:
        return None
    return ate_horizontal(est[:, :2] * np.array([1.0, -1.0]), true[:, :2])


def _handedness_warning(traj: Trajectory, truth: GroundTruth | None, ate: float | None) -> str | None:
    if ate is None or ate < 0.2:
        return None
    mirrored = mirrored_ate(traj, truth)
    if mirrored is not None and mirrored < 0.3 * ate:
        return (f"the mirror image of the estimate fits the truth far better (ATE {mirrored:.3f} m "
                f"against {ate:.3f} m): the truth and the IMU data of this recording seem to differ in "
                f"handedness; check the reader's frame conversion")
    return None


__all__ = [
    "pyshoe_error", "pyshoe_yaw_offset", "ate_horizontal", "horizontal_errors", "relative_error", "heading_drift",
    "path_length", "end_error", "footprint_rmse", "stance_positions_at", "true_step_count",
    "step_count_error", "estimate_at_truth", "mirrored_ate", "error_over_time", "truth_distance", "evaluate",
]
