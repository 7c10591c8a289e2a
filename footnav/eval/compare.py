"""Run several estimators on several recordings and score each run.

:func:`compare` is what ``footnav compare`` does before it writes anything: every
estimator (a registry name such as ``"ekf"`` or an :class:`Estimator` object) runs on
every recording; each run's trajectory, wall-clock time and
:func:`footnav.eval.metrics.evaluate` dict is kept in a :class:`Run`.

Failure policy:

* an estimator that is not part of this build
  (:class:`~footnav.errors.EstimatorUnavailable`) is *skipped*, with a note, for
  every recording;
* an :class:`EstimationError` (the estimator could not give a trustworthy answer on
  this recording) is kept as a ``"failed"`` run with its message: the comparison
  reports it, the command exits non-zero;
* a trajectory with non-finite positions is a ``"failed"`` run too;
* any other exception (bad data, a bug) propagates.

Each run is :func:`footnav.pipeline.run_one`: a multi-IMU recording given to a
single-IMU estimator without a ``fusion`` is fused by ``DEFAULT_FUSION`` first (with
a note); metrics are computed on the recording the estimator actually ran on.

:func:`verdict` turns the runs into the report's summary: per kind of truth, the
best smoother against the best filter and the graph against each estimator.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError, EstimationError, EstimatorUnavailable
from footnav.estimators.base import Estimator
from footnav.eval.constrained import anchored_metrics, anchored_spec
from footnav.eval.metrics import evaluate
from footnav.eval.statistics import gain_text, lower_first
from footnav.eval.timing import warm_up
from footnav.pipeline import DEFAULT_FUSION, RunSpec, run_one

DEFAULT_ESTIMATORS = ("pns", "ekf", "ekf-rts", "graph")
METRIC_KEYS = ("ate_m", "end_error_m", "end_error_pct", "distance_m", "steps")


@dataclass
class Run:
    """One estimator on one recording.

    Attributes
    ----------
    recording: the recording's report name (unique within a comparison).
    estimator: the estimator's name.
    status: ``"ok"``, ``"unavailable"`` (not in this build) or ``"failed"``.
    trajectory: the estimate (None unless ok).
    metrics: :func:`evaluate`'s dict plus ``runtime_s``, the wall-clock time of the
        estimate after the estimator's warm-up (keys present, None, unless ok).
    note: why it was skipped or failed.
    input: the recording the estimator ran on (the fused one for a single-IMU
        estimator on an IMU array), None unless ok.
    """

    recording: str
    estimator: str
    status: str
    trajectory: Trajectory | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    note: str = ""
    input: Recording | None = None

    def to_dict(self) -> dict[str, Any]:
        out = {k: None for k in (*METRIC_KEYS, "runtime_s")}
        out.update(self.metrics)
        out["status"] = self.status
        if self.note:
            out["note"] = self.note
        if self.trajectory is not None:
            out["settings"] = _jsonable(self.trajectory.settings)
        if self.input is not None:
            from footnav.arrays.fusion import describe_input

            out["input"] = describe_input(self.input)  # the streams / fusion the estimator got
        return out


@dataclass
class Comparison:
    """All runs of a comparison, with the recordings they ran on."""

    recordings: dict[str, Recording]
    estimators: list[str]
    runs: list[Run]
    notes: list[str] = field(default_factory=list)
    #: estimator name → ``"filter"`` or ``"smoother"`` (:attr:`Estimator.kind`)
    kinds: dict[str, str] = field(default_factory=dict)
    #: estimator name → its warm-up (:func:`footnav.eval.timing.warm_up`, plus the
    #: ``recording`` it ran on); every ``runtime_s`` is measured after it
    warmup: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the ablation of the robustness steps (``footnav compare --ablation``,
    #: :func:`footnav.eval.ablation.ablate_comparison`), None when not asked for
    ablation: dict[str, Any] | None = None

    def run(self, recording: str, estimator: str) -> Run | None:
        for r in self.runs:
            if r.recording == recording and r.estimator == estimator:
                return r
        return None

    def ok_runs(self, recording: str) -> list[Run]:
        return [r for r in self.runs if r.recording == recording and r.status == "ok"]

    @property
    def failed(self) -> list[Run]:
        return [r for r in self.runs if r.status == "failed"]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def _unique_names(recordings: Sequence[Recording]) -> list[str]:
    names, seen = [], {}
    for rec in recordings:
        base = rec.name
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return names


def _resolve(spec: str | Estimator | RunSpec, make: Callable[[str], Estimator] | None,
             fusion: str | None) -> tuple[RunSpec | None, str, str]:
    """(run spec or None, name, note): an estimator this build lacks gives None."""
    if not isinstance(spec, RunSpec):
        spec = RunSpec(spec, fusion=fusion)
    elif fusion is not None and spec.fusion is None:
        spec = dataclasses.replace(spec, fusion=fusion)
    name = spec.name
    try:
        if make is not None and isinstance(spec.estimator, str):
            spec = dataclasses.replace(spec, estimator=make(spec.estimator))
        spec.build()  # unknown names and bad settings fail now, before any run
    except EstimatorUnavailable as exc:
        return None, name, f"estimator {name!r} skipped: {exc}"
    return spec, name, ""


def compare(
    recordings: Sequence[Recording],
    estimators: Sequence[str | Estimator | RunSpec] = DEFAULT_ESTIMATORS,
    fusion: str | None = None,
    make: Callable[[str], Estimator] | None = None,
    progress: Callable[[str], None] | None = None,
    anchor_every: int | None = None,
    warmup: bool = True,
) -> Comparison:
    """Run every estimator on every recording (see the module docstring) through
    :func:`footnav.pipeline.run_one`.

    ``estimators``: registry names, configured estimator objects (each run uses a
    fresh clone) or :class:`~footnav.pipeline.RunSpec`. ``fusion``: fusion strategy
    for multi-IMU recordings given to single-IMU estimators (for specs without
    one). ``make``: how names become estimators (default: the registry).
    ``progress``: called with one line per finished run. ``anchor_every``: give
    every K-th measured footprint as an anchor to the estimators that take
    constraints and score the others (:mod:`footnav.eval.constrained`).
    ``warmup``: before an
    estimator's first timed run, run it on the first seconds of that recording
    (:func:`footnav.eval.timing.warm_up`), so ``runtime_s`` excludes numba
    compilation and imports; the warm-up's timings are kept in
    :attr:`Comparison.warmup`.
    """
    if not recordings:
        raise ConfigError("nothing to compare: no recordings given")
    if not estimators:
        raise ConfigError("nothing to compare: no estimators given")
    resolved = [_resolve(s, make, fusion) for s in estimators]
    names = [n for _, n, _ in resolved]
    if len(set(names)) != len(names):
        raise ConfigError(f"estimator names must be unique in a comparison, got {names}")
    notes = [note for _, _, note in resolved if note]
    if all(spec is None for spec, _, _ in resolved):
        raise ConfigError("none of the estimators is available in this build: " + "; ".join(notes))
    rec_names = _unique_names(recordings)
    runs: list[Run] = []
    warm: dict[str, dict[str, Any]] = {}
    for rname, rec in zip(rec_names, recordings):
        for spec, name, note in resolved:
            if spec is None:
                runs.append(Run(rname, name, "unavailable", metrics={}, note=note))
                continue
            if warmup and name not in warm:
                def once(r, spec=spec, rname=rname):
                    run_one(spec, r, default_fusion=DEFAULT_FUSION, label=rname)

                warm[name] = {"recording": rname, **warm_up(once, rec)}
                if progress:
                    w = warm[name]
                    progress(f"{name}: warm-up on the first {w['warmup_samples']} samples of {rname}: "
                             + (f"{w['warmup_s']:.2f} s, of which compilation ≈ {w['compile_s']:.2f} s"
                                if w["warmup_error"] is None else f"failed ({w['warmup_error']})"))
            used = None
            if anchor_every:
                spec, used, cnote = anchored_spec(spec, rec, anchor_every)
                if cnote and cnote not in notes:
                    notes.append(cnote)
            try:
                result = run_one(spec, rec, default_fusion=DEFAULT_FUSION, label=rname)
            except EstimationError as exc:
                msg = f"{name} on {rname}: {exc}"
                runs.append(Run(rname, name, "failed", note=msg))
                if progress:
                    progress(f"{rname}: {name} FAILED: {exc}")
                continue
            notes += [n for n in result.notes if n not in notes]
            metrics = evaluate(result.trajectory, result.input)
            metrics["runtime_s"] = result.runtime_s
            metrics.update(anchored_metrics(result.trajectory, result.input, used, spec))
            runs.append(Run(rname, name, "ok", trajectory=result.trajectory, metrics=metrics, input=result.input))
            if progress:
                key = metrics.get("primary_metric")
                err = metrics.get(key) if key else None
                progress(f"{rname}: {name} in {result.runtime_s:.2f} s"
                         + (f", {METRIC_LABELS.get(key, key).split(' against')[0]} {err:.3f} m" if err is not None else ""))
    kinds = {name: spec.build().kind for spec, name, _ in resolved if spec is not None}
    return Comparison(dict(zip(rec_names, recordings)), names, runs, notes, kinds, warm)


#: the error each kind of truth ranks estimators by (:func:`footnav.eval.metrics.evaluate`):
#: trajectory errors against dense truth positions and footprint errors against sparse
#: measured footprints are separate metrics, never pooled into one median
PRIMARY_METRICS = {"trajectory": "ate_m", "footprints": "footprint_rmse_m"}
METRIC_LABELS = {
    "ate_m": "ATE against truth positions",
    "footprint_rmse_m": "footprint RMSE against measured footprints",
    "pyshoe_m": "pyshoe error",
    "end_error_m": "end error",
}


def truth_kind(comp: Comparison, rname: str) -> str | None:
    """``"trajectory"``, ``"footprints"`` or None: what the recording's errors are
    measured against (:func:`footnav.eval.metrics.evaluate`'s ``truth_kind``: dense
    positions win over footprints when a recording has both)."""
    for run in comp.ok_runs(rname):
        if run.metrics.get("truth_kind"):
            return run.metrics["truth_kind"]
    truth = comp.recordings[rname].truth
    if truth is not None and truth.position is not None:
        return "trajectory"
    if truth is not None and truth.footprints is not None:
        return "footprints"
    return None


def by_truth(comp: Comparison, kind: str | None) -> Comparison:
    """The comparison restricted to the recordings whose :func:`truth_kind` is
    ``kind``: medians, pairs and the verdict on one kind of truth never see the
    other kind's recordings."""
    keep = [n for n in comp.recordings if truth_kind(comp, n) == kind]
    return dataclasses.replace(comp, recordings={n: comp.recordings[n] for n in keep},
                               runs=[r for r in comp.runs if r.recording in keep])


