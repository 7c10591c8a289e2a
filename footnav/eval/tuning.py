"""Auto-tuning of an estimator's settings against a metric, and leave-one-recording-out
cross-validation of that tuning.

The thesis found that "every sensor and lap needed retuning". Cross-validation
measures it: for each recording r,

* **self-tuned** error: the settings tuned on r alone, evaluated on r (the optimistic
  figure a per-lap tuning reports);
* **cross-tuned** error: the settings tuned on every *other* recording, evaluated on
  r (what a user gets on a new walk);
* the **gap** cross − self: near zero for an estimator that needs no per-recording
  tuning, large for one that does.

A search space maps a setting name (``set_params`` syntax, nested with ``__``:
``"detector__threshold"``) to ``(low, high)`` — searched on a log scale — or
``(low, high, "linear")``. Searches work in the unit cube of those scales:

* ``"grid"``: ``n_grid`` points per dimension (log-spaced by default);
* ``"nelder-mead"``: :func:`scipy.optimize.minimize` (Nelder-Mead, bounded to the
  cube, at most ``max_evals`` evaluations) from the cube's centre;
* ``"grid+nelder-mead"`` (default for :func:`tune`): the grid, then Nelder-Mead from
  its best point with an initial simplex one grid step wide.

Every (settings, recording) evaluation is cached in an :class:`Evaluator`, so the
cross-validation on a grid costs one grid × recordings matrix of runs in total: the
fold for r only re-aggregates the columns of the others. A run that fails
(:class:`~footnav.errors.EstimationError`, or an unexpected exception: an estimator
bug, recorded in :attr:`Evaluator.failures`) or yields no value scores ``penalty``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError, FootnavError

METHODS = ("grid", "nelder-mead", "grid+nelder-mead")
DEFAULT_PENALTY = 100.0  # metres: a failed run is worse than any real one


@dataclass(frozen=True)
class Param:
    """One tuned setting: ``name`` (``set_params`` key), bounds, scale."""

    name: str
    low: float
    high: float
    log: bool = True

    def __post_init__(self) -> None:
        if not (self.high > self.low) or (self.log and self.low <= 0):
            raise ConfigError(f"tuning range of {self.name!r} must satisfy 0 < low < high on a log scale "
                              f"(low < high on a linear one); got ({self.low}, {self.high})")

    def value(self, u: float) -> float:
        """Unit-cube coordinate → setting value."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


def parse_space(space: Mapping[str, Sequence[Any]] | Sequence[Param]) -> list[Param]:
    """``{"k_d": (1e-4, 1.0), "cf_threshold": (0.1, 1.0, "linear")}`` → Params."""
    if not isinstance(space, Mapping):
        return list(space)
    out = []
    for name, spec in space.items():
        if len(spec) not in (2, 3) or (len(spec) == 3 and spec[2] not in ("log", "linear")):
            raise ConfigError(f"tuning range of {name!r} must be (low, high) or (low, high, 'log'|'linear')")
        out.append(Param(name, float(spec[0]), float(spec[1]), log=len(spec) == 2 or spec[2] == "log"))
    if not out:
        raise ConfigError("the tuning space is empty")
    return out


def metric_function(metric: str | Callable[[Trajectory, Recording], float | None]):
    """A key of :func:`footnav.eval.metrics.evaluate` or a callable (traj, rec) → value."""
    if callable(metric):
        return metric
    from footnav.eval.metrics import evaluate

    def by_key(traj: Trajectory, rec: Recording):
        values = evaluate(traj, rec)
        numeric = sorted(k for k, v in values.items() if v is None or isinstance(v, (int, float)) and not isinstance(v, bool))
        if metric not in numeric:
            raise ConfigError(f"unknown metric {metric!r}; the numeric metrics evaluate() gives are {', '.join(numeric)}")
        return values[metric]

    return by_key


