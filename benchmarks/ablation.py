"""Ablation of the stance pipeline on the shared data: the graph and the EKF-RTS with
and without each robustness step, so a reader sees where each gain comes from.

Run: python benchmarks/ablation.py [--pyshoe-every K] [--llio 31,32,...] [--out docs/results/ablation.md]

The same code as ``footnav compare --ablation``: :func:`footnav.eval.ablation.plan_ablation`
makes the variants (each default, and the default with one step switched off),
:func:`footnav.eval.compare.compare` runs them (in this process, one recording at
a time, no warm-up: runtimes are not reported), :func:`ablation_table` scores them.
Metrics: pyshoe-vicon ATE (``ate_m``, horizontal, against VICON) and the
pyshoe-style error (``pyshoe_m``); llio-own footprint RMSE (``footprint_rmse_m``)
on every walk with measured footprints (``*_strideIndex_*.csv``). Every estimator runs at its defaults
(chosen by the other benchmarks; the figures are in-sample wherever those
defaults were chosen on the same data). The output is rewritten after every
recording, so an interrupted run leaves a table that says how many recordings it
covers. ``--pyshoe-every K`` takes every K-th trial (sorted by name) to save time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.eval.ablation import ablation_markdown, ablation_table, plan_ablation
from footnav.eval.compare import compare
from footnav.pipeline import RunSpec

from _stamp import commit, write

ESTIMATORS = ("graph", "ekf-rts")
METRICS = {"pyshoe-vicon": ("ate_m", "pyshoe_m"), "llio-own": ("footprint_rmse_m",)}


def planned(pyshoe_every: int, llio: tuple[int, ...]) -> tuple[list[tuple[str, Path]], int]:
    """(dataset, path) to run, the two datasets interleaved so a partial run covers both."""
    py, ll = [], []
    root = dataset_dir("pyshoe-vicon")
    if root is not None:
        py = sorted(root.glob("*.mat"))
    total_py = len(py)
    py = py[::pyshoe_every]
    root = dataset_dir("llio-own")
    if root is not None:
        ll = [root / f"SensorConnectData_{n}.csv" for n in llio if (root / f"SensorConnectData_{n}.csv").exists()]
    out = []
    for i in range(max(len(py), len(ll))):
        if i < len(ll):
            out.append(("llio-own", ll[i]))
        if i < len(py):
            out.append(("pyshoe-vicon", py[i]))
    return out, total_py


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pyshoe-every", type=int, default=1, help="every K-th pyshoe-vicon trial (default all)")
    ap.add_argument("--llio", default=None, help="llio-own walk numbers (default: every walk with measured footprints)")
    ap.add_argument("--out", default="docs/results/ablation.md")
    args = ap.parse_args()
    if args.llio is None:
        root = dataset_dir("llio-own")
        walks = sorted(int(p.name.split("_")[1]) for p in root.glob("SensorConnectData_*_strideIndex*.csv")) if root else []
        args.llio = ",".join(map(str, walks))
    todo, total_py = planned(args.pyshoe_every, tuple(int(x) for x in args.llio.split(",") if x))
    if not todo:
        raise SystemExit("neither pyshoe-vicon nor llio-own found (set FOOTNAV_DATASETS)")
    plan = plan_ablation([RunSpec(e) for e in ESTIMATORS])
    specs = [v.spec for v in plan.variants]
    entries, done, failures = [], {"pyshoe-vicon": 0, "llio-own": 0}, []
    planned_n = {d: sum(1 for x, _ in todo if x == d) for d in done}
    stamp = commit()
    t0 = time.time()
    for dataset, path in todo:
        rec = load_recording(path)
        comp = compare([rec], specs, warmup=False)
        for run in comp.runs:
            if run.status == "ok":
                entries.append((dataset, path.stem, run.estimator,
                                {m: run.metrics.get(m) for m in METRICS[dataset]}))
            else:
                failures.append(f"{path.name} × {run.estimator}: {run.status} {run.note}")
        done[dataset] += 1
        print(f"{time.time() - t0:7.0f} s  {dataset} {path.name}", file=sys.stderr, flush=True)
        rows = ablation_table(entries, plan)
        cover = "; ".join(f"{d}: {done[d]} of {planned_n[d]} planned recordings" for d in done if planned_n[d])
        sub = (f" (a subset to save time: every K-th of the {total_py} trials sorted by name, K = {args.pyshoe_every})"
               if args.pyshoe_every > 1 else "")
        text = "\n".join([
            "# Ablation of the stance pipeline", "",
            f"Written by `benchmarks/ablation.py` at commit {stamp}; data: pyshoe-vicon (ATE `ate_m` and "
            f"pyshoe-style `pyshoe_m`){sub}, llio-own walks {args.llio} (footprint RMSE `footprint_rmse_m`).",
            f"Coverage: {cover}.",
            "Every variant is the estimator's default with one step switched off; the change is "
            "\"A is X % lower than B\" with X the median over recordings of (B - A)/B. The defaults were chosen "
            "on these datasets (among others), so these figures are in-sample.", "",
            ablation_markdown(rows, plan),
            *(["Failures:", ""] + [f"- {f}" for f in failures] + [""] if failures else []),
        ])
        write(Path(args.out), text)
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
