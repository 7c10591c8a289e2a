"""Ablation of the stance pipeline's robustness steps: where each gain comes from.

:func:`plan_ablation` takes estimator run specs and, for each, finds which of the
robustness steps (:data:`STEPS`, those of
:mod:`footnav.detectors.stance_pipeline` and their filter equivalents) it has, by
looking its parameters up (``get_params(deep=True)``): the graph's steps sit in its
nested ``stance`` pipeline (``stance__gap_fill`` ...), the EKF's rejection is its
ZUPT innovation gate (``zupt_gate``), its trust-limit step is the process-noise
inflation over ``gyro_trust_limit`` and its counterpart of the graph's no-motion
factor (``still_gyro``) is the zero-angular-rate update (``zaru``, off by default:
it needs the gyro bias states, which lose on short walks, docs/results/ekf-bias-states.md). Each step an estimator has and runs by default
gives one variant: the default spec with that one setting switched off, named
``graph[-rejection]``. A step the estimator has but leaves off by default is
reported ``"off by default"``; a step it lacks is reported ``"n/a"`` (never
skipped silently).

:func:`ablation_table` then scores the variants against the default, per group
(dataset or kind of truth) and metric: the median of each variant and its change
against the default written one way, "A is X % lower than B"
(:func:`footnav.eval.statistics.lower_first` / :func:`gain_text`, X the median over
recordings of (B - A)/B). :func:`ablation_markdown` renders it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from footnav.eval.statistics import gain_text, lower_first
from footnav.pipeline import RunSpec

_MISSING = object()


@dataclass(frozen=True)
class Step:
    """One robustness step: ``name`` (used in variant names), ``what`` (one line
    for the table) and ``switches``, the ``set_params`` keys that carry it, each
    with the value that switches it off, in order of preference (the first key an
    estimator has is the one ablated)."""

    name: str
    what: str
    switches: tuple[tuple[str, Any], ...]


#: the steps, in pipeline order; the EKF keys are its filter equivalents
#: (issue 15: rejection → ZUPT chi-square gate, trust limit → process-noise inflation)
STEPS: tuple[Step, ...] = (
    Step("desaturation", "restore gyro peaks clipped at the sensor's range",
         (("stance__desaturation", None), ("desaturation", None))),
    Step("gap-fill", "look again inside swings much longer than usual (missed stances)",
         (("stance__gap_fill", 0.0), ("gap_fill", 0.0))),
    Step("merging", "short swings between two stances become stance",
         (("stance__merge_swing", 0.0), ("merge_swing", 0.0))),
    Step("trust-limit", "loosen rotation / inflate gyro noise beyond the gyro's trust limit",
         (("stance__trust_limit", None), ("gyro_trust_limit", None))),
    Step("rejection", "drop ZUPTs the estimate contradicts (graph: solved speed; filter: innovation gate)",
         (("stance__rejection", None), ("zupt_gate", 0.0))),
    Step("no-motion", "hold the attitude over still stance samples (graph: no-motion factor; filter: ZARU)",
         (("zaru", False), ("still_gyro", 0.0))),
)

#: errors an ablation table reports (those a group has values of)
ABLATION_METRICS = ("ate_m", "pyshoe_m", "footprint_rmse_m")
#: the errors reported per kind of truth (:func:`footnav.eval.metrics.evaluate`'s
#: ``truth_kind``): trajectory and footprint errors are never mixed
TRUTH_METRICS = {"trajectory": ("ate_m", "pyshoe_m"), "footprints": ("footprint_rmse_m",)}

ON, OFF_BY_DEFAULT, NA = "on", "off by default", "n/a"


def _is_off(value: Any, off: Any) -> bool:
    if value is None or off is None:
        return value is off
    if isinstance(value, (int, float)) and not isinstance(value, bool) and isinstance(off, (int, float)):
        return float(value) == float(off)
    return value == off


@dataclass
class Variant:
    """One run of an ablation: ``name`` (``graph`` or ``graph[-rejection]``),
    ``base`` (the estimator's name), ``step`` (None for the default), ``setting``
    the ``set_params`` key switched off, ``spec`` what to run."""

    name: str
    base: str
    step: str | None
    setting: str | None
    spec: RunSpec


@dataclass
class AblationPlan:
    """``variants`` (defaults first, then one per step that is on), ``steps``:
    estimator → step → ``"on"`` (with the setting, ``"on (zupt_gate)"``),
    ``"off by default"`` or ``"n/a"``."""

    variants: list[Variant] = field(default_factory=list)
    steps: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def ablated(self) -> list[Variant]:
        """The variants with a step switched off (not the defaults)."""
        return [v for v in self.variants if v.step is not None]

    def variant(self, name: str) -> Variant | None:
        return next((v for v in self.variants if v.name == name), None)

    def to_dict(self) -> dict[str, Any]:
        return {"steps": self.steps,
                "variants": [{"name": v.name, "estimator": v.base, "step": v.step, "setting": v.setting}
                             for v in self.variants]}


def flat_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``get_params(deep=True)`` with nested algorithms' parameters also under
    ``set_params`` keys (``stance__gap_fill``); the nested entries stay too."""
    out = {}
    for key, value in params.items():
        out[prefix + key] = value
        if isinstance(value, Mapping):
            out.update(flat_params(value, f"{prefix}{key}__"))
    return out


def step_switches(params: Mapping[str, Any]) -> dict[str, tuple[str, Any, str]]:
    """step name → (setting, off value, status) for the steps found in ``params``
    (an estimator's ``get_params(deep=True)``); steps it lacks are left out."""
    params = flat_params(params)
    out = {}
    for step in STEPS:
        for key, off in step.switches:
            value = params.get(key, _MISSING)
            if value is _MISSING:
                continue
            out[step.name] = (key, off, OFF_BY_DEFAULT if _is_off(value, off) else ON)
            break
    return out


def plan_ablation(specs: Sequence[RunSpec]) -> AblationPlan:
    """The ablation of each spec (module docstring): its default and the default
    with each step it runs switched off, one at a time. The variant specs carry the
    setting in ``settings`` and a ``label`` naming them; everything else (preset,
    detector, fusion, the user's own settings) is the default's."""
    from footnav.errors import EstimatorUnavailable

    plan = AblationPlan()
    for spec in specs:
        try:
            params = spec.build().get_params(deep=True)
        except EstimatorUnavailable:  # the comparison notes it already
            continue
        found = step_switches(params)
        status = {}
        plan.variants.append(Variant(spec.name, spec.name, None, None, spec))
        for step in STEPS:
            if step.name not in found:
                status[step.name] = NA
                continue
            key, off, state = found[step.name]
            status[step.name] = f"{ON} ({key})" if state == ON else OFF_BY_DEFAULT
            if state != ON:
                continue
            name = f"{spec.name}[-{step.name}]"
            vspec = dataclasses.replace(spec, settings={**spec.settings, key: off}, label=name)
            plan.variants.append(Variant(name, spec.name, step.name, key, vspec))
        plan.steps[spec.name] = status
    return plan


def ablation_table(entries: Iterable[tuple[str, str, str, Mapping[str, Any]]], plan: AblationPlan,
                   metrics: Sequence[str] = ABLATION_METRICS) -> list[dict[str, Any]]:
    """Rows of the ablation table from ``entries`` = (group, recording, variant
    name, metrics dict) of every ok run. Per group, metric (that the group's
    defaults have) and estimator: the default's row, then one per ablated variant
    with ``median``, ``n`` and ``change`` against the default ("A is X % lower
    than B (A lower on w, B on l of n recordings)", over the recordings where both
    have the metric, X the median of the per-recording gains, so it is 0 when
    the step changes fewer than half of them, and then the one lower on more
    recordings is named first; None without a pair) and ``ratio``, the median
    over the default's median."""
    values: dict[tuple[str, str], dict[str, dict[str, float]]] = {}
    for group, rec, name, mets in entries:
        for m in metrics:
            v = mets.get(m)
            if v is not None and np.isfinite(v):
                values.setdefault((group, m), {}).setdefault(name, {})[rec] = float(v)
    rows = []
    for (group, metric) in sorted(values, key=lambda k: (k[0], list(metrics).index(k[1]))):
        by = values[(group, metric)]
        for base in plan.steps:
            default = by.get(base)
            if not default:
                continue
            for v in [plan.variant(base)] + [x for x in plan.ablated if x.base == base]:
                got = by.get(v.name, {})
                row = {"group": group, "metric": metric, "estimator": base, "variant": v.name, "step": v.step,
                       "setting": v.setting, "n": len(got),
                       "median": float(np.median(list(got.values()))) if got else None, "change": None, "gain": None}
                if v.step is not None and got:
                    recs = [r for r in default if r in got]
                    va, vb = [got[r] for r in recs], [default[r] for r in recs]
                    p = lower_first(v.name, va, base, vb)
                    if p is not None and p["median_gain_pct"] == 0 and p["losses"] > p["wins"]:
                        p = lower_first(base, vb, v.name, va)  # a tie on the median: the one lower more often first
                    if p is not None:
                        row["gain"] = {k: p[k] for k in ("a", "b", "wins", "losses", "n", "median_gain_pct",
                                                         "sign_test_p")}
                        row["change"] = (f"no change on any of {p['n']} recordings"
                                         if p["wins"] == p["losses"] == 0 else
                                         f"{gain_text(p)} ({p['a']} lower on {p['wins']}, "
                                         f"{p['b']} on {p['losses']} of {p['n']} recordings)")
                dmed = float(np.median(list(default.values())))
                row["ratio"] = row["median"] / dmed if row["median"] is not None and dmed > 0 else None
                rows.append(row)
    return rows


def ablation_markdown(rows: Sequence[Mapping[str, Any]], plan: AblationPlan) -> str:
    """The ablation table (one line per group, metric and variant), then each
    estimator's steps (on / off by default / n/a)."""
    lines = ["| data | metric | variant | median (m) | × default's median | n | against the default |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        med = "–" if r["median"] is None else f"{r['median']:.4f}"
        ratio = "–" if r.get("ratio") is None else f"{r['ratio']:.2f}"
        lines.append(f"| {r['group']} | {r['metric']} | {r['variant']} | {med} | {ratio} | {r['n']} | "
                     f"{'default' if r['step'] is None else (r['change'] or '–')} |")
    lines += ["", "Steps per estimator (variants switch one step off; \"n/a\": the estimator has no counterpart):",
              "", "| estimator | " + " | ".join(s.name for s in STEPS) + " |", "|---" * (len(STEPS) + 1) + "|"]
    for est, status in plan.steps.items():
        lines.append(f"| {est} | " + " | ".join(status[s.name] for s in STEPS) + " |")
    return "\n".join(lines) + "\n"


def _scored(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The errors of :data:`TRUTH_METRICS` for the run's kind of truth."""
    return {m: metrics.get(m) for m in TRUTH_METRICS.get(metrics.get("truth_kind"), ())}


def ablate_comparison(comp, plan: AblationPlan, progress=None, **options) -> dict[str, Any]:
    """Run ``plan``'s ablated variants on the recordings of ``comp`` (a
    :class:`~footnav.eval.compare.Comparison` that holds the defaults' runs, so
    those are not run twice; no warm-up, runtimes are not part of an ablation) and
    return the JSON-friendly ablation: ``plan``, ``rows`` (:func:`ablation_table`,
    grouped by kind of truth), ``markdown`` and ``notes`` (failed variant runs).
    ``options`` go to :func:`~footnav.eval.compare.compare` as for the defaults
    (e.g. ``anchor_every``)."""
    from footnav.eval.compare import compare

    runs = list(comp.runs)
    if plan.ablated:
        runs += compare(list(comp.recordings.values()), [v.spec for v in plan.ablated], progress=progress,
                        warmup=False, **options).runs
    names = {v.name for v in plan.variants}
    entries = [(r.metrics.get("truth_kind"), r.recording, r.estimator, _scored(r.metrics))
               for r in runs if r.status == "ok" and r.estimator in names and r.metrics.get("truth_kind")]
    notes = [r.note for r in runs if r.status != "ok" and r.estimator in names and r.note]
    rows = ablation_table(entries, plan)
    return {**plan.to_dict(), "rows": rows, "markdown": ablation_markdown(rows, plan), "notes": notes}


def bench_ablation_markdown(records: Sequence[Mapping[str, Any]], plan: AblationPlan) -> str:
    """The ablation table of bench task records (grouped by dataset)."""
    names = {v.name for v in plan.variants}
    entries = [(r["dataset"], r["recording"], r["estimator"], _scored(r.get("metrics") or {}))
               for r in records if r.get("status") == "ok" and r["estimator"] in names]
    return ablation_markdown(ablation_table(entries, plan), plan)


__all__ = ["TRUTH_METRICS", "ablate_comparison", "bench_ablation_markdown", "ABLATION_METRICS", "AblationPlan", "NA", "OFF_BY_DEFAULT", "ON", "STEPS", "Step", "Variant",
           "ablation_markdown", "ablation_table", "flat_params", "plan_ablation", "step_switches"]
