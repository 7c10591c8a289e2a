"""The smoother's output: per-sample states, biases and marginals from a solved
:class:`~footnav.estimators.graph.problem.GraphProblem`.

Per-sample states come from the keyframes by strapdown integration of the
primary stream (:func:`~footnav.estimators.graph.reconstruct.per_sample_states`);
biases are reported at the middle keyframe of each stance (at most
:data:`MAX_BIAS_REPORTS` of them, evenly spread: biases drift slowly and their
marginals are the costly part of the output), position covariances at every
stance and interpolated between them.
"""

from __future__ import annotations

import gtsam
import numpy as np

from footnav.data.model import Trajectory, intervals
from footnav.data.validation.timing import JOIN_GAP_S
from footnav.detectors.stance_pipeline import supported_stances
from footnav.errors import EstimationError
from footnav.estimators.graph.array import ignored_note
from footnav.estimators.graph.builder import B, X
from footnav.estimators.graph.constraints import snap_note
from footnav.estimators.graph.problem import GraphProblem
from footnav.estimators.graph.reconstruct import interpolate_covariances, per_sample_states
from footnav.rotations import matrix_to_quat

#: most stances at which biases (and their marginal sigmas) are reported
MAX_BIAS_REPORTS = 64

#: a solved speed above this (m/s) anywhere means the solve diverged
DIVERGED_SPEED = 50.0


