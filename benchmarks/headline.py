"""The README's headline tables: every estimator at its defaults on pyshoe-vicon and llio-own.

Run: python benchmarks/headline.py [--work DIR] [--workers N] [--out docs/results/headline.md]

The same code as ``footnav bench DIR --estimators pns,ekf,ekf-rts,graph``
(:func:`footnav.eval.batch.plan_tasks` and :func:`~footnav.eval.batch.run_bench`,
one bench folder per dataset under ``--work``, reused to resume: a finished task
whose recording, settings and footnav version are unchanged is not run again).
Then, per dataset and metric, the median of each estimator over the recordings,
and recording-by-recording pairs worded "A is X % lower than B" (X the median over
recordings of (B - A)/B, 95 % bootstrap interval, sign test;
:func:`footnav.eval.statistics.lower_first`): the graph against every other
estimator, and the best smoother against the best filter (best = lowest median).
Metrics: pyshoe-vicon horizontal ATE against VICON (``ate_m``) and the
pyshoe-style error (``pyshoe_m``); llio-own footprint RMSE against ``GCP_meters``
(``footprint_rmse_m``). Trajectory and footprint errors are never pooled. The
defaults were chosen on these datasets among others (docs/results/ekf-defaults.md,
docs/results/graph-defaults.md), so these figures are in-sample.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import tempfile
from pathlib import Path

import numpy as np

from footnav.data.datasets import dataset_dir
from footnav.eval.batch import find_recordings, plan_tasks, run_bench
from footnav.eval.statistics import gain_text, lower_first
from footnav.pipeline import RunSpec

from _stamp import commit, write

ESTIMATORS = ("pns", "ekf", "ekf-rts", "graph")
#: the EKF-RTS under the graph's stance pipeline (``stance=true``: the pipeline's
#: detection, gap fill and merging give the stance flags, its trust limit the
#: process-noise inflation; the filter's own ZUPT gate stays), so that issue 15's
#: "both estimators under the same stance pipeline" is measured too; not a default,
#: so it is left out of "best smoother"
SAME_STANCE = "ekf-rts[stance]"
COLUMNS = ESTIMATORS + (SAME_STANCE,)
METRICS = {"pyshoe-vicon": ("ate_m", "pyshoe_m"), "llio-own": ("footprint_rmse_m",)}
LABEL = {"ate_m": "horizontal ATE (yaw + translation)", "pyshoe_m": "pyshoe-style error",
         "footprint_rmse_m": "footprint RMSE"}
#: issue 15's targets: (dataset, metric, what, bound)
TARGETS = (
    ("llio-own", "footprint_rmse_m", "EKF median <= 1.0 m", lambda m: m["ekf"] <= 1.0),
    ("llio-own", "footprint_rmse_m", "EKF-RTS median <= EKF median", lambda m: m["ekf-rts"] <= m["ekf"]),
    ("pyshoe-vicon", "pyshoe_m", "EKF median <= 0.055 m", lambda m: m["ekf"] <= 0.055),
    ("llio-own", "footprint_rmse_m", "graph median <= 0.8 x EKF-RTS median",
     lambda m: m["graph"] <= 0.8 * m["ekf-rts"]),
    ("pyshoe-vicon", "ate_m", "graph median <= 0.9 x EKF-RTS median", lambda m: m["graph"] <= 0.9 * m["ekf-rts"]),
    ("llio-own", "footprint_rmse_m", "graph median <= 0.8 x EKF-RTS median, both under the graph's stance pipeline",
     lambda m: m["graph"] <= 0.8 * m[SAME_STANCE]),
    ("pyshoe-vicon", "ate_m", "graph median <= 0.9 x EKF-RTS median, both under the graph's stance pipeline",
     lambda m: m["graph"] <= 0.9 * m[SAME_STANCE]),
)


def values(records, metric) -> dict[str, dict[str, float]]:
    """estimator -> recording -> finite value of ``metric`` (ok tasks only)."""
    out: dict[str, dict[str, float]] = {}
    for r in records:
        v = r.get("metrics", {}).get(metric) if r["status"] == "ok" else None
        if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
            out.setdefault(r["estimator"], {})[r["recording"]] = float(v)
    return out


def pair_row(metric, by, a, b, recs) -> str:
    p = lower_first(a, [by.get(a, {}).get(n) for n in recs], b, [by.get(b, {}).get(n) for n in recs])
    if p is None:
        return f"| {LABEL[metric]} | {a} vs {b}: no common recordings | | | | |"
    ma, mb = np.median(list(by[a].values())), np.median(list(by[b].values()))
    lo, hi = p["gain_interval_pct"]
    return (f"| {LABEL[metric]} | {gain_text(p)} | {p['wins']} of {p['n']} | {lo:.1f} to {hi:.1f} % | "
            f"{p['sign_test_p']:.2g} | {ma / mb:.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=os.path.join(tempfile.gettempdir(), "footnav-headline"),
                    help="bench folders, one per dataset (reused to resume)")
    ap.add_argument("--workers", type=int, default=1, help="local Dask worker processes (default 1)")
    ap.add_argument("--out", default="docs/results/headline.md")
    args = ap.parse_args()
    specs = [RunSpec(e) for e in ESTIMATORS] + [RunSpec("ekf-rts", settings={"stance": True}, label=SAME_STANCE)]
    kind = {e: RunSpec(e).build().kind for e in ESTIMATORS}
    stamp, when = commit(), dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    medians_lines, pair_lines, target_lines, cover, failures = [], [], [], [], []
    med_of: dict[tuple[str, str], dict[str, float]] = {}
    for dataset, metrics in METRICS.items():
        root = dataset_dir(dataset)
        if root is None:
            raise SystemExit(f"{dataset} not found (set FOOTNAV_DATASETS)")
        paths, notes = find_recordings(root)
        tasks, more = plan_tasks(paths, specs)
        report = run_bench(tasks, Path(args.work) / dataset, workers=args.workers, notes=notes + more,
                           progress=False)
        records = report.records
        failures += [f"{dataset} {r['recording']} × {r['estimator']}: {r['error']}"
                     for r in records if r["status"] != "ok"]
        cover.append(f"{dataset} ({len(paths)} recordings: {root})")
        for metric in metrics:
            by = values(records, metric)
            recs = sorted({n for d in by.values() for n in d})
            meds = {e: float(np.median(list(by[e].values()))) for e in COLUMNS if by.get(e)}
            med_of[(dataset, metric)] = meds
            ns = {len(by.get(e, {})) for e in COLUMNS}
            cells = []
            best = min(meds.values())
            for e in COLUMNS:
                c = "–" if e not in meds else f"{meds[e]:.4f}"
                cells.append(f"**{c}**" if e in meds and meds[e] == best else c)
            medians_lines.append(f"| {dataset}, {'/'.join(map(str, sorted(ns)))} recordings | {LABEL[metric]} | "
                                 + " | ".join(cells) + " |")
            others = [e for e in COLUMNS if e != "graph" and e in meds]
            pair_lines += [f"| {dataset} " + pair_row(metric, by, "graph", e, recs) for e in others]
            smoothers = [e for e in meds if kind.get(e) == "smoother"]
            filters = [e for e in meds if kind.get(e) == "filter"]
            if smoothers and filters:
                bs, bf = min(smoothers, key=meds.get), min(filters, key=meds.get)
                pair_lines.append(f"| {dataset} " + pair_row(metric, by, bs, bf, recs).replace(
                    f"| {LABEL[metric]} |", f"| {LABEL[metric]}, best smoother vs best filter |", 1))
    for dataset, metric, what, ok in TARGETS:
        m = med_of.get((dataset, metric), {})
        if not {"ekf", "ekf-rts", "graph", SAME_STANCE} <= set(m):
            target_lines.append(f"| {dataset} | {LABEL[metric]} | {what} | not measured |")
            continue
        figs = ", ".join(f"{e} {m[e]:.4f}" for e in ("ekf", "ekf-rts", "graph", SAME_STANCE))
        target_lines.append(f"| {dataset} | {LABEL[metric]} | {what} | {'met' if ok(m) else '**not met**'} "
                            f"({figs}) |")
    text = "\n".join([
        "# Headline: every estimator at its defaults", "",
        f"Written by `benchmarks/headline.py` at commit {stamp}, {when}. Data: " + "; ".join(cover) + ".",
        "Every estimator at its defaults (one configuration for all recordings, no per-trial tuning), run as "
        "`footnav bench DIR --estimators pns,ekf,ekf-rts,graph`. **In-sample**: the EKF's defaults were chosen "
        "on pyshoe-vicon, llio-own and xio-gait-tracking together (docs/results/ekf-defaults.md gives the "
        "held-out figures), the graph's first on the 40 pyshoe-vicon trials and then checked leave one dataset "
        "out on pyshoe-vicon, llio-own, xio-gait-tracking and gaitmap-example, which kept every value "
        "(docs/results/graph-defaults.md gives the held-out figures). "
        f"`{SAME_STANCE}` is the EKF-RTS with `--set stance=true`: the graph's stance pipeline in place of "
        "its own detector and trust-limit settings (its ZUPT gate stays), the same stance treatment as the "
        "graph's; not a default.", "",
        "## Medians over recordings (m)", "",
        "| data | metric | " + " | ".join(COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
        *medians_lines, "",
        "## Pairs, recording by recording", "",
        "\"A is X % lower than B\": X the median over recordings of (B - A)/B, its 95 % bootstrap interval, "
        "on how many recordings A is lower, the sign test, and the ratio of the two medians (A / B). Smoothers: "
        + ", ".join(e for e in ESTIMATORS if kind[e] == "smoother") + "; filters: "
        + ", ".join(e for e in ESTIMATORS if kind[e] == "filter") + ".", "",
        "| data | metric | A is X % lower than B | A lower on | 95 % interval of X | sign test p | median A / median B |",
        "|---|---|---|---|---|---|---|",
        *pair_lines, "",
        "## Issue 15's targets", "",
        "| data | metric | target | result |", "|---|---|---|---|",
        *target_lines, "",
        *(["## Failures", ""] + [f"- {f}" for f in failures] + [""] if failures else []),
    ])
    write(Path(args.out), text)
    print(text)


if __name__ == "__main__":
    main()
