"""How much of the llio-own footprint error is scale, and where it comes from.

    python benchmarks/llio_scale.py [--out docs/results/llio-scale.md]

For every llio-own walk with measured footprints (``GCP_meters``, y negated): the
footprint RMSE after yaw + translation alignment (the headline metric) and the
scale a similarity fit would add (``s``: the factor that maps the estimated
footprints onto the measured ones, > 1 when the estimate is short), for the EKF
and the graph at their defaults, and for the EKF with the plain SHOE detector at
four thresholds with the fraction of samples it calls stance. A zero-velocity
update forced on a foot that still moves at the edges of a stance removes that
motion from the stride, so a detector that calls more of the gait cycle stance
should give shorter walks.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir, llio_walks
from footnav.detectors import make_detector
from footnav.estimators import make_estimator
from footnav.eval.metrics import footprint_rmse, stance_positions_at

from _stamp import commit, write

THRESHOLDS = (1e7, 3e7, 1e8, 3e8)


def similarity_scale(est: np.ndarray, true: np.ndarray) -> float:
    """Least-squares scale of the 2-D similarity (rotation, translation, scale) that
    maps ``est`` (K, 2+) onto ``true`` (K, 2+)."""
    e = est[:, :2] - est[:, :2].mean(0)
    t = true[:, :2] - true[:, :2].mean(0)
    return float(np.linalg.svd(e.T @ t, compute_uv=False).sum() / (e**2).sum())


def scored(traj, rec) -> tuple[float, float]:
    p = stance_positions_at(traj, rec.truth.footprint_indices)
    return float(footprint_rmse(traj, rec.truth)), similarity_scale(p, rec.truth.footprints)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/llio-scale.md")
    args = ap.parse_args()
    root = dataset_dir("llio-own")
    if root is None:
        raise SystemExit("llio-own not found (set FOOTNAV_DATASETS)")
    paths = llio_walks()
    head = ["| walk | EKF RMSE m | EKF s | graph RMSE m | graph s | "
            + " | ".join(f"SHOE {th:.0e}: RMSE m / s / stance" for th in THRESHOLDS) + " |",
            "|---|---|---|---|---|" + "---|" * len(THRESHOLDS)]
    rows, lines = [], []
    for path in paths:
        rec = load_recording(path)
        ekf = scored(make_estimator("ekf").estimate(rec), rec)
        graph = make_estimator("graph")
        graph.set_params(compute_covariance=False, progress=False)
        gr = scored(graph.estimate(rec), rec)
        cells, sweep = [], []
        for th in THRESHOLDS:
            est = make_estimator("ekf", detector=make_detector("shoe", threshold=th, window=5))
            try:
                tr = est.estimate(rec)
                r, s = scored(tr, rec)
                frac = float(np.mean(tr.stance))
            except Exception as exc:  # a threshold that finds no stance
                print(path.name, th, exc, flush=True)
                r, s, frac = float("nan"), float("nan"), float("nan")
            sweep.append((r, s, frac))
            cells.append(f"{r:.3f} / {s:.3f} / {frac:.2f}")
        rows.append((ekf, gr, sweep))
        lines.append(f"| {path.stem.split('_')[-1]} | {ekf[0]:.3f} | {ekf[1]:.3f} | {gr[0]:.3f} | {gr[1]:.3f} | "
                     + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    ekf_s = np.array([r[0][1] for r in rows])
    gr_s = np.array([r[1][1] for r in rows])
    sweep = np.array([[c for c in r[2]] for r in rows])  # (walks, thresholds, 3)
    med = np.nanmedian(sweep, axis=0)
    lines += ["", f"Median scale: EKF {np.median(ekf_s):.3f} (short on {int(np.sum(ekf_s > 1))} of {len(rows)} walks), "
              f"graph {np.median(gr_s):.3f} (short on {int(np.sum(gr_s > 1))}). Plain SHOE, median over walks "
              "(RMSE / scale / stance fraction): "
              + "; ".join(f"{th:.0e}: {m[0]:.3f} / {m[1]:.3f} / {m[2]:.2f}" for th, m in zip(THRESHOLDS, med)) + "."]
    text = ["# llio-own: how much of the footprint error is scale", "",
            f"Written by `benchmarks/llio_scale.py` at commit {commit()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. "
            f"Data: llio-own ({len(rows)} walks: {root}). `s`: scale of a similarity fit of the estimated footprints "
            "onto the measured ones (> 1: the estimate is short). EKF and graph at their defaults; the SHOE columns are "
            "the EKF with the plain SHOE detector at that threshold (window 5), the stance fraction being the share of "
            "samples it reports as stance. Exploratory, on the data the defaults were chosen on: nothing here chose "
            "a default.", ""] + head + lines + [""]
    write(args.out, "\n".join(text))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
