"""A user's after-the-fact knowledge (:mod:`footnav.data.constraints`) as graph factors.

Every constraint time is snapped to the nearest *stance* keyframe (the foot stands
there; :func:`snap`), or, with no detected stance within :data:`SNAP_STANCE_MAX_S`,
to the keyframe nearest its time (a stance the detector missed), and the snap is
reported. Factors, all built-in GTSAM
factors (Gaussian; Huber on request):

* anchor ``a`` at keyframe ``k``: ``GPSFactor(X(k), p_a)``, the keyframe's position
  in the map frame, σ ``a.sigma_m`` per axis (vertical σ :data:`FREE_SIGMA` for a
  horizontal anchor);
* revisit ``(k1, k2)`` (also the closed loop: first and last stance keyframes, and
  each lap boundary with the first): ``BetweenFactorPose3(X(k1), X(k2), (R̂, 0))``
  with isotropic position σ and a free rotation. The measured rotation ``R̂`` is the
  initial relative rotation, not the identity: GTSAM's Pose3 error is
  ``Log(T̂⁻¹ T)``, whose translation part is ``V(ω)⁻¹ t``; at a heading difference
  ω near π (out and back) that is far from ``t`` (at π it vanishes), while about
  the initial rotation ω stays small and the error is the position difference.

Map frame and gauge: with anchors at two or more distinct places the output is in
the map frame. The initial path is fitted to the anchors by a horizontal rotation
plus translation (2-D Procrustes, :func:`fit_yaw_translation`) and the first
pose's prior keeps only the tilt (and, for horizontal anchors, the height), so the
smoother solves yaw and translation between its start frame and the map. With
anchors at one place, only the translation is freed.

Wrong constraints (a user's mistake): :func:`reject_outliers` solves once with
Cauchy losses and names those the robust walk misses by more than dead reckoning
could drift; the smoother then solves again without them (a Huber loss alone
pulls a true but large loop closure only part of the way shut, its force being
bounded). :func:`snooping_statistics` (Baarda's test against the graph's own
covariance) is kept as a diagnostic: the graph's covariance is too optimistic
over long stretches for it to decide alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

from footnav.data.constraints import Constraints
from footnav.errors import DataError
from footnav.estimators.graph.builder import X

#: 1-σ standing for "free" (m, rad): far looser than any walk, still numerically
#: harmless for the Cholesky factorisation
FREE_SIGMA = 1e3
#: anchors closer together than this (m) give no heading: treated as one place
MIN_ANCHOR_SPREAD_M = 0.5
#: a snap farther than this (s) is reported constraint by constraint
SNAP_WARN_S = 0.5
#: s; a constraint time with no stance keyframe this close is tied to the nearest
#: keyframe of any kind instead: the user says the foot stood there then, so the
#: detector missed that stance, and the nearest stance it did see is another
#: footfall (a stance and a swing last about 0.4-0.7 s each, so beyond this the
#: nearest stance is most likely a step or a stride away; swing keyframes are at
#: most ``swing_dt``, 0.15 s, apart, so the keyframe nearest in time is close)
SNAP_STANCE_MAX_S = 0.5


@dataclass
class Snapped:
    """Constraints tied to keyframes.

    ``anchors``: (keyframe, position (3,) with NaN z for horizontal, σ, label, shift s);
    ``revisits``: (keyframe 1, keyframe 2, σ, label, max shift s); ``off_stance``:
    (label, s to the nearest stance keyframe) of those tied to a swing keyframe."""

    anchors: list = field(default_factory=list)
    revisits: list = field(default_factory=list)
    off_stance: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.anchors) + len(self.revisits)

    def shifts(self) -> np.ndarray:
        return np.array([a[4] for a in self.anchors] + [r[4] for r in self.revisits], float)


def stance_keyframes(kf_t: np.ndarray, in_stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions, times) of the stance keyframes."""
    pos = np.flatnonzero(in_stance)
    return pos, np.asarray(kf_t, float)[pos]


def _nearest(times: np.ndarray, t: float) -> int:
    j = int(np.searchsorted(times, t))
    if j == 0:
        return 0
    if j >= len(times):
        return len(times) - 1
    return j if times[j] - t < t - times[j - 1] else j - 1