def estimator_kind(comp: Comparison, name: str) -> str | None:
    """``"filter"`` or ``"smoother"`` (:attr:`Estimator.kind`), None when unknown
    (an estimator this build lacks)."""
    return comp.kinds.get(name)


def pairwise(comp: Comparison, a: str, b: str, key: str = "ate_m") -> dict[str, Any] | None:
    """How ``a`` and ``b`` compare on ``key`` over the recordings where both have
    it, the lower one first (:func:`footnav.eval.statistics.lower_first`): ``a``,
    ``b`` (possibly swapped), ``key``, ``wins`` (recordings where ``a`` is lower),
    ``losses``, ``n``, ``median_gain_pct`` = median of ``100 (b - a) / b``,
    ``gain_interval_pct`` its 95 % bootstrap interval over the recordings and
    ``sign_test_p`` the two-sided sign test of wins against losses."""
    va, vb = [], []
    for rname in comp.recordings:
        ra, rb = comp.run(rname, a), comp.run(rname, b)
        if ra and rb and ra.status == "ok" and rb.status == "ok":
            va.append(ra.metrics.get(key))
            vb.append(rb.metrics.get(key))
    p = lower_first(a, va, b, vb)
    return None if p is None else {**p, "key": key}


#: fewest recordings for which :func:`verdict` quotes the interval and the sign test
#: (below 6 the sign test cannot reach p < 0.05 even when a wins every time)
MIN_RECORDINGS_FOR_TESTS = 6


