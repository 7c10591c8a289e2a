"""Per-trial accuracy on pyshoe-vicon: the graph smoother against the EKF and the
authors' best detector, and the effect of gyro desaturation on every estimator.

Run: python benchmarks/eval_pyshoe_trials.py [--workers 2] [--desaturation] [--stance-selection]

Every estimator runs at its defaults (one configuration for all 40 trials). The
table lists, per trial, the pyshoe-style error (``footnav.eval.metrics.pyshoe_error``:
the authors' evaluation, aligned on the first 0.8 m) and the horizontal ATE (whole-
path yaw + translation), with the authors' own best-detector error (``trial_error``,
their per-trial optimal threshold) beside them, then medians and means. With
``--desaturation`` it also prints, for each estimator, medians and means with
``desaturation=true`` (``footnav.preprocessing.GyroDesaturation``), and for the
graph with ``accel_rotation=midpoint``, with the llio-own footprint RMSE of exps
31-38 for each. With ``--stance-selection`` it prints the graph with
``stance_selection=true`` (held-out stance prediction,
``footnav.estimators.stance_selection``) the same way, with every trial whose
error it changes (about 50 extra smoothings per recording: minutes).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.readers.pyshoe import published_best_error
from footnav.eval.metrics import ate_horizontal, estimate_at_truth, footprint_rmse, pyshoe_error
from footnav.pipeline import RunSpec, run_one

ESTIMATORS = ("pns", "ekf", "ekf-rts", "graph")
LLIO_WALKS = (31, 32, 33, 34, 35, 36, 38)


def _errors(task) -> tuple[float, float]:
    path, name, settings = task
    rec = load_recording(path)
    traj = run_one(RunSpec(name, settings=dict(settings)), rec).trajectory
    if rec.truth.position is None:
        return footprint_rmse(traj, rec.truth), float("nan")
    _, est, true = estimate_at_truth(traj, rec.truth)
    return pyshoe_error(est, true), ate_horizontal(est, true)


def _run(pool, paths, name, settings=None) -> np.ndarray:
    return np.array(list(pool.map(_errors, [(p, name, settings or {}) for p in paths])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--desaturation", action="store_true",
                    help="also compare desaturation on/off (and the graph's accel_rotation=midpoint)")
    ap.add_argument("--stance-selection", action="store_true",
                    help="also run the graph with stance_selection=true and list the trials it changes")
    args = ap.parse_args()
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("pyshoe-vicon dataset not found")
    paths = sorted(root.glob("*.mat"))
    authors = np.array([published_best_error(p) for p in paths])
    with ProcessPoolExecutor(args.workers) as pool:
        graph = _run(pool, paths, "graph")
        ekf = _run(pool, paths, "ekf")
        print("| trial | graph pyshoe-style | EKF pyshoe-style | authors' best | graph ATE | EKF ATE |")
        print("|---|---|---|---|---|---|")
        for p, g, e, a in zip(paths, graph, ekf, authors):
            print(f"| {p.stem} | {g[0]:.3f} | {e[0]:.3f} | {a:.3f} | {g[1]:.3f} | {e[1]:.3f} |")
        for label, f in (("median", np.median), ("mean", np.mean)):
            print(f"| **{label}** | {f(graph[:, 0]):.4f} | {f(ekf[:, 0]):.4f} | {f(authors):.4f} | "
                  f"{f(graph[:, 1]):.4f} | {f(ekf[:, 1]):.4f} |")
        print(f"\ngraph below the authors' best on {int(np.sum(graph[:, 0] < authors))} of {len(paths)} trials; "
              f"graph ATE below the EKF's on {int(np.sum(graph[:, 1] < ekf[:, 1]))}; "
              f"ATE median ratio {np.median(graph[:, 1]) / np.median(ekf[:, 1]):.2f}")
        variants = []
        if args.desaturation:
            # the graph's desaturation is a step of its stance pipeline
            desat = {name: "stance__desaturation" if name == "graph" else "desaturation" for name in ESTIMATORS}
            variants += [(name, {}) for name in ESTIMATORS] + [(name, {desat[name]: True}) for name in ESTIMATORS]
            variants += [("graph", {"accel_rotation": "midpoint"}),
                         ("graph", {"accel_rotation": "midpoint", "stance__desaturation": True})]
        if args.stance_selection:
            variants += [("graph", {"stance_selection": True})]
        if not variants:
            return
        llio = dataset_dir("llio-own")
        walks = [llio / f"SensorConnectData_{w}.csv" for w in LLIO_WALKS] if llio is not None else []
        print("\n| estimator | settings | pyshoe-style median / mean | ATE median / mean | llio-own footprint RMSE, exps "
              + " ".join(map(str, LLIO_WALKS)) + " |")
        print("|---|---|---|---|---|")
        changed = []
        for name, settings in sorted(variants, key=lambda v: ESTIMATORS.index(v[0])):
            r = _run(pool, paths, name, settings)
            fp = _run(pool, walks, name, settings)[:, 0] if walks else []
            label = ", ".join(f"{k}={v}" for k, v in settings.items()) or "defaults"
            print(f"| {name} | {label} | {np.median(r[:, 0]):.4f} / {np.mean(r[:, 0]):.3f} | "
                  f"{np.median(r[:, 1]):.4f} / {np.mean(r[:, 1]):.3f} | {' '.join(f'{x:.2f}' for x in fp)} |")
            if "stance_selection" in settings:
                changed += [f"{p.stem}: pyshoe-style {g[0]:.3f} -> {v[0]:.3f} m, ATE {g[1]:.3f} -> {v[1]:.3f} m"
                            for p, g, v in zip(paths, graph, r) if not np.allclose(g, v, rtol=1e-6, atol=1e-9)]
        if args.stance_selection:
            print(f"\nstance_selection=true changes {len(changed)} of {len(paths)} trials" + "".join(f"\n- {c}" for c in changed))


if __name__ == "__main__":
    main()
