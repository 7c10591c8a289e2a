"""Anchors (known positions, :class:`footnav.data.constraints.Anchor`) as position
measurements of the ZUPT EKF and its RTS smoother, so a comparison with the graph
under the same constraints stays like for like.

Model:

* each anchor is tied to the nearest *stance* sample (the graph's snapping rule,
  :func:`footnav.estimators.graph.constraints.snap`, with samples as keyframes);
* map frame, found as the graph finds it (:func:`~footnav.estimators.graph.constraints.map_fit`):
  the dead-reckoned (forward-filter) positions at the anchor samples are fitted to
  the anchors by a 2-D Procrustes rotation about the vertical plus translation
  when the anchors span at least ``MIN_ANCHOR_SPREAD_M``, by the translation
  alone otherwise. The fit is made robust by one refit without the anchors whose
  misfit exceeds ``max(3 s, ANCHOR_PRIOR_FLOOR_M)`` (``s`` = 1.4826 × median
  misfit), so one wrong anchor does not set the frame;
* the filter runs in its own start frame (the dynamics do not depend on the
  heading), with the anchors taken into it by the inverse fit, and its output is
  turned into the map frame by the fit. The fit's uncertainty enters the initial
  covariance: horizontal position σ ``σ_p = max(ANCHOR_PRIOR_FLOOR_M, 3 s)`` (and
  the height with 3-D anchors), yaw σ ``max(ANCHOR_PRIOR_YAW_FLOOR, σ_p / spread)``
  (a misfit ``σ_p`` over the anchors' lever arm); with anchors at one place the
  translation is free (σ :data:`FREE_PRIOR_M`) and the yaw keeps its own prior;
* with anchors the horizontal position also random-walks, variance
  ``anchor_drift²`` per metre of the dead-reckoned path (the drift the
  sensor-noise model leaves out), so the filter moves onto an anchor and the
  smoother spreads each correction along the path walked;
* each anchor is then a position update ``y = a − p̂ = δp + ν``, ``R = σ_a² I``
  (2 rows for a horizontal anchor, 3 with a height), so the RTS pass carries it
  backward through the whole walk;
* robust step: an anchor whose normalised innovation ``νᵀ S⁻¹ ν`` exceeds the
  chi-square gate is not applied and is named in the notes; ``S`` is the
  filter's innovation covariance plus a slack for the drift it does not model
  (:data:`GATE_SLACK_FLOOR_M` + :data:`GATE_SLACK_PER_M` × path length since the
  last applied anchor; at the default gate its radius is the graph's outlier limit).
  The anchor right after a rejected one is applied whatever its innovation: two
  anchors in a row against the filter say the filter has drifted (a user's
  mistake is one anchor), and a filter that rejected them all would lock itself
  out of the map.

Revisits, the closed loop and laps relate two times of the walk: stochastic
cloning. Each revisit ``(t1, t2)`` is snapped like an anchor (the closed loop:
first and last stance samples; lap boundary ``i``: a revisit of boundary 0), the
revisits sharing a ``t1`` share one clone, and the error state is widened to
``D = 15 + 3 C`` with ``C`` cloned positions (at most :data:`MAX_CLONES`). A clone
is a constant state (``Φ = I``, ``Q = 0``) with a free prior (σ
:data:`FREE_PRIOR_M`, uncorrelated); at ``t1`` it is tied to the position by the
measurement ``p - c = 0`` with σ :data:`CLONE_TIE_SIGMA_M` (in the limit of a
free prior and an exact tie that is the textbook clone ``c = p(t1)`` with the
cross-covariances copied; done as a measurement the model stays linear-Gaussian
with a constant transition, so the RTS pass runs over the widened state
unchanged). At ``t2`` the revisit is the measurement ``p - c = 0``, ``R = σ² I``,
gated like an anchor (slack over the path since the last applied constraint, at
most the loop's length; the constraint right after a rejected one is applied
ungated). Lap boundaries and the closed loop all refer to the first stance, so
one clone serves them. With any constraint the horizontal position random walk
``anchor_drift`` is on (without it the filter is as sure of ``p(t2) - p(t1)`` as
white sensor noise makes it and barely closes a loop). Without revisits the state
stays 15-dimensional and the arithmetic is the one without them, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from footnav.data.constraints import Constraints
from footnav.errors import ConfigError

#: m; floor of the initial horizontal position σ after the map fit: no walk's
#: dead reckoning fits its anchors better than this over tens of metres
ANCHOR_PRIOR_FLOOR_M = 0.5
#: rad; floor of the initial yaw σ after the map fit (2°)
ANCHOR_PRIOR_YAW_FLOOR = np.deg2rad(2.0)
#: m; initial position σ when the anchors fix the translation alone (one place):
#: free against any walk, harmless in float64
FREE_PRIOR_M = 100.0
#: slack of the gate (m): the filter's position covariance models white sensor
#: noise, not the impacts and scale errors that make a real foot-mounted walk
#: drift, so the gate's innovation covariance gets ``(floor + per_m × d)² I`` with
#: ``d`` the path length since the last applied anchor. At the default gate (25,
#: a radius of 5 slacks when the filter's own covariance is small) the radius is
#: the graph's outlier limit, 0.5 m + 10 % of the path
#: (:data:`footnav.estimators.graph.constraints.REJECT_FLOOR_M`, ``REJECT_DRIFT``)
GATE_SLACK_FLOOR_M = 0.1
GATE_SLACK_PER_M = 0.02
#: chi-square gate default of the anchor updates: at 2 dof (horizontal) a right
#: anchor exceeds it with probability 4e-6 (3 dof: 3e-5); a 5 m mistake against
#: a σ of a few decimetres exceeds it by far
ANCHOR_GATE = 25.0
#: clones at most (distinct ``t1`` stances of the revisits): each widens every
#: stored matrix of the RTS segment buffer, 5 × D² doubles a sample (D = 27 at 4:
#: 175 MB for a 30 s segment at 200 Hz)
MAX_CLONES = 4
#: m; 1-σ of the tie of a clone to the position at ``t1``: far below any revisit
#: σ (0.05 m by default, whose variance it changes by 0.04 %), far above rounding
CLONE_TIE_SIGMA_M = 1e-3
#: m/√m; default horizontal position random walk per metre walked with anchors
#: (1-σ 0.16 m over 10 m, 0.5 m over 100 m), set by hand, not tuned
ANCHOR_DRIFT = 0.05


@dataclass
class AnchorPlan:
    """Anchors prepared for one run. ``idx`` (N,) int64: anchor row at each sample
    (-1 none); ``pos`` (M, 3) in the filter's start frame (NaN height for a
    horizontal anchor); ``var`` (M,) m²; ``labels``; ``fit`` the
    :class:`~footnav.estimators.graph.constraints.MapFit`; ``prior_sigma`` (m)
    and ``yaw_sigma`` (rad) of the initial covariance; ``dropped_from_fit``:
    labels the robust fit left out; ``snapped`` for the snap notes; ``cum``
    (N,) m, the dead-reckoned path length from the start (the gate's slack)."""

    idx: np.ndarray
    pos: np.ndarray
    var: np.ndarray
    labels: list
    fit: object
    prior_sigma: float
    yaw_sigma: float | None
    snapped: object
    cum: np.ndarray
    dropped_from_fit: list = field(default_factory=list)

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.fit.yaw), np.sin(self.fit.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class RevisitPlan:
    """Revisits prepared for one run. ``at`` (N, 2) int64: per sample the clone
    slot tied there and the first revisit row measured there (-1 none); ``rows``
    (R, 3) int64: each revisit's slot, ``t1`` sample and the next revisit measured
    at the same sample (-1 none); ``var`` (R,) m²; ``labels``;
    ``n_clones``; ``snapped`` for the snap notes."""

    at: np.ndarray
    rows: np.ndarray
    var: np.ndarray
    labels: list
    n_clones: int
    snapped: object

    @staticmethod
    def none(n: int) -> "RevisitPlan":
        return RevisitPlan(np.full((n, 2), -1, np.int64), np.zeros((0, 3), np.int64), np.zeros(0), [], 0, None)


def plan_revisits(constraints: Constraints, t: np.ndarray, zv: np.ndarray, name: str, recording: str) -> RevisitPlan:
    """Snap the revisits, the closed loop and the lap boundaries to stance samples
    (``t`` (N,) s, ``zv`` (N,) bool) and give each distinct ``t1`` a clone slot
    (tied at the sample of ``t1``, at sample 1 at the earliest: sample 0 is the
    initial state). Revisits ending at the same sample are applied one after the
    other. Refused in one line: more than :data:`MAX_CLONES` distinct ``t1``."""
    from footnav.estimators.graph.constraints import snap

    rel = Constraints(revisits=constraints.revisits, closed_loop=constraints.closed_loop,
                      closed_loop_sigma_m=constraints.closed_loop_sigma_m, laps=constraints.laps)
    sn = snap(rel, t, zv, recording)
    n = len(t)
    at = np.full((n, 2), -1, np.int64)
    slots: dict[int, int] = {}
    rows, var, labels = [], [], []
    for r, (k1, k2, sig, lab, _) in enumerate(sn.revisits):
        k1, k2 = (k1, k2) if k1 < k2 else (k2, k1)
        k1 = max(int(k1), 1)
        if k1 not in slots:
            if len(slots) == MAX_CLONES:
                raise ConfigError(f"{lab}: {name} clones at most {MAX_CLONES} revisited places (distinct t1 stances); "
                                  "this one would be the next: give revisits of fewer places or use the graph")
            slots[k1] = len(slots)
        rows.append([slots[k1], k1, -1])
        if at[k2, 1] >= 0:  # another revisit ends at this sample too: chain it after the last one
            j = int(at[k2, 1])
            while rows[j][2] >= 0:
                j = rows[j][2]
            rows[j][2] = r
        else:
            at[k2, 1] = r
        var.append(sig**2)
        labels.append(lab)
    for k1, slot in slots.items():
        at[k1, 0] = slot
    return RevisitPlan(at, np.array(rows, np.int64).reshape(-1, 3), np.array(var, float), labels, len(slots), sn)


def widen_covariance(P0: np.ndarray, n_clones: int) -> np.ndarray:
    """The initial covariance (15, 15) widened by ``n_clones`` free, uncorrelated
    cloned positions (σ :data:`FREE_PRIOR_M`)."""
    D = 15 + 3 * n_clones
    out = np.zeros((D, D))
    out[:15, :15] = P0
    out[15:, 15:] = np.eye(D - 15) * FREE_PRIOR_M**2
    return out


def revisit_notes(rp: RevisitPlan, status: np.ndarray, nis: np.ndarray, gate: float) -> tuple[list[str], list]:
    """(notes, rejected) for the revisits of a run: the snap, the clones, each
    rejected one as ``(label, nis, gate)``."""
    from footnav.estimators.graph.constraints import snap_note

    if not rp.labels:
        return [], []
    out = snap_note(rp.snapped)
    out.append(f"constraints: {len(rp.labels)} revisit(s) as measurements against {rp.n_clones} cloned "
               "position(s) (stochastic cloning)")
    rejected = [(lab, float(v), float(gate)) for lab, st, v in zip(rp.labels, status, nis) if st == 2]
    for lab, v, g in rejected:
        out.append(f"constraints: rejected {lab} as an outlier (normalised innovation {v:.1f} > gate {g:g}); "
                   "not applied")
    return out, rejected


def _misfit(fit, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    c, s = np.cos(fit.yaw), np.sin(fit.yaw)
    moved = src[:, :2] @ np.array([[c, -s], [s, c]]).T + fit.translation[:2]
    return np.linalg.norm(moved - dst[:, :2], axis=1)


def plan(constraints: Constraints, t: np.ndarray, zv: np.ndarray, p_dr: np.ndarray, recording: str) -> AnchorPlan:
    """Snap the anchors to stance samples (``t`` (N,) s, ``zv`` (N,) bool), fit the
    map frame to the dead-reckoned positions ``p_dr`` (N, 3) and express the
    anchors in the filter's start frame."""
    from footnav.estimators.graph.constraints import MIN_ANCHOR_SPREAD_M, Snapped, map_fit, snap

    sn = snap(Constraints(anchors=constraints.anchors), t, zv, recording)
    ks = np.array([a[0] for a in sn.anchors], np.int64)
    dst = np.array([a[1] for a in sn.anchors], float)
    if len(set(ks.tolist())) < len(ks):
        dup = [a[3] for a in sn.anchors if int(np.sum(ks == a[0])) > 1]
        raise ConfigError(f"{dup[0]}: snaps to the same stance sample as {dup[1]}; give one anchor per stance")
    fit = map_fit(sn, p_dr)
    dropped = []
    spread = float(np.max(np.linalg.norm(dst[:, :2] - dst[:, :2].mean(0), axis=1)))
    if fit.free_yaw:
        r = _misfit(fit, p_dr[ks], dst)
        keep = r <= max(3.0 * 1.4826 * np.median(r), ANCHOR_PRIOR_FLOOR_M)
        sub = Snapped(anchors=[a for a, k in zip(sn.anchors, keep) if k])
        if 2 <= keep.sum() < len(keep) and map_fit(sub, p_dr).free_yaw:
            fit = map_fit(sub, p_dr)
            dropped = [a[3] for a, k in zip(sn.anchors, keep) if not k]
            r = _misfit(fit, p_dr[ks], dst)
        s = 1.4826 * float(np.median(r[keep]))
        prior = max(ANCHOR_PRIOR_FLOOR_M, 3.0 * s)
        yaw_sigma = max(ANCHOR_PRIOR_YAW_FLOOR, prior / max(spread, MIN_ANCHOR_SPREAD_M))
    else:
        prior, yaw_sigma = FREE_PRIOR_M, None
    c, s_ = np.cos(fit.yaw), np.sin(fit.yaw)
    Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    local = dst - fit.translation
    local[:, :2] = local[:, :2] @ Rz[:2, :2]  # Rzᵀ (a - T), row-wise; NaN heights stay NaN
    idx = np.full(len(t), -1, np.int64)
    idx[ks] = np.arange(len(ks))
    var = np.array([a[2] ** 2 for a in sn.anchors], float)
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p_dr[:, :2], axis=0), axis=1))]
    return AnchorPlan(idx, np.ascontiguousarray(local), var, [a[3] for a in sn.anchors], fit, prior, yaw_sigma, sn,
                      cum, dropped)