def _stance_ids(in_stance: np.ndarray) -> np.ndarray:
    """(K,) the run of ``True`` each element lies in (0, 1, ...), -1 outside: the
    stance of each sample when ``in_stance`` holds per-sample flags."""
    f = np.asarray(in_stance, bool)
    return np.where(f, np.cumsum(f & ~np.r_[False, f[:-1]]) - 1, -1)


def snap(constraints: Constraints, kf_t: np.ndarray, in_stance: np.ndarray, recording: str = "the recording",
         stance_id: np.ndarray | None = None) -> Snapped:
    """Tie every constraint to its nearest stance keyframe, or, when none is within
    :data:`SNAP_STANCE_MAX_S`, to the nearest keyframe (a stance the detector
    missed). ``kf_t``: (K,) keyframe times in the recording's seconds; ``in_stance``:
    (K,) bool; ``stance_id``: (K,) the stance each lies in (-1: swing; None: the runs
    of ``in_stance``, right for per-sample flags, not for keyframes, whose short
    swings may hold none). The closed loop ties the first and last stance keyframes.
    Refused in one line naming the constraint: times outside the recording, a
    revisit whose two ends fall in one stance, a closed loop over a single stance."""
    kf_t = np.asarray(kf_t, float)
    sid = _stance_ids(in_stance) if stance_id is None else np.asarray(stance_id)
    constraints.check_times(float(kf_t[0]), float(kf_t[-1]), recording)
    pos, times = stance_keyframes(kf_t, in_stance)
    out = Snapped()
    if constraints.empty:
        return out
    if len(pos) < 2:
        raise DataError(f"{recording}: fewer than two stance keyframes; constraints cannot be tied to stances")

    def tie(t: float, label: str) -> int:
        j = _nearest(times, t)
        if abs(times[j] - t) <= SNAP_STANCE_MAX_S:
            return int(pos[j])
        out.off_stance.append((label, float(abs(times[j] - t))))
        return _nearest(kf_t, t)

    for a in constraints.anchors:
        k = tie(a.t, a.label())
        out.anchors.append((k, a.position, a.sigma_m, a.label(), abs(kf_t[k] - a.t)))
    for r in constraints.all_revisits():
        k1, k2 = tie(r.t1, r.label()), tie(r.t2, r.label())
        if k1 == k2:
            raise DataError(f"{r.label()}: {r.t1:g} s and {r.t2:g} s snap to the same stance keyframe")
        if sid[k1] >= 0 and sid[k1] == sid[k2]:
            raise DataError(f"{r.label()}: {r.t1:g} s and {r.t2:g} s snap to the same stance; a revisit needs two visits")
        out.revisits.append((k1, k2, r.sigma_m, r.label(), max(abs(kf_t[k1] - r.t1), abs(kf_t[k2] - r.t2))))
    if constraints.closed_loop:
        if sid[pos[0]] == sid[pos[-1]]:
            raise DataError(f"{recording}: --closed-loop needs a walk, but the recording holds a single stance")
        out.revisits.append((int(pos[0]), int(pos[-1]), constraints.closed_loop_sigma_m, "closed loop", 0.0))
    return out