def median_metric(comp: Comparison, estimator: str, key: str = "ate_m") -> float | None:
    vals = [r.metrics.get(key) for r in comp.runs if r.estimator == estimator and r.status == "ok"]
    vals = [v for v in vals if v is not None]
    return float(np.median(vals)) if vals else None


def scored_recordings(comp: Comparison, key: str) -> list[str]:
    """Recordings on which at least one estimator has ``key``."""
    return [n for n in comp.recordings if any(r.metrics.get(key) is not None for r in comp.ok_runs(n))]


def _gain_clause(p: dict[str, Any], tests: bool = True) -> str:
    text = f"{gain_text(p)} ({p['a']} lower on {p['wins']} of {p['n']} recordings"
    if tests and p["n"] >= MIN_RECORDINGS_FOR_TESTS:
        lo, hi = p["gain_interval_pct"]
        text += f"; 95 % bootstrap interval {lo:+.1f} to {hi:+.1f} %, sign test p = {p['sign_test_p']:.2g}"
    return text + ")"


def best_of_kind(comp: Comparison, kind: str, key: str) -> tuple[str, float] | None:
    """(name, median) of the ``kind`` (``"filter"``/``"smoother"``) estimator with the
    lowest median ``key``; None when none of that kind has one."""
    meds = [(m, n) for n in comp.estimators if estimator_kind(comp, n) == kind
            and (m := median_metric(comp, n, key)) is not None]
    return (min(meds)[1], min(meds)[0]) if meds else None