def report_keyframes(kfs) -> tuple[np.ndarray, np.ndarray]:
    """Keyframe positions reported: ``rep`` (the first and each stance's middle
    keyframe) and ``rep_b`` (at most :data:`MAX_BIAS_REPORTS` of them, for biases)."""
    sids = kfs.stance_id
    rep = [0]
    for sid in range(len(kfs.stances)):
        pos = np.flatnonzero(sids == sid)
        if len(pos):
            rep.append(int(pos[len(pos) // 2]))
    rep = np.unique(np.array(rep, dtype=np.int64))
    rep_b = np.unique(rep[np.round(np.linspace(0, len(rep) - 1, min(len(rep), MAX_BIAS_REPORTS))).astype(int)])
    return rep, rep_b


def reported_stance(problem: GraphProblem, rejected=()) -> np.ndarray:
    """(N,) the stance flags the smoother reports: the problem's flags without the
    stances whose every ZUPT keyframe was rejected (``rejected``: keyframe
    positions whose ZUPT was dropped), by the EKF's rule
    (:func:`~footnav.detectors.stance_pipeline.supported_stances`): a stance the
    estimate did not hold at zero velocity is no step and no footprint. A stance
    too short for a keyframe (no ZUPT at all, nothing rejected) stays reported."""
    kfs = problem.keyframes
    n = len(problem.stance)
    edges = np.zeros(n + 1, np.int64)
    np.add.at(edges, kfs.stances[:, 0], 1)
    np.add.at(edges, kfs.stances[:, 1], -1)
    applied = np.asarray(problem.stance, bool) & (np.cumsum(edges[:n]) == 0)  # stances without keyframes
    kept = kfs.in_stance.copy()
    kept[np.asarray(rejected, dtype=np.int64)] = False
    applied[kfs.index[kept]] = True
    return supported_stances(problem.stance, applied)


def unit_extras(problem: GraphProblem) -> dict[str, np.ndarray]:
    """Per array member: ``noise_scale/<stream>`` (2,) its (accel, gyro) density
    multipliers; ``unit_weight/<stream>`` (1,) its share of the array's IMU
    information, the mean over accel and gyro of ``(1/d_i²) / Σ_j 1/d_j²`` (``d``
    the member's white-noise density: the weight of a weighted mean); with the
    array calibration, ``accel_calibration/<stream>`` and ``gyro_calibration/<stream>``
    (3, 3) the body-frame corrections applied (``x ← A x``)."""
    units, streams = problem.units, problem.streams
    if not units:
        return {}
    da = np.array([u.noise.accel_density for u in units])
    dg = np.array([u.noise.gyro_density for u in units])
    share = 0.5 * ((1 / da**2) / np.sum(1 / da**2) + (1 / dg**2) / np.sum(1 / dg**2))
    out = {}
    for si, (s, u) in enumerate(zip(streams, units)):
        out[f"noise_scale/{s.name}"] = np.array([u.scale[1], u.scale[0]], float)
        out[f"unit_weight/{s.name}"] = np.array([share[si]])
        if problem.calibration is not None:
            out[f"accel_calibration/{s.name}"] = problem.calibration.accel[si]
            out[f"gyro_calibration/{s.name}"] = problem.calibration.gyro[si]
    return out


def trajectory_from(problem: GraphProblem, result, marginals, name: str, estimator: str, settings: dict,
                    relative: bool | None = None, rejected=()) -> Trajectory:
    """The :class:`~footnav.data.model.Trajectory` of a solved problem, on the
    primary stream's own stamps. Positions start at the origin (``relative``;
    default unless the problem is in a map frame given by anchors). Its stance
    flags are :func:`reported_stance` (``rejected``: keyframe positions whose ZUPT
    rejection dropped)."""
    kfs, streams = problem.keyframes, problem.streams
    K = kfs.n
    poses = gtsam.utilities.extractPose3(result)  # rows ordered by key: x0 … x(K-1)
    R_nb = poses[:, :9].reshape(K, 3, 3)
    p_b = poses[:, 9:].copy()
    v_b = gtsam.utilities.extractVectors(result, "v")
    bo = problem.bias_of
    biases = []
    for si in range(len(streams)):
        per_key = np.array([result.atConstantBias(B(si, b)).vector() for b in range(problem.n_bias)])
        biases.append(per_key[bo])
    if np.any(~np.isfinite(p_b)) or np.max(np.abs(v_b)) > DIVERGED_SPEED:
        raise EstimationError(
            f"graph: the solve for {name!r} diverged (velocity {np.max(np.abs(v_b)):.1f} m/s); "
            "check the detector threshold and the sensor units"
        )
    prim = streams[0]
    Rb, vb, pb = per_sample_states(problem.t, prim.gyro, prim.accel, kfs.index, R_nb, v_b, p_b, biases[0][:, 3:],
                                   biases[0][:, :3], problem.R_bs[0], problem.gravity)
    if (not problem.map_frame) if relative is None else relative:
        pb = pb - pb[0].copy()
    extras: dict[str, np.ndarray] = {}
    rep, rep_b = report_keyframes(kfs)
    for si, s in enumerate(streams):
        extras[f"accel_bias/{s.name}"] = biases[si][rep_b, :3]
        extras[f"gyro_bias/{s.name}"] = biases[si][rep_b, 3:]
        extras[f"bias_t/{s.name}"] = prim.t[kfs.index[rep_b]]
    extras.update(unit_extras(problem))
    position_cov = None
    if marginals is not None:
        try:
            position_cov = _marginals(problem, R_nb, rep, rep_b, marginals, extras)
        except RuntimeError as exc:
            raise EstimationError(
                f"graph: covariance of {name!r} is indeterminate ({type(exc).__name__}); "
                "some state is poorly constrained (set compute_covariance=False to skip the marginals)"
            ) from None
    return Trajectory(t=prim.t, position=pb, velocity=vb, attitude=matrix_to_quat(Rb),
                      stance=reported_stance(problem, rejected), position_cov=position_cov, estimator=estimator, settings=settings, extras=extras)


def _marginals(problem: GraphProblem, R_nb, rep, rep_b, marginals, extras) -> np.ndarray:
    """Marginal position covariance (NED) at the report keyframes, interpolated to
    every sample, and the bias sigmas; fills ``extras``."""
    kfs = problem.keyframes
    covs = []
    for k in rep:
        C = marginals.marginalCovariance(X(int(k)))[3:, 3:]
        covs.append(R_nb[k] @ C @ R_nb[k].T)
    idx = kfs.index[rep]
    position_cov = interpolate_covariances(len(problem.t), idx, np.array(covs))
    extras["stance_cov_index"] = idx.astype(float)
    bo = problem.bias_of
    for si, s in enumerate(problem.streams):
        cache: dict[int, np.ndarray] = {}
        for k in rep_b:
            b = int(bo[k])
            if b not in cache:
                cache[b] = np.sqrt(np.diag(marginals.marginalCovariance(B(si, b))))
        sig = np.array([cache[int(bo[k])] for k in rep_b])
        extras[f"accel_bias_sigma/{s.name}"] = sig[:, :3]
        extras[f"gyro_bias_sigma/{s.name}"] = sig[:, 3:]
    return position_cov


def record_unreported(est, stance: np.ndarray, traj: Trajectory) -> None:
    """Set the smoother ``est``'s ``stances_rejected_``: flagged stances (of the
    pipeline's ``stance``) that ``traj`` does not report, every ZUPT of them rejected."""
    est.stances_rejected_ = int(len(intervals(stance)) - len(traj.stance_intervals()))


def smoother_notes(est) -> list[str]:
    """The smoother ``est``'s notes on its last run (:meth:`GraphSmoother.notes`)."""
    out = ignored_note(getattr(est, "ignored_streams_", []))
    out += getattr(getattr(est, "stance_pipeline_", None), "notes_", [])
    n_rej, n_gone = len(getattr(est, "rejected_zupts_", ())), getattr(est, "stances_rejected_", 0)
    if n_rej:
        out.append(f"stance rejection dropped {n_rej} ZUPT keyframe(s)"
                   + (f"; {n_gone} flagged stance(s) lost every ZUPT and are not reported as stances "
                      "(steps, footprints)" if n_gone else ""))
    gaps = getattr(est, "gaps_", [])
    if gaps:
        joined = [g for g in gaps if g.dt > JOIN_GAP_S]
        longest = max(g.dt for g in gaps)
        out.append(f"{len(gaps)} timestamp gap(s) longer than {est.gap_limit:g} s (longest {longest:.6g} s) bridged; "
                   f"{est.moving_gaps_} outside a stance with IMU factors loosened in velocity and tilt "
                   f"(gap_accel_sigma={est.gap_accel_sigma:g} m/s², gap_rate_sigma={est.gap_rate_sigma:g} rad/s)")
        if joined:
            out.append(f"{len(joined)} gap(s) longer than {JOIN_GAP_S:g} s: the motion in them is unknown, the "
                       "trajectory joins each gap's two ends instead of integrating across it")
    if getattr(est, "loosened_intervals_", 0):
        out.append(f"gyro trust limit: {est.loosened_intervals_} IMU factor(s) hold samples beyond "
                   f"{est.gyro_limit_:g} rad/s; their rotation about those axes was loosened "
                   f"(x{est.stance.trust_scale:g}; stance.trust_limit=null turns this off)")
    if est.stance_selection is not None and hasattr(est.stance_selection, "scores_"):
        out.append(est.stance_selection.describe())
    if getattr(est, "snapped_", None) is not None:
        out += snap_note(est.snapped_)
        fit = getattr(est, "map_fit_", None)
        anchors = {a[3] for a in est.snapped_.anchors}
        if anchors and anchors <= {r[0] for r in getattr(est, "rejected_constraints_", [])}:
            out.append("constraints: every anchor was rejected, so nothing ties the output to the map frame "
                       "(only the initial fit to those anchors placed it)")
        elif fit is not None and fit.in_map_frame:
            out.append("constraints: the output is in the anchors' map frame (yaw and translation solved)"
                       if fit.free_yaw else
                       "constraints: the output is translated into the anchors' map frame (one place: yaw kept)")
    rep = getattr(est, "windows_", None)
    if rep is not None:
        out.append(f"windows: {rep.reason} ({len(rep.windows)} windows, LM iterations "
                   f"{min(rep.iterations)}-{max(rep.iterations)}, {sum(rep.seconds):.1f} s); window='off' solves "
                   "the walk in one batch")
        bad = [i + 1 for i, c in enumerate(rep.converged) if not c]
        if bad:
            out.append(f"solver: window(s) {', '.join(map(str, bad))} stopped at max_iterations={est.max_iterations} "
                       "before converging")
    elif getattr(est, "converged_", True) is False:
        out.append(f"solver: Levenberg-Marquardt stopped at max_iterations={est.max_iterations} before converging")
    start = getattr(est, "batch_start_", None)
    if start is not None:
        out.append(f"solver: one batch (window='off') started from the windows' solution ({start.reason}: "
                   f"{len(start.windows)} windows, {sum(start.iterations)} LM iterations, {sum(start.seconds):.1f} s); "
                   "from dead reckoning a batch over many laps can stop in a poorer minimum "
                   "(docs/results/long-walks-seeds-laps.md)")
    for label, miss, limit in getattr(est, "rejected_constraints_", []):
        out.append(f"constraints: rejected {label} as an outlier (the robust walk misses it by {miss:.2f} m, "
                   f"more than the {limit:.2f} m dead reckoning could drift); solved without it")
    return out

__all__ = ["MAX_BIAS_REPORTS", "report_keyframes", "reported_stance", "smoother_notes", "trajectory_from", "unit_extras",
           "record_unreported"]
