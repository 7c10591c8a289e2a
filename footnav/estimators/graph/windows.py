"""Windowed smoothing of long walks: the walk solved window after window.

A single batch over a long walk costs more than linear time and memory
(Levenberg-Marquardt needs more iterations as the walk grows, and GTSAM's
elimination recurses deeply enough on hours of keyframes to overflow the default
stack, which the batch escapes only on :mod:`~footnav.estimators.graph.deep_stack`'s
thread). Here the walk is cut
into windows at stance keyframes: per lap when lap times are given, otherwise
every ``window_s`` seconds. Window ``w`` covers its own stretch plus an overlap of
about ``overlap_s`` before it, and starts at a stance keyframe the previous window
solved (its *border*). The windows are joined by

* continuity at the border: one joint prior on the border's pose, velocity and
  each unit's bias, what the previous window's data before the border says about
  them (its factors there linearised at its solution and marginalised onto the
  border state, :func:`border_prior`; it replaces the gauge and the turn-on bias
  prior), the initial path moved rigidly onto the border pose;
* the constraints: those inside a window are its factors; a revisit (a lap
  boundary) whose first time lies in an earlier window becomes an anchor on the
  solved position there.

Each window's output is kept from its own cut to the next, so time and memory
grow linearly with the walk. With a look-ahead (``window_lookahead``: lap windows
by default) a window also solves the next window's stretch, whose output the next
window replaces: its kept part then sees the next lap closure. The border prior
holds only factors before the border, so the look-ahead's data is never counted
twice. Otherwise a window is corrected only by constraints inside it or before it
(a forward pass): that is the price of bounded cost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gtsam
import numpy as np

from footnav.data.constraints import Constraints
from footnav.data.model import Recording, Trajectory
from footnav.detectors.stance_pipeline import supported_stances
from footnav.errors import ConfigError, EstimationError
from footnav.estimators.graph import array
from footnav.estimators.graph.builder import B, V, X
from footnav.estimators.graph.constraints import Snapped
from footnav.estimators.graph.fitting import solve_problem
from footnav.estimators.graph.keyframes import Keyframes
from footnav.estimators.graph.output import record_unreported, trajectory_from
from footnav.estimators.graph.prepare import Prepared
from footnav.estimators.graph.problem import bias_index, build_problem
from footnav.estimators.graph.solve import WINDOW_LM, regularised_linearisation


@dataclass
class Border:
    """A window's start state from the previous window: ``pose`` (gtsam.Pose3, body →
    map/NED), ``velocity`` (3,) m/s, ``biases`` (per unit, ``imuBias.ConstantBias``),
    ``bias_key`` (this window's bias index there) and the prior on them: ``prior``,
    the joint factor :func:`border_prior` makes, or else independent priors with the
    covariances ``pose_cov`` (Pose3 tangent 6×6), ``velocity_cov`` (3×3) and
    ``bias_covs`` (6×6 each)."""

    pose: gtsam.Pose3
    velocity: np.ndarray
    biases: list
    pose_cov: np.ndarray | None = None
    velocity_cov: np.ndarray | None = None
    bias_covs: list = field(default_factory=list)
    map_frame: bool = False
    bias_key: int = 0
    prior: object = None

    def move_onto(self, R_nb: np.ndarray, p_b: np.ndarray, v_b: np.ndarray):
        """The window's dead-reckoned keyframe states turned about z and shifted so
        that its first pose has the border's heading and position."""
        R0 = self.pose.rotation().matrix()
        dyaw = np.arctan2(R0[1, 0], R0[0, 0]) - np.arctan2(R_nb[0][1, 0], R_nb[0][0, 0])
        c, s = np.cos(dyaw), np.sin(dyaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        p = (p_b - p_b[0]) @ Rz.T + self.pose.translation()
        return Rz @ R_nb, p, v_b @ Rz.T

    def add_priors(self, graph, bias_key: int | None = None) -> None:
        """The border's prior: the previous window's marginal factor (``prior``, made by
        :func:`border_prior`), else independent priors with the marginal covariances."""
        k = self.bias_key if bias_key is None else bias_key
        if self.prior is not None and bias_key is None:
            graph.add(self.prior)
            return
        graph.add(gtsam.PriorFactorPose3(X(0), self.pose, gtsam.noiseModel.Gaussian.Covariance(_spd(self.pose_cov))))
        graph.add(gtsam.PriorFactorVector(V(0), np.asarray(self.velocity, float),
                                          gtsam.noiseModel.Gaussian.Covariance(_spd(self.velocity_cov))))
        for si, (b, C) in enumerate(zip(self.biases, self.bias_covs)):
            graph.add(gtsam.PriorFactorConstantBias(B(si, k), b, gtsam.noiseModel.Gaussian.Covariance(_spd(C))))


def _spd(C: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    C = 0.5 * (np.asarray(C, float) + np.asarray(C, float).T)
    w, U = np.linalg.eigh(C)
    return (U * np.maximum(w, floor)) @ U.T


#: symbol characters of the keys (:mod:`~footnav.estimators.graph.builder`)
_X, _V, _B = ord("x"), ord("v"), ord("b")
_INDEX = (1 << 56) - 1


def past_factors(graph, kb: int, bk: int) -> gtsam.NonlinearFactorGraph:
    """The factors of a solved window that lie before its keyframe ``kb`` (bias key
    ``bk``): every keyframe they touch is at or before ``kb`` and one is before it
    (so a ZUPT or heading factor at ``kb`` itself, and the IMU factor leaving it,
    belong to the next window, which has them too), and every bias key is at or
    before ``bk``."""
    out = gtsam.NonlinearFactorGraph()
    for i in range(graph.size()):
        f = graph.at(i)
        if f is None:
            continue
        lo, hi, bias_ok = None, -1, True
        for key in f.keys():
            c, j = key >> 56, key & _INDEX
            if c == _B:
                bias_ok = bias_ok and (j & 0xFFFFFFFF) <= bk
            else:
                lo = j if lo is None else min(lo, j)
                hi = max(hi, j)
        if bias_ok and (lo is None or (lo < kb and hi <= kb)):
            out.add(f)
    return out


def border_prior(graph, result, kb: int, bk: int, n_streams: int, bias_key: int, name: str):
    """What the window's data before keyframe ``kb`` says about the state there: the
    factors before it (:func:`past_factors`) linearised at ``result``, the rest of
    them marginalised out onto ``X(kb)``, ``V(kb)`` and ``B(s, bk)``, wrapped as one
    ``LinearContainerFactor`` keyed ``X(0)``, ``V(0)``, ``B(s, bias_key)`` for the
    next window. Joint (the pose, velocity and biases are correlated) and without
    the overlap's data, which the next window adds itself (a marginal of the
    whole window would count it twice)."""
    keys = [X(kb), V(kb)] + [B(si, bk) for si in range(n_streams)]
    new = {X(kb): X(0), V(kb): V(0), **{B(si, bk): B(si, bias_key) for si in range(n_streams)}}
    past = past_factors(graph, kb, bk)
    lin = regularised_linearisation(past, result, keys=past.keyVector())
    try:
        marginal = gtsam.HessianFactor(lin.marginal(keys))
    except RuntimeError as exc:
        raise EstimationError(f"graph: the border of {name!r} is indeterminate ({type(exc).__name__}); "
                              "some state is unconstrained, e.g. no stance in part of the walk") from None
    point = gtsam.Values()
    for k in keys:
        if k == X(kb):
            point.insert(k, result.atPose3(k))
        elif k == V(kb):
            point.insert(k, result.atVector(k))
        else:
            point.insert(k, result.atConstantBias(k))
    factor = gtsam.LinearContainerFactor(marginal, point)
    return factor.rekey([new[k] for k in factor.keys()])


@dataclass(frozen=True)
class Window:
    """Keyframe positions (into the whole walk's keyframes) of a window: it solves
    ``a..b`` and keeps its output from keyframe ``keep`` on (samples from
    ``index[keep]`` up to the next window's ``keep``; ``b`` is past that with a
    look-ahead)."""

    a: int
    keep: int
    b: int


#: a cut closer than this to the walk's ends or to the previous cut is dropped, s
MIN_WINDOW_S = 30.0


def plan_windows(kf_t: np.ndarray, in_stance: np.ndarray, cuts_t, overlap_s: float,
                 min_window_s: float = MIN_WINDOW_S, lookahead: bool = False) -> list[Window]:
    """Windows cut at the stance keyframes nearest ``cuts_t`` (s, the recording's
    times; cuts within ``min_window_s`` of the ends or of the previous cut are
    dropped: a lap boundary at the start is no cut), each starting at the stance
    keyframe nearest ``overlap_s`` before its cut (at the previous cut at the earliest)
    and, with ``lookahead``, solving on to the next window's end."""
    kf_t = np.asarray(kf_t, float)
    pos = np.flatnonzero(in_stance)
    st = kf_t[pos]
    cuts = []
    for c in sorted(cuts_t):
        j = int(np.clip(np.searchsorted(st, c), 0, len(st) - 1))
        if j > 0 and abs(st[j - 1] - c) < abs(st[j] - c):
            j -= 1
        k = int(pos[j])
        prev = kf_t[cuts[-1]] if cuts else kf_t[0]
        if kf_t[k] - prev >= min_window_s and kf_t[-1] - kf_t[k] >= min_window_s:
            cuts.append(k)
    bounds = [0] + cuts + [len(kf_t) - 1]
    out = []
    for w in range(len(bounds) - 1):
        keep, b = bounds[w], bounds[w + 1]
        a = keep
        if w > 0:
            lo = bounds[w - 1]
            cand = pos[(pos >= lo) & (pos <= keep)]
            j = int(np.argmin(np.abs(kf_t[cand] - (kf_t[keep] - overlap_s))))
            a = int(cand[j])
            if a == lo and w > 1:  # never start on the previous window's own border
                a = int(cand[min(j + 1, len(cand) - 1)])
        if lookahead and w + 2 < len(bounds):
            b = bounds[w + 2]
        out.append(Window(a, keep, b))
    return out


def sub_keyframes(kfs: Keyframes, w: Window) -> tuple[Keyframes, int]:
    """The window's keyframes (sample indices from its first sample) and that sample."""
    s0 = int(kfs.index[w.a])
    index = kfs.index[w.a : w.b + 1] - s0
    sid = kfs.stance_id[w.a : w.b + 1]
    used = np.unique(sid[sid >= 0])
    if len(used):
        first = int(used[0])
        stances = kfs.stances[first : int(used[-1]) + 1].copy()
        stances = np.clip(stances - s0, 0, int(index[-1]) + 1)
        sid = np.where(sid >= 0, sid - first, -1)
    else:
        stances = np.zeros((0, 2), dtype=np.int64)
    return Keyframes(index=index.astype(np.int64), stance_id=sid.astype(np.int64), stances=stances.astype(np.int64)), s0


def window_constraints(snapped: Snapped | None, w: Window, solved_positions) -> Snapped | None:
    """The window's share of the constraints, keyframes made local: anchors and
    revisits inside ``a..b``; a revisit from an earlier keyframe (solved: a finite
    row of ``solved_positions``, (K, 3) or a mapping) to one inside becomes a 3-D
    anchor on that solution."""
    if snapped is None:
        return None
    out = Snapped()
    for k, p, sig, lab, sh in snapped.anchors:
        if w.a <= k <= w.b:
            out.anchors.append((k - w.a, p, sig, lab, sh))
    for k1, k2, sig, lab, sh in snapped.revisits:
        k1, k2 = min(k1, k2), max(k1, k2)
        if w.a <= k1 and k2 <= w.b:
            out.revisits.append((k1 - w.a, k2 - w.a, sig, lab, sh))
        elif k1 < w.a <= k2 <= w.b and _solved(solved_positions, k1):
            out.anchors.append((k2 - w.a, np.asarray(solved_positions[k1], float), sig, f"{lab} (to the earlier solution)", sh))
    return out if out.n else None


def _solved(solved_positions, k: int) -> bool:
    if isinstance(solved_positions, np.ndarray):
        return bool(np.all(np.isfinite(solved_positions[k])))
    return k in solved_positions


@dataclass
class WindowReport:
    """What the windowed solve did: per window its keyframes, LM iterations, whether
    it converged, and seconds."""

    windows: list[Window] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    converged: list[bool] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    rejected: list = field(default_factory=list)
    reason: str = ""


class Stitcher:
    """One :class:`Trajectory` over the recording's stamps ``t`` (N,) filled window by
    window (:meth:`add`), so a window's per-sample states are dropped once copied:
    the output is allocated once, not once more beside every window's piece."""

    def __init__(self, t):
        self.t = np.asarray(t, float)
        n = len(self.t)
        self.position, self.velocity, self.attitude = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
        self.position_cov = None
        self.kept = np.zeros(n, bool)  # samples some window reported as stance
        self.extras: dict[str, list] = {}
        self._first = True

    def add(self, s0: int, keep: int, stop: int, tr: Trajectory) -> None:
        """Samples ``keep..stop-1`` of the walk from ``tr``, a window's trajectory
        starting at sample ``s0``."""
        n, t = len(self.t), self.t
        if self._first and tr.position_cov is not None:
            self.position_cov = np.empty((n, 3, 3))
        self._first = False
        a, b = keep - s0, stop - s0
        self.position[keep:stop], self.velocity[keep:stop] = tr.position[a:b], tr.velocity[a:b]
        self.attitude[keep:stop] = tr.attitude[a:b]
        self.kept[keep:stop] = tr.stance[a:b]
        if self.position_cov is not None:
            self.position_cov[keep:stop] = tr.position_cov[a:b]
        t_hi = t[stop] if stop < n else np.inf
        for key, val in tr.extras.items():
            val = np.asarray(val)
            if key == "stance_cov_index":
                val = val + s0
                val = val[(val >= keep) & (val < stop)]
            elif "/" in key:  # per-stream bias reports, rows at bias_t/<stream>
                bt = np.asarray(tr.extras.get("bias_t/" + key.split("/", 1)[1], []))
                if len(bt) == len(val):
                    val = val[(bt >= t[keep]) & (bt < t_hi)]
            self.extras.setdefault(key, []).append(val)

    def result(self, stance, estimator: str, settings: dict, map_frame: bool) -> Trajectory:
        """The stitched trajectory; a run of ``stance`` (the pipeline's flags) is
        reported when some window reported any of its samples (a stance at a cut is
        whole even if one window dropped it)."""
        pos = self.position
        if not map_frame:
            pos -= pos[0].copy()
        return Trajectory(t=self.t, position=pos, velocity=self.velocity, attitude=self.attitude,
                          stance=supported_stances(stance, self.kept),
                          position_cov=self.position_cov, estimator=estimator, settings=settings,
                          extras={k: np.concatenate(v) for k, v in self.extras.items()})


def progress_bar(total: int, desc: str, enabled: bool):
    """A tqdm bar on stderr (shown on a terminal, for runs of several windows)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="window", disable=None if (enabled and total > 1) else True,
                leave=False, mininterval=1.0)


def window_cuts(est, p: Prepared, constraints: Constraints | None, window: str | None = None):
    """(cut times in the recording's seconds, reason, look ahead?) or (None, "",
    False) for one batch, from the smoother ``est``'s ``window`` (or ``window``
    in its place) and ``window_lookahead`` settings and the lap times."""
    window = est.window if window is None else window
    if window == "off" or est.mode == "incremental":
        return None, "", False
    laps = constraints.laps if constraints is not None else None
    duration = float(p.t[-1])
    if laps is not None and len(laps.times) >= 2 and window in ("auto", "laps"):
        ahead = est.window_lookahead in ("laps", "all")
        return (list(laps.times), f"{len(laps.times)} lap times given: smoothed lap by lap"
                + (", each window looking one lap ahead" if ahead else ""), ahead)
    if window == "laps":
        raise ConfigError("graph: window='laps' needs lap times (--laps)")
    if window == "fixed" or duration > est.window_above_s:
        n = max(1, int(round(duration / est.window_s)))
        step = duration / n
        why = (f"the walk is {duration / 60:.0f} min, over window_above_s={est.window_above_s:g} s" if window == "auto"
               else "window='fixed'")
        ahead = est.window_lookahead == "all"
        # the cuts are spread on the integration clock (bridged gaps last at most JOIN_GAP_S)
        return ([float(np.interp(step * i, p.t, p.t_abs)) for i in range(1, n)],
                f"{why}: smoothed in {n} windows of {step:.0f} s" + (", each looking one window ahead" if ahead else ""),
                ahead)
    return None, "", False


def estimate_windowed(est, recording: Recording, p: Prepared, cuts, reason: str, lookahead: bool = False) -> Trajectory:
    """The walk smoothed window by window at ``cuts`` (module docstring), each window
    also solving the next one's stretch with ``lookahead``, with the smoother
    ``est``; sets its results (``windows_``: the :class:`WindowReport`)."""
    kfs = p.kfs
    kf_t = p.t_abs[kfs.index]
    plan = plan_windows(kf_t, kfs.in_stance, cuts, est.window_overlap_s, lookahead=lookahead)
    report = WindowReport(windows=plan, reason=reason)
    solved = np.full((kfs.n, 3), np.nan)  # solved stance positions (an array: a dict of arrays slows the GC)
    out, border, map_frame = Stitcher(p.t_abs), None, False
    timing = est.timing_
    loosened, headings, its_total, rej_z = 0, 0, 0, []
    t_start = time.perf_counter()
    bar = progress_bar(len(plan), f"graph {recording.name}", est.progress)
    for wi, w in enumerate(plan):
        t0 = time.perf_counter()
        sub, s0 = sub_keyframes(kfs, w)
        e = s0 + int(sub.index[-1]) + 1
        streams = [s.slice(s0, e) for s in p.streams]
        t_sub = p.t[s0:e] - p.t[s0]
        wc = window_constraints(p.snapped, w, solved)
        def rebuild(snapped, streams=streams, t_sub=t_sub, s0=s0, e=e, sub=sub, border=border):
            masks = [None if m is None else m[s0:e] for m in p.masks]
            return build_problem(est, streams, t_sub, p.stance[s0:e], sub, p.g, p.noise, {}, masks,
                                 est.stance.trust_scale, snapped=snapped, border=border,
                                 calibration=p.calibration, gap_codes=p.gap_codes[s0:e])

        problem = rebuild(wc)
        map_frame = map_frame or problem.map_frame
        if wi == 0:
            est.map_fit_ = problem.constraints.fit if problem.constraints is not None else None
        loosened += problem.loosened_intervals
        headings += problem.heading_factors
        last = wi == len(plan) - 1
        result, marginals, problem = solve_problem(est, problem, f"{recording.name} window {wi + 1}",
                                                   compute_covariance=est.compute_covariance,
                                                   rebuild=rebuild, lm=WINDOW_LM)
        its_total += est.iterations_
        rej_z += [int(k) + w.a for k in est.rejected_zupts_]
        report.iterations.append(est.iterations_)
        report.converged.append(est.converged_)
        report.rejected += est.rejected_constraints_
        # solved stance positions, for revisits reaching back to this window
        st = np.flatnonzero(sub.in_stance)
        solved[st + w.a] = gtsam.utilities.extractPose3(result)[st, 9:]
        if not last:
            nxt = plan[wi + 1]
            kb = nxt.a - w.a
            bk = int(problem.bias_of[kb])
            nxt_sub, _ = sub_keyframes(kfs, nxt)
            bias_key = int(bias_index(nxt_sub, est.bias_chain)[0])
            border = Border(pose=result.atPose3(X(kb)), velocity=np.asarray(result.atVector(V(kb)), float),
                            biases=[result.atConstantBias(B(si, bk)) for si in range(len(streams))],
                            map_frame=map_frame, bias_key=bias_key,
                            prior=border_prior(problem.graph, result, kb, bk, len(streams), bias_key,
                                               f"{recording.name} window {wi + 1}"))
        traj_w = trajectory_from(problem, result, marginals if est.compute_covariance else None, recording.name,
                                 est.name, {}, relative=False, rejected=est.rejected_zupts_)
        out.add(s0, int(kfs.index[w.keep]), int(kfs.index[plan[wi + 1].keep]) if not last else len(p.t_abs), traj_w)
        del traj_w, problem, result, marginals  # this window's gtsam objects and states, before the next is built
        report.seconds.append(time.perf_counter() - t0)
        bar.update(1)
    bar.close()
    est.iterations_, est.rejected_zupts_ = its_total, np.array(sorted(set(rej_z)), dtype=np.int64)
    est.rejected_constraints_ = report.rejected
    est.converged_ = all(report.converged)
    est.loosened_intervals_, est.heading_factors_ = loosened, headings
    est.windows_ = report
    est.problem_ = None
    timing["solve"] = time.perf_counter() - t_start
    traj = out.result(p.stance, est.name, est.get_params(), map_frame)
    record_unreported(est, p.stance, traj)
    return traj if est.array_fusion_ is None else array.unit_extras(traj, est.array_fusion_)

__all__ = ["Border", "Window", "WindowReport", "border_prior", "past_factors", "estimate_windowed", "plan_windows", "progress_bar",
           "Stitcher", "sub_keyframes", "window_constraints", "window_cuts"]