def verdict_for(comp: Comparison, key: str) -> str | None:
    """The verdict on one error ``key``: the best smoother against the best filter,
    then the graph against each other estimator; None when no estimator has ``key``."""
    label = METRIC_LABELS.get(key, key)
    have = [n for n in comp.estimators if median_metric(comp, n, key) is not None]
    if not have:
        return None
    n_rec = len(scored_recordings(comp, key))
    head = f"{label[0].upper()}{label[1:]} ({n_rec} recording{'s' if n_rec != 1 else ''}):"
    if len(have) == 1:
        return f"{head} only {have[0]} has one, median {median_metric(comp, have[0], key):.3f} m."
    sentences = []
    bf, bs = best_of_kind(comp, "filter", key), best_of_kind(comp, "smoother", key)
    stated = set()
    if bf and bs:
        p = pairwise(comp, bs[0], bf[0], key)
        if p is None:
            sentences.append(f"the best smoother, {bs[0]}, and the best filter, {bf[0]}, never ran on the same recording")
        else:
            sentences.append(f"best smoother ({bs[0]}, median {bs[1]:.3f} m) against best filter ({bf[0]}, "
                             f"median {bf[1]:.3f} m): {_gain_clause(p)}")
            stated.add(frozenset((bs[0], bf[0])))
    else:
        missing = "smoother" if bf else "filter"
        sentences.append(f"no {missing} has one here, so there is no filter-against-smoother comparison")
    if "graph" in have:
        others = [n for n in have if n != "graph" and frozenset(("graph", n)) not in stated]
        clauses = [_gain_clause(p, tests=False) for n in others if (p := pairwise(comp, "graph", n, key))]
        if clauses:
            sentences.append("graph against each other estimator: " + "; ".join(clauses))
    elif not (bf and bs):
        ranked = sorted((median_metric(comp, n, key), n) for n in have)
        p = pairwise(comp, ranked[0][1], ranked[1][1], key)
        if p is not None:
            sentences.append(f"lowest two medians: {_gain_clause(p)}")
    return head + " " + ". ".join(sentences) + "."


def verdict(comp: Comparison) -> str:
    """The report's summary: per kind of truth (:data:`PRIMARY_METRICS`, over the
    recordings of that kind only, :func:`by_truth`) the best smoother against the best filter (:attr:`Estimator.kind`) and
    the graph against each other estimator, every gain as "A is X % lower than B"
    with X the median over recordings of (B - A)/B."""
    return " ".join(verdict_parts(comp))


def verdict_parts(comp: Comparison) -> list[str]:
    """:func:`verdict` as one paragraph per kind of truth, then the definition of X."""
    parts = [v for truth, key in PRIMARY_METRICS.items() if (v := verdict_for(by_truth(comp, truth), key))]
    if not parts:
        return ["No estimator has an error on these recordings (no usable truth, or no estimator ran)."]
    if any("% lower than" in p for p in parts):
        parts.append("(X % lower: the median over recordings of (B - A)/B.)")
    return parts


__all__ = ["Run", "Comparison", "compare", "pairwise", "median_metric", "verdict", "verdict_for", "best_of_kind",
           "estimator_kind", "scored_recordings", "DEFAULT_ESTIMATORS", "MIN_RECORDINGS_FOR_TESTS",
           "PRIMARY_METRICS", "METRIC_LABELS", "truth_kind", "by_truth", "verdict_parts"]