def fit_yaw_translation(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotation about the vertical (rad) and horizontal translation (2,) taking the
    points ``src`` (N, 2) onto ``dst`` (N, 2) in least squares (2-D Procrustes, no
    scale, no mirror)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    yaw = float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    c, s = np.cos(yaw), np.sin(yaw)
    return yaw, md - np.array([[c, -s], [s, c]]) @ ms


@dataclass(frozen=True)
class MapFit:
    """How the initial path was moved into the map frame: ``yaw`` rad about z,
    ``translation`` (3,) m, ``free_yaw`` / ``free_translation`` in the gauge,
    ``pin_height``: the anchors give no height, the first pose keeps its own."""

    yaw: float = 0.0
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    free_yaw: bool = False
    free_translation: bool = False
    pin_height: bool = True

    @property
    def in_map_frame(self) -> bool:
        return self.free_translation


def map_fit(snapped: Snapped, p_init: np.ndarray) -> MapFit:
    """Yaw and translation of the initial keyframe positions ``p_init`` (K, 3)
    onto the anchors (none without anchors; translation only when they are all
    within :data:`MIN_ANCHOR_SPREAD_M` of their mean)."""
    if not snapped.anchors:
        return MapFit()
    ks = np.array([a[0] for a in snapped.anchors])
    dst = np.array([a[1] for a in snapped.anchors])
    src = np.asarray(p_init, float)[ks]
    spread = np.max(np.linalg.norm(dst[:, :2] - dst[:, :2].mean(0), axis=1))
    if len(ks) >= 2 and spread >= MIN_ANCHOR_SPREAD_M:
        yaw, th = fit_yaw_translation(src[:, :2], dst[:, :2])
        free_yaw = True
    else:
        yaw, th, free_yaw = 0.0, dst[:, :2].mean(0) - src[:, :2].mean(0), False
    has_z = ~np.isnan(dst[:, 2])
    dz = float(np.mean(dst[has_z, 2] - src[has_z, 2])) if has_z.any() else 0.0
    return MapFit(yaw, np.array([th[0], th[1], dz]), free_yaw, True, not has_z.any())


def apply_fit(fit: MapFit, R_nb: np.ndarray, p_b: np.ndarray, v_b: np.ndarray):
    """Keyframe states (K,3,3), (K,3), (K,3) turned by ``fit.yaw`` about z through the
    origin and shifted by ``fit.translation``."""
    c, s = np.cos(fit.yaw), np.sin(fit.yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ R_nb, p_b @ Rz.T + fit.translation, v_b @ Rz.T


def gauge_noise(R0: np.ndarray, fit: MapFit, tilt_sigma: float, yaw_sigma: float, position_sigma: float,
                free_yaw: bool = False):
    """Noise of the first pose's prior (Pose3 tangent ``[δθ; δt]``, both in the body
    frame at ``R0``): tilt σ ``tilt_sigma``; yaw σ ``yaw_sigma`` unless freed (by
    the anchors or ``free_yaw``, e.g. magnetic headings); position σ
    ``position_sigma`` unless the anchors free it (the height stays pinned when
    they have none)."""
    u = np.asarray(R0, float)[2].copy()  # navigation z in the body frame
    uu = np.outer(u, u)
    yaw_free = fit.free_yaw or free_yaw
    info = np.zeros((6, 6))
    info[:3, :3] = (np.eye(3) - uu) / tilt_sigma**2 + uu / (FREE_SIGMA if yaw_free else yaw_sigma) ** 2
    if fit.free_translation:
        d = np.full(3, 1.0 / FREE_SIGMA**2)
        if fit.pin_height:
            d[2] = 1.0 / position_sigma**2
        info[3:, 3:] = R0.T @ np.diag(d) @ R0
    else:
        info[3:, 3:] = np.eye(3) / position_sigma**2
    return gtsam.noiseModel.Gaussian.Information(info)


def _robust(base, huber_k: float):
    if not huber_k:
        return base
    return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(float(huber_k)), base)


def make_factors(snapped: Snapped, R_nb: np.ndarray, huber_k: float = 0.0, cauchy_k: float = 0.0) -> list:
    """The anchor and revisit factors (see the module docstring), anchors first, in
    :class:`Snapped` order; ``R_nb`` (K,3,3) the initial attitudes; a Huber or a
    Cauchy loss (k in σ) when given."""
    def loss(base):
        if cauchy_k:
            return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(float(cauchy_k)), base)
        return _robust(base, huber_k)

    out = []
    for k, p, sig, _, _ in snapped.anchors:
        zs = FREE_SIGMA if np.isnan(p[2]) else sig
        nm = loss(gtsam.noiseModel.Diagonal.Sigmas(np.array([sig, sig, zs])))
        out.append(gtsam.GPSFactor(X(int(k)), np.array([p[0], p[1], 0.0 if np.isnan(p[2]) else p[2]]), nm))
    for k1, k2, sig, _, _ in snapped.revisits:
        rel = gtsam.Rot3(np.asarray(R_nb[k1]).T @ np.asarray(R_nb[k2]))
        nm = loss(gtsam.noiseModel.Diagonal.Sigmas(np.r_[np.full(3, FREE_SIGMA), np.full(3, sig)]))
        out.append(gtsam.BetweenFactorPose3(X(int(k1)), X(int(k2)), gtsam.Pose3(rel, np.zeros(3)), nm))
    return out


def add_factors(graph, snapped: Snapped, R_nb: np.ndarray, huber_k: float = 0.0) -> list[int]:
    """Add :func:`make_factors` to ``graph``; returns the graph index of each."""
    idx = []
    for f in make_factors(snapped, R_nb, huber_k):
        idx.append(graph.size())
        graph.add(f)
    return idx


