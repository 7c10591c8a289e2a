"""Choosing a walk's stance flags by how well the smoother predicts stances it was not told about.

A detector threshold that suits one walk fails another: at a run the walking
threshold misses the brief, busy stances, and in a slow walk it calls the slow
parts of a swing a stance. The smoother's own cost cannot choose, because fewer
zero-velocity factors always mean less conflict. Held-out prediction can: a
trajectory built from good stance flags should find the foot at rest in a stance
it was not told about.

:class:`HeldOutStanceSelection` scores each candidate set of stance flags ``F_j`` —
the detector's own (``j = 0``) and SHOE at thresholds ``10^log10_low …
10^log10_high`` — by ``folds``-fold cross-validation over probe stances:

* probes: the quietest sample (lowest SHOE statistic) of each of the detector's
  stances except the first and the last; probe ``i`` belongs to fold ``i mod K``;
* fold ``f``: every stance of ``F_j`` that comes within ``probe_margin`` samples of
  one of the fold's probes is removed, the walk is smoothed, and the fold scores
  ``Σ_probes s̄²``, ``s̄`` the mean solved speed (m/s) over the probe ± ``probe_half_width``
  samples;
* ``C_j = Σ_f score_f`` (m²/s²); a smoothing that fails scores ``inf``, and so
  does a candidate with fewer than ``min_stance_ratio`` (0.5) times the detector's
  stances, which is not smoothed at all.

The candidate with the lowest score replaces the detector's flags only if
``C_j < switch_ratio · C_0``: on most walks the criterion is flat near its minimum
and the detector's flags are kept.

Candidates' swings shorter than ``min_swing`` (0.15 s) are merged into stance: a
fixed threshold chatters inside a rolling stance, and without the merge
gaitmap-example's walk switched to flags with 58 stances for 28 strides (45 with
a 0.05 s merge).

On pyshoe-vicon (``benchmarks/eval_pyshoe_trials.py --stance-selection``) the
selection changes 3 of the 40 trials, two of them runs whose walking-threshold
stances were wrong (pyshoe-style error 0.108 → 0.059 m and 0.328 → 0.101 m; the
third 0.041 → 0.028 m): the mean falls from 0.067 to 0.060 m, the median stays
0.0431 m. Before the gyro trust limit it changed the two runs only (0.253 → 0.045
m and 0.408 → 0.118 m).
xio-gait-tracking's end error goes 0.081 → 0.072 m; llio-own's 11 walks and
gaitmap-example keep their flags. The cost is ``(1 + number of thresholds) ×
folds`` extra smoothings (about 50), so it is off by default: it is for refining
a recorded walk offline.

``switch_ratio`` 0.6 guards against a criterion that is flat near its minimum
(most walks). Before the gyro trust limit, 0.8 switched the same trials and 1.0
(always the lowest score) gave pyshoe-vicon a median of 0.0505 m (against 0.0520 m)
and a mean of 0.074 m, but moved two llio-own
walks the wrong way (exp 38 0.92 → 1.16 m, over 1 % of its 99.6 m, and exp 43
1.31 → 1.84 m).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.base import Algorithm, as_parameter_object
from footnav.data.model import intervals
from footnav.detectors.inertial import SHOE
from footnav.detectors.labels import GivenStance
from footnav.errors import ConfigError, EstimationError
from footnav.detectors.stance_pipeline import merge_short_swings
from footnav.estimators.graph.stance import moving_mean


@dataclass
class HeldOutStanceSelection(Algorithm):
    """Stance flags chosen by held-out stance prediction (module docstring).

    Parameters
    ----------
    log10_low, log10_high, log10_step: the SHOE thresholds tried,
        ``10^log10_low … 10^log10_high`` in steps of ``log10_step`` decades, on the
        detector's own statistic when it is a SHOE (the default adaptive one is),
        else on :class:`~footnav.detectors.inertial.SHOE`'s with its defaults.
    folds: K, the number of cross-validation folds over the probe stances.
    switch_ratio: a candidate replaces the detector's flags only when its score is
        below this fraction of theirs.
    probe_half_width: samples on each side of a probe averaged into its speed.
    probe_margin: samples; a candidate stance this close to a probe is held out.
    min_swing: s; a SHOE candidate's swings shorter than this are chatter inside
        one stance and become stance (a step takes far longer).
    min_stance_ratio: a SHOE candidate with fewer stances than this fraction of
        the detector's is not smoothed (scores ``inf``): whole strides without a
        stance leave the walk unconstrained, and such solves are the slowest.

    Results after :meth:`select`: ``thresholds_`` ((J,) SHOE thresholds, the
    detector's flags being candidate 0 and not listed), ``scores_`` ((J+1,)
    m²/s²), ``chosen_`` (candidate index, 0 = the detector's flags),
    ``threshold_`` (the SHOE threshold chosen, None when the detector's flags are
    kept), ``skipped_`` (why no selection was made, or "").
    """

    name: ClassVar[str] = "held-out-stance"
    log10_low: float = 6.0
    log10_high: float = 8.75
    log10_step: float = 0.25
    folds: int = 4
    switch_ratio: float = 0.6
    probe_half_width: int = 2
    probe_margin: int = 3
    min_swing: float = 0.15
    min_stance_ratio: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.log10_low) and np.isfinite(self.log10_high) and self.log10_low <= self.log10_high):
            raise ConfigError(f"{self.name}: need log10_low <= log10_high, got {self.log10_low!r}, {self.log10_high!r}")
        if not self.log10_step > 0:
            raise ConfigError(f"{self.name}: log10_step must be > 0, got {self.log10_step!r}")
        if int(self.folds) != self.folds or self.folds < 2:
            raise ConfigError(f"{self.name}: folds must be an integer >= 2, got {self.folds!r}")
        if not 0 < self.switch_ratio <= 1:
            raise ConfigError(f"{self.name}: switch_ratio must be in (0, 1], got {self.switch_ratio!r}")
        if not 0 <= self.min_stance_ratio <= 1:
            raise ConfigError(f"{self.name}: min_stance_ratio must be in [0, 1], got {self.min_stance_ratio!r}")
        if not self.min_swing >= 0:
            raise ConfigError(f"{self.name}: min_swing must be >= 0 s, got {self.min_swing!r}")
        if int(self.probe_half_width) < 0 or int(self.probe_margin) < 0:
            raise ConfigError(f"{self.name}: probe_half_width and probe_margin must be >= 0")

    def thresholds(self) -> np.ndarray:
        n = int(np.floor((self.log10_high - self.log10_low) / self.log10_step + 1e-9)) + 1
        return 10.0 ** (self.log10_low + self.log10_step * np.arange(n))

    def select(self, smoother, recording, detector, stance: np.ndarray) -> np.ndarray:
        """The stance flags to smooth ``recording`` with: ``stance`` (the detector's
        flags) or a SHOE candidate's. ``smoother`` is the calling
        :class:`~footnav.estimators.graph.GraphSmoother`; each candidate is
        smoothed by a copy of it without covariances, selection or gap fill."""
        prim = recording.primary
        stance = np.asarray(stance, bool)
        shoe = detector if isinstance(detector, SHOE) else SHOE()
        statistic = np.asarray(shoe.statistic(prim), float)
        self.thresholds_ = self.thresholds()
        self.scores_ = np.full(len(self.thresholds_) + 1, np.inf)
        self.chosen_, self.threshold_, self.skipped_ = 0, None, ""
        stances = intervals(stance)
        probes = np.array([a + int(np.argmin(statistic[a:b])) for a, b in stances[1:-1]], dtype=np.int64)
        if len(probes) < 2 * self.folds:
            self.skipped_ = f"{len(probes)} inner stances, fewer than 2 per fold"
            return stance
        inner = dataclasses.replace(
            smoother, stance_selection=None, desaturation=None, gap_fill=0.0, compute_covariance=False, mode="batch"
        )
        dt = float(np.median(np.diff(prim.t)))
        gap = int(round(self.min_swing / dt)) if dt > 0 else 0
        candidates = [stance] + [merge_short_swings(statistic < thr, gap) for thr in self.thresholds_]
        least = self.min_stance_ratio * len(stances)
        for j, flags in enumerate(candidates):
            if j == 0 or len(intervals(flags)) >= least:
                self.scores_[j] = self._score(inner, recording, flags, probes)
        best = int(np.argmin(self.scores_[1:])) + 1
        if np.isfinite(self.scores_[best]) and self.scores_[best] < self.switch_ratio * self.scores_[0]:
            self.chosen_, self.threshold_ = best, float(self.thresholds_[best - 1])
            return candidates[best]
        return stance

    def describe(self) -> str:
        """What the last :meth:`select` did, in one line."""
        if not hasattr(self, "scores_"):
            return "stance selection: not run"
        if self.skipped_:
            return f"stance selection skipped ({self.skipped_}); the detector's flags are used"
        best = int(np.argmin(self.scores_[1:])) + 1
        ratio = self.scores_[best] / self.scores_[0] if self.scores_[0] > 0 else np.inf
        if self.chosen_:
            return (f"stance selection: SHOE at threshold {self.threshold_:.3g} replaces the detector's flags "
                    f"(held-out score {ratio:.2f}x theirs, below {self.switch_ratio:g}x)")
        if not np.isfinite(self.scores_[best]):
            return "stance selection: kept the detector's flags (no SHOE candidate could be scored)"
        return (f"stance selection: kept the detector's flags (best SHOE candidate, threshold "
                f"{self.thresholds_[best - 1]:.3g}, scored {ratio:.2f}x theirs; a switch needs below {self.switch_ratio:g}x)")

    def _score(self, inner, recording, flags: np.ndarray, probes: np.ndarray) -> float:
        starts_ends = intervals(flags)
        total = 0.0
        for fold in range(int(self.folds)):
            held = probes[fold :: int(self.folds)]
            lo = np.searchsorted(held, starts_ends[:, 0] - self.probe_margin, side="left")
            hi = np.searchsorted(held, starts_ends[:, 1] + self.probe_margin, side="left")
            kept = flags.copy()
            for (a, b) in starts_ends[hi > lo]:  # a stance with a held-out probe in [a - m, b + m)
                kept[a:b] = False
            if not kept.any():
                return np.inf
            try:
                traj = dataclasses.replace(inner, detector=GivenStance.of(kept)).estimate(recording)
            except EstimationError:
                return np.inf
            speed = moving_mean(np.linalg.norm(traj.velocity, axis=1), int(self.probe_half_width))
            total += float(np.sum(speed[held] ** 2))
        return total


def as_stance_selection(value, owner: str) -> HeldOutStanceSelection | None:
    """A ``stance_selection`` setting from what a user may give: None or False
    (off), True (defaults), a dict of parameters (``--set
    stance_selection='{"folds": 5}'``) or the object
    (:func:`footnav.base.as_parameter_object`)."""
    return as_parameter_object(value, HeldOutStanceSelection, owner, "stance_selection")


__all__ = ["HeldOutStanceSelection", "as_stance_selection"]