def to_map(plan_: AnchorPlan, pos, vel, quat, pos_cov):
    """Filter output (start frame) turned into the map frame by the fit."""
    from footnav.rotations import quat_multiply

    Rz = plan_.rotation()
    half = 0.5 * plan_.fit.yaw
    qz = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    quat = np.array([quat_multiply(qz, q) for q in quat])
    return pos @ Rz.T + plan_.fit.translation, vel @ Rz.T, quat, Rz @ pos_cov @ Rz.T


def notes(plan_: AnchorPlan, status: np.ndarray, nis: np.ndarray, gate: float) -> tuple[list[str], list]:
    """(notes, rejected) for a run: the snap, the frame, each rejected anchor as
    ``(label, nis, gate)``."""
    from footnav.estimators.graph.constraints import snap_note

    out = snap_note(plan_.snapped)
    fit = plan_.fit
    out.append("constraints: the output is in the anchors' map frame (yaw and translation fitted, then updated "
               "by each anchor)" if fit.free_yaw else
               "constraints: the output is translated into the anchors' map frame (one place: yaw kept)")
    if plan_.dropped_from_fit:
        out.append(f"constraints: the map fit left out {len(plan_.dropped_from_fit)} anchor(s) that misfit the "
                   f"others: {', '.join(plan_.dropped_from_fit[:5])}")
    rejected = [(lab, float(v), float(gate)) for lab, st, v in zip(plan_.labels, status, nis) if st == 2]
    for lab, v, g in rejected:
        out.append(f"constraints: rejected {lab} as an outlier (normalised innovation {v:.1f} > gate {g:g}); "
                   "not applied")
    return out, rejected


__all__ = ["ANCHOR_DRIFT", "ANCHOR_GATE", "AnchorPlan", "CLONE_TIE_SIGMA_M", "MAX_CLONES", "RevisitPlan", "notes",
           "plan", "plan_revisits", "revisit_notes", "to_map", "widen_covariance"]