def residuals(result, snapped: Snapped) -> np.ndarray:
    """Each constraint's misfit at ``result`` in its own σ (anchors: horizontal, or
    3-D when they have a height; revisits: the 3-D position difference)."""
    out = []
    for k, p, sig, _, _ in snapped.anchors:
        q = result.atPose3(X(int(k))).translation()
        d = q - np.nan_to_num(p)
        out.append(np.linalg.norm(d[:2] if np.isnan(p[2]) else d) / sig)
    for k1, k2, sig, _, _ in snapped.revisits:
        d = result.atPose3(X(int(k2))).translation() - result.atPose3(X(int(k1))).translation()
        out.append(np.linalg.norm(d) / sig)
    return np.array(out, float)


def _position_jacobian(result, k: int) -> np.ndarray:
    """(3, 6) d(nav position)/d(Pose3 tangent at X(k)): ``[0, R]``."""
    J = np.zeros((3, 6))
    J[:, 3:] = result.atPose3(X(int(k))).rotation().matrix()
    return J


def snooping_statistics(result, marginals, snapped: Snapped, active, details: bool = False):
    """Baarda's data-snooping statistic of each active constraint at a Gaussian
    solution: ``T = eᵀ (Σ_z − C)⁻¹ e`` with ``e`` the fitted residual, ``Σ_z`` the
    constraint's own covariance and ``C`` the solution's covariance of the
    constrained quantity (from ``marginals``). ``Σ_z − C`` is the covariance of the
    fitted residual, so ``T`` equals the Mahalanobis norm of the constraint's
    innovation against the solution *without* it (leave-one-out) and is χ² with
    2 (horizontal anchor) or 3 degrees of freedom when the constraint is right.
    Inactive constraints get NaN. With ``details`` also the leave-one-out
    innovation's norm ``|ν|``, ``ν = Σ_z (Σ_z − C)⁻¹ e`` (m: where the walk solved
    without the constraint puts the quantity, against the constraint), and the
    redundancy ``tr((Σ_z − C) Σ_z⁻¹) / dof`` (0: the constraint alone fixes its
    quantity, as the only anchor fixes the translation; it cannot be tested)."""
    out = np.full(snapped.n, np.nan)
    nu_norm = np.full(snapped.n, np.nan)
    redundancy = np.full(snapped.n, np.nan)
    na = len(snapped.anchors)
    for i in active:
        if i < na:
            k, p, sig, _, _ = snapped.anchors[i]
            J = _position_jacobian(result, k)
            C = J @ marginals.marginalCovariance(X(int(k))) @ J.T
            e = result.atPose3(X(int(k))).translation() - np.nan_to_num(p)
            dims = slice(0, 2) if np.isnan(p[2]) else slice(0, 3)
        else:
            k1, k2, sig, _, _ = snapped.revisits[i - na]
            keys = gtsam.KeyVector([X(int(k1)), X(int(k2))])
            S = marginals.jointMarginalCovariance(keys).fullMatrix()
            J = np.hstack([-_position_jacobian(result, k1), _position_jacobian(result, k2)])
            C = J @ S @ J.T
            e = result.atPose3(X(int(k2))).translation() - result.atPose3(X(int(k1))).translation()
            dims = slice(0, 3)
        e, C = e[dims], C[dims, dims]
        Rz = np.eye(len(e)) * sig**2
        W = Rz - C
        # the residual's covariance is positive in exact arithmetic; floor it at 1 %
        # of the constraint's own (a constraint that fixes its quantity alone)
        w, U = np.linalg.eigh(W)
        redundancy[i] = float(np.sum(np.clip(w, 0.0, None)) / sig**2 / len(e))
        W = (U * np.maximum(w, 0.01 * sig**2)) @ U.T
        out[i] = float(e @ np.linalg.solve(W, e))
        nu_norm[i] = float(np.linalg.norm(Rz @ np.linalg.solve(W, e)))
    return (out, nu_norm, redundancy) if details else out


def labels(snapped: Snapped) -> list[str]:
    return [a[3] for a in snapped.anchors] + [r[3] for r in snapped.revisits]


