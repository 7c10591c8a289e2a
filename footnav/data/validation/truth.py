"""Ground-truth glitches: reference positions that freeze (a motion-capture system
holding its last value while the foot moves) or jump (a marker swap or a lost
track re-acquired elsewhere).

Both make a metric spike for every estimator alike, so they are flagged by
``footnav info`` (warnings) and can be excluded from the metrics with
:func:`mask_truth_glitches`, which sets ``GroundTruth.position_valid``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from footnav.data.model import Recording, intervals

#: a truth position repeated exactly for at least this long while the IMU turns is held, s
#: (real motion capture jitters by ~0.1 mm even on a still foot, so exact repeats mean a hold;
#: 0.1 s is 10 VICON frames)
HOLD_MIN_S = 0.1
#: median angular rate, rad/s, above which the IMU is certainly moving during a hold
#: (a still foot reads below ~0.1 rad/s; a swinging one several rad/s)
HOLD_MOVING_RATE = 1.0
#: fastest plausible truth motion, m/s: a foot peaks near 5-6 m/s in a run
JUMP_SPEED = 15.0


@dataclasses.dataclass(frozen=True)
class TruthGlitch:
    """A stretch of bad truth positions: ``kind`` is ``"held"`` or ``"jump"``;
    ``start:stop`` index ``truth.position`` (stop exclusive), ``t0``/``t1`` in s."""

    kind: str
    start: int
    stop: int
    t0: float
    t1: float


def truth_glitches(rec: Recording) -> list[TruthGlitch]:
    """Held and jumping stretches of ``rec.truth.position`` (empty without positions)."""
    tr = rec.truth
    if tr is None or tr.position is None or len(tr.position) < 3:
        return []
    p = np.asarray(tr.position, float)
    t = np.asarray(tr.position_t, float)
    fin = np.all(np.isfinite(p), axis=1)
    out = []
    same = np.all(np.diff(p, axis=0) == 0.0, axis=1) & fin[1:] & fin[:-1]
    s = rec.primary
    rate = np.linalg.norm(np.asarray(s.gyro, float), axis=1)
    for a, b in intervals(same):  # positions a..b (inclusive) are equal
        if t[b] - t[a] < HOLD_MIN_S:
            continue
        i0, i1 = np.searchsorted(s.t, [t[a], t[b]])
        if i1 - i0 >= 3 and float(np.median(rate[i0:i1])) > HOLD_MOVING_RATE:
            out.append(TruthGlitch("held", int(a), int(b + 1), float(t[a]), float(t[b])))
    dt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    for i in np.flatnonzero((speed > JUMP_SPEED) & (dt > 0)):
        out.append(TruthGlitch("jump", int(i + 1), int(i + 2), float(t[i]), float(t[i + 1])))
    return sorted(out, key=lambda g: g.start)


def truth_warnings(rec: Recording, max_listed: int = 3) -> list[str]:
    """One warning per kind of glitch found, naming the first few times."""
    out = []
    glitches = truth_glitches(rec)
    for kind, what in (("held", "holds its last value while the IMU moves"),
                       ("jump", f"jumps faster than {JUMP_SPEED:g} m/s")):
        gs = [g for g in glitches if g.kind == kind]
        if gs:
            where = ", ".join(f"{g.t0:.2f}-{g.t1:.2f} s" for g in gs[:max_listed]) + (", ..." if len(gs) > max_listed else "")
            out.append(f"truth position {what} {len(gs)} time(s) ({where}): metrics there measure the truth, "
                       "not the estimate; mask_truth_glitches() excludes them")
    return out


def truth_validity(rec: Recording) -> np.ndarray | None:
    """(M,) bool over ``truth.position``: False inside a glitch (``None`` without positions)."""
    tr = rec.truth
    if tr is None or tr.position is None:
        return None
    ok = np.ones(len(tr.position), dtype=bool)
    for g in truth_glitches(rec):
        ok[g.start:g.stop] = False
    return ok


def mask_truth_glitches(rec: Recording) -> Recording:
    """``rec`` with ``truth.position_valid`` set from :func:`truth_validity`, so the
    metrics skip the glitches (off by default: published figures use all truth)."""
    ok = truth_validity(rec)
    if ok is None:
        return rec
    return dataclasses.replace(rec, truth=dataclasses.replace(rec.truth, position_valid=ok))
