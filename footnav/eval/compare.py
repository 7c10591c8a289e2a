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

:func:`verdict` turns the runs into the report's one-sentence summary.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError, EstimationError, EstimatorUnavailable
from footnav.estimators.base import Estimator
from footnav.eval.metrics import evaluate
from footnav.eval.statistics import paired_gain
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
    metrics: :func:`evaluate`'s dict plus ``runtime_s`` (keys present, None, unless ok).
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

    def as_json(self) -> dict[str, Any]:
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
) -> Comparison:
    """Run every estimator on every recording (see the module docstring) through
    :func:`footnav.pipeline.run_one`.

    ``estimators``: registry names, configured estimator objects (each run uses a
    fresh clone) or :class:`~footnav.pipeline.RunSpec`. ``fusion``: fusion strategy
    for multi-IMU recordings given to single-IMU estimators (for specs without
    one). ``make``: how names become estimators (default: the registry).
    ``progress``: called with one line per finished run.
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
    for rname, rec in zip(rec_names, recordings):
        for spec, name, note in resolved:
            if spec is None:
                runs.append(Run(rname, name, "unavailable", metrics={}, note=note))
                continue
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
            runs.append(Run(rname, name, "ok", trajectory=result.trajectory, metrics=metrics, input=result.input))
            if progress:
                ate = metrics.get("ate_m")
                progress(f"{rname}: {name} in {result.runtime_s:.2f} s" + (f", ATE {ate:.3f} m" if ate is not None else ""))
    return Comparison(dict(zip(rec_names, recordings)), names, runs, notes)


def pairwise(comp: Comparison, a: str, b: str, key: str = "ate_m") -> dict[str, Any] | None:
    """How ``a`` fares against ``b`` on ``key`` over the recordings where both have it:
    ``wins`` (a lower), ``losses`` (a higher), ``n``, ``median_gain_pct`` = median of
    ``100 (1 - a/b)``, ``gain_interval_pct`` its 95 % bootstrap interval over the
    recordings and ``sign_test_p`` the two-sided sign test of wins against losses
    (:mod:`footnav.eval.statistics`)."""
    va, vb = [], []
    for rname in comp.recordings:
        ra, rb = comp.run(rname, a), comp.run(rname, b)
        if ra and rb and ra.status == "ok" and rb.status == "ok":
            va.append(ra.metrics.get(key))
            vb.append(rb.metrics.get(key))
    p = paired_gain(va, vb)
    return None if p is None else {"a": a, "b": b, "key": key, **p}


#: fewest recordings for which :func:`verdict` quotes the interval and the sign test
#: (below 6 the sign test cannot reach p < 0.05 even when a wins every time)
MIN_RECORDINGS_FOR_TESTS = 6


def median_metric(comp: Comparison, estimator: str, key: str = "ate_m") -> float | None:
    vals = [r.metrics.get(key) for r in comp.runs if r.estimator == estimator and r.status == "ok"]
    vals = [v for v in vals if v is not None]
    return float(np.median(vals)) if vals else None


def verdict(comp: Comparison, key: str = "ate_m") -> str:
    """One sentence: the smoother (``graph``) against the filter (``ekf``) when both
    ran, else the estimator with the lowest median ``key`` against the runner-up."""
    label = {"ate_m": "ATE", "pyshoe_m": "pyshoe error", "end_error_m": "end error"}.get(key, key)
    ranked = sorted((m, n) for n in comp.estimators if (m := median_metric(comp, n, key)) is not None)
    if not ranked:
        return f"No estimator has a {label} on these recordings (no usable truth, or no estimator ran)."
    if len(ranked) == 1:
        return f"Only {ranked[0][1]} has a {label} here: median {ranked[0][0]:.3f} m."
    have = {n for _, n in ranked}
    a, b = ("graph", "ekf") if {"graph", "ekf"} <= have else (ranked[0][1], ranked[1][1])
    p = pairwise(comp, a, b, key)
    if p is None:
        return f"{a} and {b} never have a {label} on the same recording."
    verb = "beats" if p["median_gain_pct"] >= 0 else "trails"
    text = (f"{a} {verb} {b} by {abs(p['median_gain_pct']):.1f} % in {label} on {p['wins']}/{p['n']} "
            f"recordings (median per-recording gain; {a} is better on {p['wins']} of the {p['n']} "
            f"recordings both were scored on)")
    if p["n"] < MIN_RECORDINGS_FOR_TESTS:
        return text + "."
    lo, hi = p["gain_interval_pct"]
    return text + f"; 95 % bootstrap interval of the gain {lo:+.1f} to {hi:+.1f} %, sign test p = {p['sign_test_p']:.2g}."


__all__ = ["Run", "Comparison", "compare", "pairwise", "median_metric", "verdict", "DEFAULT_ESTIMATORS",
           "MIN_RECORDINGS_FOR_TESTS"]
