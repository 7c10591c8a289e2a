"""How many steps the graph counts on llio-own, against the truth and the EKF, and
what reporting only the stances that kept a ZUPT does to the footprint RMSE;
writes docs/results/graph-steps.md.

Run: /work/bin/heavy python benchmarks/graph_steps_check.py [--out docs/results/graph-steps.md] [--walks 31,32]

Per llio-own walk, the graph and the EKF at their defaults. Steps: the stances each
reports (:func:`footnav.detectors.stance_pipeline.supported_stances`: a flagged
stance whose every ZUPT was rejected is no step), the graph's stance pipeline flags (what the
graph reported before that rule), against ``numberOfStrides`` + 1 (the walk's
stances, the first rest included) from the walk's .mat. Footprint RMSE (yaw +
translation alignment, as ``footnav bench``) of the graph with its reported
stances and, on the same positions, with every flagged stance (the old rule:
a footprint inside a stance is matched to the stance's mean position);
``changed``: footprints that fall in a stance the graph no longer reports. All on
the data the defaults were chosen on (in-sample).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
from pathlib import Path

import numpy as np
import scipy.io as sio

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir, llio_walks
from footnav.data.model import intervals
from footnav.estimators import make_estimator
from footnav.eval.metrics import footprint_rmse

from _stamp import commit, write


def _inside(flags: np.ndarray, idx: np.ndarray) -> np.ndarray:
    return np.asarray(flags, bool)[np.asarray(idx, dtype=np.int64)]


def walk_row(path: Path) -> dict:
    rec = load_recording(path)
    graph, ekf = make_estimator("graph", progress=False), make_estimator("ekf")
    g, f = graph.estimate(rec), ekf.estimate(rec)
    flags = graph.stance_pipeline_.stance_
    old = dataclasses.replace(g, stance=flags)
    mat = sio.loadmat(path.with_suffix(".mat"))
    row = {
        "walk": path.stem, "true_steps": int(np.ravel(mat["numberOfStrides"])[0]) + 1,
        "ekf": len(f.stance_intervals()), "flags": len(intervals(flags)), "graph": len(g.stance_intervals()),
        "unreported": graph.stances_rejected_, "rejected_kf": len(graph.rejected_zupts_),
        "rmse_new": footprint_rmse(g, rec.truth), "rmse_old": footprint_rmse(old, rec.truth), "changed": 0,
    }
    if rec.truth is not None and rec.truth.footprints is not None:
        idx = rec.truth.footprint_indices
        row["changed"] = int(np.sum(_inside(flags, idx) & ~_inside(g.stance, idx)))
        row["n_fp"] = len(idx)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/graph-steps.md")
    ap.add_argument("--walks", default=None, help="llio-own walk numbers (default: every walk)")
    args = ap.parse_args()
    root = dataset_dir("llio-own")
    if root is None:
        raise SystemExit("needs llio-own under FOOTNAV_DATASETS")
    paths = llio_walks()
    if args.walks:
        want = {int(x) for x in args.walks.split(",") if x}
        paths = [p for p in paths if int(p.stem.split("_")[1]) in want]
    rows = [walk_row(p) for p in paths]
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    fmt = lambda x: "–" if x is None else f"{x:.4f}"  # noqa: E731
    lines = [
        "# The graph's steps on llio-own, and the footprint RMSE", "",
        f"Written by `benchmarks/graph_steps_check.py` at commit {commit()}, {when}. Data: llio-own "
        f"({len(rows)} walks: {root}). Defaults of both estimators (chosen on this dataset among others: "
        "**in-sample**).", "",
        "`true`: `numberOfStrides` + 1 from the walk's .mat. `EKF`, `graph`: the stances each reports (a flagged "
        "stance whose every ZUPT was rejected is no step: `footnav.detectors.stance_pipeline.supported_stances`). "
        "`flags`: the graph's stance pipeline flags (what it reported before). `not reported`: flagged stances "
        "whose every ZUPT the rejection dropped (`rejected keyframes`: ZUPT keyframes it dropped; a stance too "
        "short for a keyframe has no ZUPT, none rejected, and stays reported). Footprint RMSE on the same "
        "positions with the reported stances and with every flagged stance; `changed`: footprints inside a stance "
        "no longer reported (matched to the sample's own position instead of the stance's mean).", "",
        "| walk | true | EKF | graph | graph flags | not reported | rejected keyframes | footprint RMSE (m) "
        "| with every flag (m) | changed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ch = f"{r['changed']} of {r['n_fp']}" if "n_fp" in r else "–"
        lines.append(f"| {r['walk']} | {r['true_steps']} | {r['ekf']} | {r['graph']} | {r['flags']} | "
                     f"{r['unreported']} | {r['rejected_kf']} | {fmt(r['rmse_new'])} | {fmt(r['rmse_old'])} | {ch} |")
    new = [r["rmse_new"] for r in rows if r["rmse_new"] is not None]
    old = [r["rmse_old"] for r in rows if r["rmse_old"] is not None]
    err = lambda k: np.array([r[k] - r["true_steps"] for r in rows])  # noqa: E731
    lines += [
        f"| **median** | | | | | | | {np.median(new):.4f} | {np.median(old):.4f} | |", "",
        f"Steps minus true, median (largest |·|): EKF {np.median(err('ekf')):+.0f} ({np.abs(err('ekf')).max()}), "
        f"graph {np.median(err('graph')):+.0f} ({np.abs(err('graph')).max()}), graph flags "
        f"{np.median(err('flags')):+.0f} ({np.abs(err('flags')).max()}).", "",
    ]
    write(Path(args.out), "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
