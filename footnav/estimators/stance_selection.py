"""Choosing a walk's stance flags by how well an estimator predicts stances it was not told about.

:class:`HeldOutStanceSelection` wraps any estimator that takes a stance pipeline
(``stance``, :class:`~footnav.detectors.stance_pipeline.StancePipeline`) or a
``detector``, as scikit-learn's GridSearchCV wraps a model: it is itself an
:class:`~footnav.estimators.base.Estimator`, and hands each candidate's flags to
the wrapped estimator through a :class:`~footnav.detectors.labels.GivenStance`
detector.

A detector threshold that suits one walk fails another: at a run the walking
threshold misses the brief, busy stances, and in a slow walk it calls the slow
parts of a swing a stance. A smoother's own cost cannot choose, because fewer
zero-velocity factors always mean less conflict. Held-out prediction can: a
trajectory built from good stance flags should find the foot at rest in a stance
it was not told about.

Each candidate set of stance flags ``F_j`` — the pipeline's own (``j = 0``:
detection and gap fill) and SHOE at thresholds ``10^log10_low … 10^log10_high`` — is
scored by ``folds``-fold cross-validation over probe stances:

* probes: the quietest sample (lowest SHOE statistic) of each of the pipeline's
  stances except the first and the last; probe ``i`` belongs to fold ``i mod K``;
* fold ``f``: every stance of ``F_j`` that comes within ``probe_margin`` samples of
  one of the fold's probes is removed, the walk is estimated, and the fold scores
  ``Σ_probes s̄²``, ``s̄`` the mean estimated speed (m/s) over the probe ±
  ``probe_half_width`` samples;
* ``C_j = Σ_f score_f`` (m²/s²); an estimate that fails scores ``inf``, and so does
  a candidate with fewer than ``min_stance_ratio`` times the pipeline's stances,
  which is not estimated at all.

The candidate with the lowest score replaces the pipeline's flags only if
``C_j < switch_ratio · C_0``: on most walks the criterion is flat near its minimum
and the pipeline's flags are kept. Candidates' swings shorter than ``min_swing`` are
merged into stance (a fixed threshold chatters inside a rolling stance). The cost
is ``(1 + number of thresholds) × folds`` extra estimates, so it is opt-in, for
refining a recorded walk offline; measured effects are in
docs/results/stance-selection.md.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from footnav.base import as_parameter_object
from footnav.data.model import Recording, Trajectory, intervals
from footnav.detectors.inertial import SHOE
from footnav.detectors.labels import GivenStance
from footnav.detectors.stance_pipeline import merge_short_swings, moving_mean
from footnav.errors import ConfigError, EstimationError
from footnav.estimators.base import Estimator

#: settings of the wrapped estimator that make a scoring estimate cheaper without
#: changing its trajectory (applied where the estimator has them)
SCORING_SETTINGS = {"compute_covariance": False, "mode": "batch"}



@dataclass
class HeldOutStanceSelection(Estimator):
    """An estimator whose stance flags are chosen by held-out stance prediction (module docstring).

    Parameters
    ----------
    estimator: the wrapped estimator, with a ``stance`` pipeline or a ``detector``
        setting (None only inside an estimator that runs the selection on itself,
        :meth:`estimate_with`).
    log10_low, log10_high, log10_step: the SHOE thresholds tried,
        ``10^log10_low … 10^log10_high`` in steps of ``log10_step`` decades, on the
        detector's own statistic when it is a SHOE (the default adaptive one is),
        else on :class:`~footnav.detectors.inertial.SHOE`'s with its defaults.
    folds: K, the number of cross-validation folds over the probe stances.
    switch_ratio: a candidate replaces the pipeline's flags only when its score is
        below this fraction of theirs (0.6: the criterion is flat near its minimum
        on most walks, and a switch must be clearly better).
    probe_half_width: samples on each side of a probe averaged into its speed.
    probe_margin: samples; a candidate stance this close to a probe is held out.
    min_swing: s; a SHOE candidate's swings shorter than this are chatter inside
        one stance and become stance (a step takes far longer).
    min_stance_ratio: a SHOE candidate with fewer stances than this fraction of
        the pipeline's is not estimated (scores ``inf``): whole strides without a
        stance leave the walk unconstrained, and such solves are the slowest.

    Results (after :meth:`estimate`): ``thresholds_`` ((J,) SHOE thresholds, the
    pipeline's flags being candidate 0 and not listed), ``scores_`` ((J+1,)
    m²/s²), ``chosen_`` (candidate index, 0 = the pipeline's flags),
    ``threshold_`` (the SHOE threshold chosen, None when the pipeline's flags are
    kept), ``skipped_`` (why no selection was made, or ""), ``stance_`` (the flags
    used) and ``estimator_`` (the wrapped estimator as run on them).
    """

    name: ClassVar[str] = "held-out-stance"
    estimator: Estimator | None = None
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
        if self.estimator is not None and not isinstance(self.estimator, Estimator):
            raise ConfigError(f"{self.name}: estimator must be an Estimator, got {self.estimator!r}")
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

    # ------------------------------------------------------------ estimator
    def estimate(self, recording: Recording) -> Trajectory:
        if self.estimator is None:
            raise ConfigError(f"{self.name}: no estimator to wrap (HeldOutStanceSelection(estimator=...))")
        return self.estimate_with(self.estimator, recording)

    def notes(self) -> list[str]:
        inner = getattr(self, "estimator_", None)
        return (inner.notes() if inner is not None else []) + ([self.describe()] if hasattr(self, "scores_") else [])

    def estimate_with(self, estimator: Estimator, recording: Recording) -> Trajectory:
        """:meth:`estimate` with ``estimator`` wrapped (its own settings, not this
        object's ``estimator``); the results are kept here."""
        recording, stance, detector = self._base_flags(estimator, recording)
        flags = self.select(estimator, recording, detector, stance) if stance.any() else stance
        self.stance_ = flags
        self.estimator_ = self._given(estimator, flags)
        return self.estimator_.estimate(recording)

    def estimate_for(self, owner: Estimator, recording: Recording) -> Trajectory:
        """:meth:`estimate_with` around a copy of ``owner`` (an estimator whose
        ``stance_selection`` setting is this object) without it; the copy's results
        are taken over onto ``owner`` (this object's own stay here), its ``timing_``
        led by the whole selection's seconds, the trajectory's settings ``owner``'s."""
        t0 = time.perf_counter()
        inner = dataclasses.replace(owner, stance_selection=None)
        traj = self.estimate_with(inner, recording)
        fitted = self.estimator_
        for key, value in vars(fitted).items():
            if key.endswith("_") and not key.startswith("_"):
                setattr(owner, key, value)
        owner.timing_ = {"stance selection": time.perf_counter() - t0, **fitted.timing_}
        return dataclasses.replace(traj, settings=owner.get_params())

    def _base_flags(self, estimator, recording):
        """(recording as the estimator sees it, candidate-0 flags, detector): the
        stance pipeline's desaturation, detection and gap fill, or the plain
        detector of an estimator without a pipeline."""
        params = estimator.get_params(deep=False)
        if params.get("stance") is not None:  # the EKF takes an optional pipeline
            pipe = params["stance"]
            recording = pipe.desaturate(recording)
            bound = pipe.prepare(recording, params.get("sensor", "auto")).run(recording.primary)
            return recording, bound.stance_, bound.detector
        if "detector" in params:
            det = params["detector"].prepare(recording)
            return recording, np.asarray(det.detect(recording.primary), bool), det
        raise ConfigError(f"{self.name}: estimator {estimator.name!r} takes neither a stance pipeline nor a detector")

    @staticmethod
    def _given(estimator, flags: np.ndarray, scoring: bool = False):
        """A copy of ``estimator`` that uses exactly ``flags`` as its stances (a
        pipeline's detection, desaturation and gap fill replaced; its rejection and
        trust limit kept), and with ``scoring`` the cheaper :data:`SCORING_SETTINGS`."""
        est = estimator.clone()
        params = est.get_params(deep=False)
        if params.get("stance") is not None:  # the EKF takes an optional pipeline
            pipe = dataclasses.replace(params["stance"], detector=GivenStance.of(flags), desaturation=None, gap_fill=0.0)
            est.set_params(stance=pipe)
        else:
            est.set_params(detector=GivenStance.of(flags))
        if scoring:
            est.set_params(**{k: v for k, v in SCORING_SETTINGS.items() if k in params})
        return est

    # ------------------------------------------------------------ selection
    def select(self, estimator, recording, detector, stance: np.ndarray) -> np.ndarray:
        """The stance flags to estimate ``recording`` with: ``stance`` (candidate 0)
        or a SHOE candidate's; each is scored with a copy of ``estimator``."""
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
        dt = float(np.median(np.diff(prim.t)))
        gap = int(round(self.min_swing / dt)) if dt > 0 else 0
        candidates = [stance] + [merge_short_swings(statistic < thr, gap) for thr in self.thresholds_]
        least = self.min_stance_ratio * len(stances)
        for j, flags in enumerate(candidates):
            if j == 0 or len(intervals(flags)) >= least:
                self.scores_[j] = self._score(estimator, recording, flags, probes)
        best = int(np.argmin(self.scores_[1:])) + 1
        if np.isfinite(self.scores_[best]) and self.scores_[best] < self.switch_ratio * self.scores_[0]:
            self.chosen_, self.threshold_ = best, float(self.thresholds_[best - 1])
            return candidates[best]
        return stance

    def describe(self) -> str:
        """What the last selection did, in one line."""
        if not hasattr(self, "scores_"):
            return "stance selection: not run"
        if self.skipped_:
            return f"stance selection skipped ({self.skipped_}); the stance pipeline's flags are used"
        best = int(np.argmin(self.scores_[1:])) + 1
        ratio = self.scores_[best] / self.scores_[0] if self.scores_[0] > 0 else np.inf
        if self.chosen_:
            return (f"stance selection: SHOE at threshold {self.threshold_:.3g} replaces the detector's flags "
                    f"(held-out score {ratio:.2f}x theirs, below {self.switch_ratio:g}x)")
        if not np.isfinite(self.scores_[best]):
            return "stance selection: kept the detector's flags (no SHOE candidate could be scored)"
        return (f"stance selection: kept the detector's flags (best SHOE candidate, threshold "
                f"{self.thresholds_[best - 1]:.3g}, scored {ratio:.2f}x theirs; a switch needs below {self.switch_ratio:g}x)")

    def _score(self, estimator, recording, flags: np.ndarray, probes: np.ndarray) -> float:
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
                traj = self._given(estimator, kept, scoring=True).estimate(recording)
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
