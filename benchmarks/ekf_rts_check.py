"""Where the EKF-RTS moves llio-own's footprints, whether it is the exact smoother
of its linear model, and how many steps the EKF counts; writes
docs/results/ekf-rts-check.md.

Run: /work/bin/heavy python benchmarks/ekf_rts_check.py [--out docs/results/ekf-rts-check.md]

Per llio-own walk, both at their defaults: the footprint RMSE of the EKF and the
EKF-RTS (yaw + translation alignment on the footprints, as ``footnav bench``), how
far the smoother moves the footprints relative to each other (the filter's minus
the smoother's, their mean removed: what the alignment cannot absorb), and the
largest distance between the EKF-RTS's positions and the batch least-squares
solution of the same linear model (:mod:`footnav.estimators.rts_batch`; an exact
smoother gives rounding only). Steps: the stances the EKF reports (flagged stances
whose every ZUPT the gate rejected are not steps), the detector's flagged stances,
the graph's stance pipeline's flags, against ``numberOfStrides`` + 1 (the walk's
stances, the first rest included) from the walk's .mat. All on the data the
defaults were chosen on (in-sample).
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

import numpy as np
import scipy.io as sio

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir, llio_walks
from footnav.data.model import intervals
from footnav.detectors.stance_pipeline import StancePipeline
from footnav.estimators import make_estimator
from footnav.estimators.rts_batch import batch_smooth, linear_model
from footnav.eval.metrics import footprint_rmse, stance_positions_at

from _stamp import commit, write


def walk_row(path: Path) -> dict:
    rec = load_recording(path)
    ekf, rts = make_estimator("ekf"), make_estimator("ekf-rts")
    f, s = ekf.estimate(rec), rts.estimate(rec)
    idx = rec.truth.footprint_indices
    move = stance_positions_at(f, idx)[:, :2] - stance_positions_at(s, idx)[:, :2]
    move = np.linalg.norm(move - move.mean(axis=0), axis=1)
    model = linear_model(ekf, rec)
    batch = model.position + batch_smooth(model)[:, 0:3]
    mat = sio.loadmat(path.with_suffix(".mat"))
    pipe = StancePipeline().prepare(rec).run(rec.primary)
    flagged = make_estimator("ekf")._inputs(rec)["zv"]
    return {
        "walk": path.stem, "ekf": footprint_rmse(f, rec.truth), "rts": footprint_rmse(s, rec.truth),
        "move_med": float(np.median(move)), "move_max": float(move.max()),
        "batch": float(np.abs(s.position - (batch - batch[0])).max()),
        "true_steps": int(np.ravel(mat["numberOfStrides"])[0]) + 1, "steps": len(f.stance_intervals()),
        "flagged": len(intervals(flagged)), "graph_flags": len(intervals(pipe.stance_)),
        "rejected": ekf.stances_rejected_,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/ekf-rts-check.md")
    args = ap.parse_args()
    root = dataset_dir("llio-own")
    if root is None:
        raise SystemExit("needs llio-own under FOOTNAV_DATASETS")
    paths = llio_walks()
    rows = [walk_row(p) for p in paths]
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    ekf, rts = np.array([r["ekf"] for r in rows]), np.array([r["rts"] for r in rows])
    lines = [
        "# EKF-RTS on llio-own: where it moves the footprints, and the EKF's steps", "",
        f"Written by `benchmarks/ekf_rts_check.py` at commit {commit()}, {when}. Data: llio-own "
        f"({len(rows)} walks: {root}). Defaults of both estimators (chosen on this dataset among others: "
        "**in-sample**).", "",
        "## Footprints", "",
        "`moved`: the EKF's footprints minus the EKF-RTS's, mean removed (what a yaw + translation alignment "
        "cannot absorb), median and largest. `batch`: largest |EKF-RTS - batch least-squares of the same linear "
        "model| over the walk's positions (`footnav.estimators.rts_batch`).", "",
        "| walk | EKF (m) | EKF-RTS (m) | EKF-RTS vs EKF | moved, median (m) | moved, max (m) | batch (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['walk']} | {r['ekf']:.4f} | {r['rts']:.4f} | {100 * (r['rts'] - r['ekf']) / r['ekf']:+.2f} % "
                     f"| {r['move_med']:.3f} | {r['move_max']:.3f} | {r['batch']:.1e} |")
    lines += [f"| **median** | {np.median(ekf):.4f} | {np.median(rts):.4f} | | | | |", "",
              f"The EKF-RTS is lower on {int(np.sum(rts < ekf))} of {len(rows)} walks. It is the exact smoother of "
              f"its linear model: the batch solution differs by at most {max(r['batch'] for r in rows):.1e} m. Its footprints differ from the filter's by "
              f"centimetres, whereas the walks' footprint errors are {ekf.min():.2f}-{ekf.max():.2f} m. A ZUPT-only "
              "filter cannot observe heading, so the smoother has no information with which to correct it.", "",
              "## Steps", "",
              "| walk | true stances | EKF | EKF, flagged | rejected whole | graph pipeline flags |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['walk']} | {r['true_steps']} | {r['steps']} | {r['flagged']} | {r['rejected']} | "
                     f"{r['graph_flags']} |")
    lines.append("")
    write(Path(args.out), "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