class Evaluator:
    """Runs an estimator with given settings on recordings and caches the metric.

    ``estimator``: a registry name, an :class:`~footnav.estimators.base.Estimator`
    instance (its settings are the base; tuned ones are set on a clone) or a
    :class:`~footnav.pipeline.RunSpec`. Each run is
    :func:`footnav.pipeline.run_one`, the runner ``compare`` and ``bench`` use.
    """

    def __init__(self, estimator, recordings: Sequence[Recording], metric="pyshoe_m",
                 base_settings: Mapping[str, Any] | None = None, penalty: float = DEFAULT_PENALTY):
        from footnav.pipeline import RunSpec

        spec = estimator if isinstance(estimator, RunSpec) else RunSpec(estimator)
        if base_settings:
            spec = dataclasses.replace(spec, settings={**spec.settings, **dict(base_settings)})
        self.estimator = spec.build()  # bad base settings fail here
        self.spec = dataclasses.replace(spec, estimator=self.estimator, preset=None, settings={}, detector=None,
                                        threshold=None)
        self.recordings = list(recordings)
        if not self.recordings:
            raise ConfigError("tuning needs at least one recording")
        self.metric_name = metric if isinstance(metric, str) else getattr(metric, "__name__", "metric")
        self.metric = metric_function(metric)
        self.penalty = float(penalty)
        self.cache: dict[tuple, float] = {}
        self.failures: dict[tuple, str] = {}

    @staticmethod
    def _key(settings: Mapping[str, float], index: int) -> tuple:
        return (tuple(sorted((k, float(f"{v:.10g}")) for k, v in settings.items())), index)

    def error(self, settings: Mapping[str, float], index: int) -> float:
        """Metric of recording ``index`` with ``settings`` (cached; failures → penalty;
        a metric the recording cannot give, e.g. no truth, is a :class:`ConfigError`)."""
        key = self._key(settings, index)
        if key not in self.cache:
            from footnav.outputs import exit_if_signalled
            from footnav.pipeline import run_one

            exit_if_signalled()  # a SIGTERM lost inside compiled code still ends the search

            spec = dataclasses.replace(self.spec, settings=dict(settings))
            try:
                run = run_one(spec, self.recordings[index])
                value = self.metric(run.trajectory, run.input)
                if value is None:  # the recording's truth lacks what the metric needs, whatever the settings
                    raise ConfigError(f"{self.recordings[index].name}: metric {self.metric_name!r} is not available "
                                      "on this recording (its truth lacks what the metric needs)")
            except ConfigError:
                raise
            except FootnavError as exc:
                self.failures[key] = f"{type(exc).__name__}: {exc}"
                value = None
            except Exception as exc:  # an estimator bug: one bad run must not end a long search
                self.failures[key] = f"unexpected {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                value = None
            if value is None or not math.isfinite(float(value)):
                self.failures.setdefault(key, f"metric {self.metric_name!r} not available")
                value = self.penalty
            self.cache[key] = float(value)
        return self.cache[key]

    def score(self, settings: Mapping[str, float], indices: Sequence[int], aggregate: str = "mean") -> float:
        errs = [self.error(settings, i) for i in indices]
        return float(np.median(errs) if aggregate == "median" else np.mean(errs))

    @property
    def n_runs(self) -> int:
        return len(self.cache)


@dataclass
class TuneResult:
    """Best settings found, their score, and every (settings, score) tried."""

    settings: dict[str, float]
    score: float
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)

    @property
    def n_evaluations(self) -> int:
        return len(self.history)


def grid_points(params: Sequence[Param], n_grid: int) -> list[dict[str, float]]:
    axes = [np.linspace(0.0, 1.0, n_grid) for _ in params]
    return [{p.name: p.value(u) for p, u in zip(params, us)} for us in itertools.product(*axes)]


def _settings(params: Sequence[Param], u) -> dict[str, float]:
    return {p.name: p.value(x) for p, x in zip(params, np.atleast_1d(u))}


def search(objective: Callable[[dict[str, float]], float], space, method: str = "grid+nelder-mead",
           n_grid: int = 7, max_evals: int = 30, x0: Mapping[str, float] | None = None) -> TuneResult:
    """Minimise ``objective(settings)`` over ``space`` (see the module docstring)."""
    from scipy.optimize import minimize

    params = parse_space(space)
    if method not in METHODS:
        raise ConfigError(f"unknown tuning method {method!r}; use one of {', '.join(METHODS)}")
    history: list[tuple[dict[str, float], float]] = []

    def f(settings):
        val = float(objective(settings))
        history.append((settings, val))
        return val

    start = np.full(len(params), 0.5)
    step = 0.25
    if x0 is not None:
        start = np.array([_unit(p, x0[p.name]) for p in params])
    if method in ("grid", "grid+nelder-mead"):
        if n_grid < 2:
            raise ConfigError("n_grid must be at least 2")
        for s in grid_points(params, n_grid):
            f(s)
        best = min(history, key=lambda h: h[1])[0]
        start = np.array([_unit(p, best[p.name]) for p in params])
        step = 1.0 / (n_grid - 1)
    if method in ("nelder-mead", "grid+nelder-mead") and max_evals > 0:
        simplex = [start] + [np.clip(start + step * e if start[i] + step <= 1 else start - step * e, 0, 1)
                             for i, e in enumerate(np.eye(len(params)))]
        minimize(lambda u: f(_settings(params, u)), start, method="Nelder-Mead",
                 bounds=[(0.0, 1.0)] * len(params),
                 options={"maxfev": max_evals, "initial_simplex": np.array(simplex), "xatol": 1e-3,
                          "fatol": 1e-4})
    best, score = min(history, key=lambda h: h[1])
    return TuneResult(settings=dict(best), score=score, history=history)