def snap_note(snapped: Snapped) -> list[str]:
    """Notes on how far the constraint times moved to their stance keyframes."""
    if not snapped.n:
        return []
    sh = snapped.shifts()
    out = [f"constraints: {len(snapped.anchors)} anchor(s), {len(snapped.revisits)} revisit(s) snapped to stance "
           f"keyframes, time moved median {np.median(sh):.3f} s, max {np.max(sh):.3f} s"]
    labs = labels(snapped)
    far = np.flatnonzero(sh > SNAP_WARN_S)
    for i in far[:10]:
        out.append(f"constraints: {labs[i]} is {sh[i]:.2f} s from the nearest stance; it was moved there")
    if len(far) > 10:
        out.append(f"constraints: {len(far) - 10} more moved over {SNAP_WARN_S:g} s")
    for lab, d in snapped.off_stance[:10]:
        out.append(f"constraints: {lab} is {d:.2f} s from the nearest detected stance (a stance the detector "
                   "missed); tied to the keyframe nearest its time instead")
    if len(snapped.off_stance) > 10:
        out.append(f"constraints: {len(snapped.off_stance) - 10} more tied to keyframes outside a detected stance")
    return out


#: outlier test: a constraint is rejected when, in a Cauchy-robust solve, the
#: walk misses it by more than REJECT_FLOOR_M + REJECT_DRIFT × the path distance to
#: the nearest other constraint (for a revisit: between its ends, at most). 10 % of
#: distance is far beyond a foot-mounted INS's drift over tens of metres, so a right
#: constraint on a poorly modelled walk passes; a metres-wrong anchor does not.
REJECT_FLOOR_M = 0.5
REJECT_DRIFT = 0.10
#: Cauchy scale of the detection solve, in σ: a constraint missed by 10 σ keeps half
#: its weight, by 100 σ (5 m at σ 0.05 m) 1 %
CAUCHY_K = 10.0


def _path_distance(result, snapped: Snapped, active) -> np.ndarray:
    """Per active constraint, the path length (m, along the solved keyframes) to
    the nearest other active constraint's keyframe, or between a revisit's ends,
    whichever is shorter."""
    pos = gtsam.utilities.extractPose3(result)[:, 9:]  # rows ordered by key: x0 … x(K-1)
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))]
    na = len(snapped.anchors)
    ends = {i: ([snapped.anchors[i][0]] if i < na else [snapped.revisits[i - na][0], snapped.revisits[i - na][1]])
            for i in active}
    out = np.full(snapped.n, np.inf)
    for i in active:
        mine = ends[i]
        others = [k for j in active if j != i for k in ends[j]]
        for k in mine:
            for o in others:
                out[i] = min(out[i], abs(cum[k] - cum[o]))
        if len(mine) == 2:
            out[i] = min(out[i], abs(cum[mine[1]] - cum[mine[0]]))
    return out


def reject_outliers(problem, result, name: str, max_iterations: int, R_nb: np.ndarray, lm=None):
    """Find wrong constraints: solve once more from ``result`` with every constraint
    factor under a Cauchy loss (:data:`CAUCHY_K`; a wrong one then barely pulls, so
    it does not bend the walk onto itself and mask itself), and reject each
    constraint the robust walk misses by more than :data:`REJECT_FLOOR_M` +
    :data:`REJECT_DRIFT` × its path distance to the nearest other constraint (for a
    revisit, at most its loop's length). The Gaussian factors are put back; the
    caller solves again without the rejected ones. ``R_nb``: the initial attitudes
    the factors were made with; ``lm``: how the solve steps
    (:class:`~footnav.estimators.graph.solve.LMSettings`, None: one batch's). Returns ``(iterations, rejected)`` with ``rejected``
    a list of ``(label, miss m, limit m)``."""
    from footnav.estimators.graph.solve import BATCH_LM, solve_batch

    cf = problem.constraints
    sn = cf.snapped
    graph = problem.graph
    original = [graph.at(i) for i in cf.factor_index]
    for i, f in zip(cf.factor_index, make_factors(sn, R_nb, cauchy_k=CAUCHY_K)):
        graph.replace(i, f)
    try:
        robust, its, _ = solve_batch(graph, result, name, max_iterations, BATCH_LM if lm is None else lm)
    finally:
        for i, f in zip(cf.factor_index, original):
            graph.replace(i, f)
    sig = np.array([a[2] for a in sn.anchors] + [r[2] for r in sn.revisits])
    miss = residuals(robust, sn) * sig
    limit = REJECT_FLOOR_M + REJECT_DRIFT * _path_distance(robust, sn, list(range(sn.n)))
    labs = labels(sn)
    rejected = [(labs[i], float(miss[i]), float(limit[i])) for i in np.flatnonzero(miss > limit)]
    return its, rejected