def _unit(p: Param, value: float) -> float:
    if p.log:
        return (math.log(value) - math.log(p.low)) / (math.log(p.high) - math.log(p.low))
    return (value - p.low) / (p.high - p.low)


def tune(estimator, param_space, recordings: Sequence[Recording], metric="pyshoe_m",
         method: str = "grid+nelder-mead", n_grid: int = 7, max_evals: int = 30,
         aggregate: str = "mean", base_settings: Mapping[str, Any] | None = None,
         evaluator: Evaluator | None = None) -> TuneResult:
    """Settings of ``estimator`` within ``param_space`` minimising the ``aggregate``
    (mean or median) of ``metric`` over ``recordings``."""
    ev = evaluator or Evaluator(estimator, recordings, metric, base_settings)
    indices = range(len(ev.recordings))
    return search(lambda s: ev.score(s, indices, aggregate), param_space, method, n_grid, max_evals)


@dataclass
class FoldResult:
    """One recording's row of a cross-validation."""

    recording: str
    default_error: float
    self_settings: dict[str, float]
    self_error: float
    cross_settings: dict[str, float]
    cross_error: float

    @property
    def gap(self) -> float:
        return self.cross_error - self.self_error


@dataclass
class CrossValidation:
    """Leave-one-recording-out results; summary statistics over the folds."""

    estimator: str
    metric: str
    space: list[Param]
    folds: list[FoldResult]
    n_runs: int
    failures: dict[str, str] = field(default_factory=dict)

    def summary(self) -> dict[str, float]:
        def stats(values):
            v = np.asarray(values, dtype=float)
            return float(np.median(v)), float(np.mean(v))

        out = {}
        for name, vals in (("default", [f.default_error for f in self.folds]),
                           ("self", [f.self_error for f in self.folds]),
                           ("cross", [f.cross_error for f in self.folds]),
                           ("gap", [f.gap for f in self.folds])):
            out[f"{name}_median"], out[f"{name}_mean"] = stats(vals)
        return out


def cross_validate(estimator, param_space, recordings: Sequence[Recording], metric="pyshoe_m",
                   method: str = "grid", n_grid: int = 7, max_evals: int = 20, aggregate: str = "mean",
                   base_settings: Mapping[str, Any] | None = None, names: Sequence[str] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> CrossValidation:
    """Leave-one-recording-out cross-validation of :func:`tune` (module docstring).

    With ``method="grid"`` every fold reuses the same cached grid × recordings runs;
    refining methods add up to ``max_evals`` × (R − 1) runs per fold.
    ``progress(done, total)`` is called after each fold.
    """
    ev = Evaluator(estimator, recordings, metric, base_settings)
    n = len(ev.recordings)
    if n < 2:
        raise ConfigError("cross-validation needs at least two recordings")
    names = list(names) if names is not None else [r.name for r in ev.recordings]
    folds = []
    for r in range(n):
        others = [i for i in range(n) if i != r]
        own = search(lambda s: ev.score(s, [r], aggregate), param_space, method, n_grid, max_evals)
        cross = search(lambda s: ev.score(s, others, aggregate), param_space, method, n_grid, max_evals)
        folds.append(FoldResult(recording=names[r], default_error=ev.error({}, r),
                                self_settings=own.settings, self_error=ev.error(own.settings, r),
                                cross_settings=cross.settings, cross_error=ev.error(cross.settings, r)))
        if progress is not None:
            progress(r + 1, n)
    name = estimator if isinstance(estimator, str) else getattr(estimator, "name", type(estimator).__name__)
    failures = {f"{names[idx]} {dict(settings)}": msg for (settings, idx), msg in ev.failures.items()}
    return CrossValidation(estimator=name, metric=ev.metric_name, space=parse_space(param_space),
                           folds=folds, n_runs=ev.n_runs, failures=failures)


__all__ = ["CrossValidation", "Evaluator", "FoldResult", "METHODS", "Param", "TuneResult", "cross_validate",
           "grid_points", "parse_space", "search", "tune"]
