"""What constraints known after the walk do to the graph smoother.

    python benchmarks/bench_constraints.py [--out docs/results/constraints.md] [--skip-laps]

1. llio-own exp 15 (a closed loop on the tile grid) with ``closed_loop``: footprint
   RMSE (yaw + translation aligned, all 7 footprints) against the free walk.
2. llio-own walks 31-44, every 10th measured footprint (``GCP_meters``, y negated)
   as a horizontal anchor (σ 0.05 m): RMSE of the *other* footprints in the map
   frame with no alignment; beside it the EKF-RTS with the same anchors (as
   position updates, also in the map frame), and the free graph and EKF-RTS on
   the same footprints after alignment.
3. The same plus one wrong anchor: the footprint halfway between two middle
   anchors given 5 m off in x (that footprint is left out of every score in the
   table): change of the others' RMSE and whether the outlier test (the graph's)
   or the chi-square gate (the EKF-RTS's) rejected it.
4. A simulated 9-lap ``track`` walk (200 Hz, 3DM-GX5-25, seed 0) with its true lap
   times: end and ATE errors without laps, with laps in one batch (window="off",
   started from the lap windows; and from dead reckoning) and with laps lap by lap
   (the default); beside them the EKF-RTS free and with the lap
   constraints (stochastic cloning), also with bias states.

Item 1 also gives the EKF-RTS the closed loop (a clone of the first stance measured
at the last).

Item 4's one-batch solves of 45 minutes run on the smoother's deep-stack thread
(:mod:`footnav.estimators.graph.deep_stack`), so no ``ulimit -s`` is needed.

Selection note: ``constrained_bias_prior_scale`` = 1.0 was chosen on item 2's walks
(31-44, in-sample there) from {0.3, 1, 3} and the unchanged 0.1; exp 15 (item 1)
was not used to choose it (held out).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from footnav.data import load_recording
from footnav.data.constraints import Anchor, Constraints, Laps, anchors_from_footprints
from footnav.data.datasets import dataset_dir
from footnav.estimators import make_estimator
from footnav.eval.constrained import others_rmse
from footnav.eval.metrics import evaluate, footprint_rmse

from _stamp import commit, write
from long_walks_seeds import cold_batch

WALKS = (31, 32, 33, 34, 35, 36, 38, 42, 43, 44)


def graph(**kw):
    est = make_estimator("graph")
    est.set_params(compute_covariance=False, progress=False, **kw)
    return est


def llio(n):
    d = dataset_dir("llio-own")
    if d is None:
        raise SystemExit("llio-own not found (set FOOTNAV_DATASETS)")
    return load_recording(d / f"SensorConnectData_{n}.csv")


def closed_loop_section() -> list[str]:
    rec = llio(15)
    free = footprint_rmse(graph().estimate(rec), rec.truth)
    est = graph()
    closed = footprint_rmse(est.estimate(rec, constraints=Constraints(closed_loop=True)), rec.truth)
    ekf = footprint_rmse(make_estimator("ekf-rts").estimate(rec), rec.truth)
    est = make_estimator("ekf-rts")
    ekf_closed = footprint_rmse(est.estimate(rec, constraints=Constraints(closed_loop=True)), rec.truth)
    ekf_rej = "rejected" if est.rejected_constraints_ else "applied"
    return ["## llio-own exp 15, closed loop", "",
            "| estimator | constraints | footprint RMSE m (aligned, 7 footprints) |", "|---|---|---|",
            f"| graph | none | {free:.3f} |", f"| graph | closed_loop | {closed:.3f} |",
            f"| ekf-rts | none | {ekf:.3f} |",
            f"| ekf-rts | closed_loop (first stance cloned, {ekf_rej} at the last) | {ekf_closed:.3f} |", ""]


def anchors_section() -> list[str]:
    lines = ["## llio-own walks, every 10th footprint as an anchor", "",
             "RMSE (m) of the footprints that were not anchors. *map*: as output, no alignment; "
             "*aligned*: after yaw + translation alignment on those footprints.", "",
             "| walk | footprints | anchors | graph anchored (map) | ekf-rts anchored (map) | graph free (aligned) | "
             "ekf-rts free (aligned) | graph, one anchor 5 m off (map) | change | wrong one rejected | "
             "ekf-rts, 5 m off (map) | change | rejected (ekf-rts) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    res = []
    for w in WALKS:
        rec = llio(w)
        anchors, used = anchors_from_footprints(rec, 10)
        k_bad = 10 * (len(anchors) // 2) - 5  # halfway between two anchors
        used = used.copy()
        used[k_bad] = True  # scored nowhere
        anch = others_rmse(graph().estimate(rec, constraints=Constraints(anchors=anchors)), rec, used, True)
        free = others_rmse(graph().estimate(rec), rec, used, False)
        ekf = others_rmse(make_estimator("ekf-rts").estimate(rec), rec, used, False)
        ekf_anch = others_rmse(make_estimator("ekf-rts").estimate(rec, constraints=Constraints(anchors=anchors)),
                               rec, used, True)
        fp, t = rec.truth.footprints, rec.primary.t[rec.truth.footprint_indices]
        bad = tuple(sorted(anchors + (Anchor(float(t[k_bad]), fp[k_bad, 0] + 5.0, fp[k_bad, 1], source="wrong"),),
                           key=lambda a: a.t))
        est = graph()
        wrong = others_rmse(est.estimate(rec, constraints=Constraints(anchors=bad)), rec, used, True)
        rejected = any(r[0] == "wrong" for r in est.rejected_constraints_)
        est = make_estimator("ekf-rts")
        ekf_wrong = others_rmse(est.estimate(rec, constraints=Constraints(anchors=bad)), rec, used, True)
        ekf_rej = [r[0] for r in est.rejected_constraints_]
        ekf_rej_txt = ("yes" if "wrong" in ekf_rej else "no") + (
            f" (+{len(ekf_rej) - ('wrong' in ekf_rej)} right ones)" if len(ekf_rej) > ("wrong" in ekf_rej) else "")
        res.append((anch, ekf_anch, free, ekf, wrong, ekf_wrong))
        lines.append(f"| {w} | {len(used)} | {len(anchors)} | {anch:.3f} | {ekf_anch:.3f} | {free:.3f} | {ekf:.3f} | "
                     f"{wrong:.3f} | {wrong - anch:+.3f} | {'yes' if rejected else 'no'} | {ekf_wrong:.3f} | "
                     f"{ekf_wrong - ekf_anch:+.3f} | {ekf_rej_txt} |")
        print(lines[-1], flush=True)
    r = np.array(res)
    med = np.median(r, axis=0)
    lines.append(f"| **median** | | | **{med[0]:.3f}** | **{med[1]:.3f}** | {med[2]:.3f} | {med[3]:.3f} | {med[4]:.3f} | "
                 f"{np.median(r[:, 4] - r[:, 0]):+.3f} | | {med[5]:.3f} | {np.median(r[:, 5] - r[:, 1]):+.3f} | |")
    lines += ["", f"Graph: anchored median / free aligned median: {med[0] / med[2]:.2f}. EKF-RTS: anchored median / "
                  f"free aligned median: {med[1] / med[3]:.2f}. Walks where the 5 m anchor changed the others' RMSE by "
                  f"0.1 m or more: graph {int(np.sum(np.abs(r[:, 4] - r[:, 0]) >= 0.1))}, EKF-RTS "
                  f"{int(np.sum(np.abs(r[:, 5] - r[:, 1]) >= 0.1))} of {len(r)}.", "",
              "EKF-RTS with anchors (`footnav.estimators.ekf_anchors`): map frame by the graph's 2-D Procrustes fit, "
              "each anchor a position update at its stance sample, chi-square gate 25 with a drift slack, "
              "anchor_drift 0.05 m/√m. Those settings were set by hand while looking at these walks (in-sample; "
              "walk 42's lock-out led to the rule that the anchor after a rejected one is applied ungated).", ""]
    return lines


def laps_section() -> list[str]:
    from footnav.data.simulate import simulate

    rec = simulate("track", laps=9, rate_hz=200.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=0)
    laps = Constraints(laps=Laps(tuple(rec.truth.lap_times)))
    rows = []
    biases = {"estimate_biases": True, "sensor_model": "3dm-gx5-25"}
    # bias states with the graph's turn-on prior and a ZARU on still samples weighted as its no-motion factor
    graph_like = {"estimate_biases": True, "bias_prior_scale": 0.1, "zaru": True, "zaru_samples": "still"}
    for label, make, cons in (
            ("graph, free, windowed (auto)", lambda: graph(), None),
            ("graph, laps, one batch (window=off: from the lap windows)", lambda: graph(window="off"), laps),
            ("graph, laps, one batch from dead reckoning", "cold", laps),
            ("graph, laps, lap by lap (default)", lambda: graph(), laps),
            ("ekf-rts, free", lambda: make_estimator("ekf-rts"), None),
            ("ekf-rts, laps (one clone of the first stance)", lambda: make_estimator("ekf-rts"), laps),
            ("ekf-rts with bias states, free", lambda: make_estimator("ekf-rts", **biases), None),
            ("ekf-rts with bias states, laps", lambda: make_estimator("ekf-rts", **biases), laps),
            ("ekf-rts with the graph's bias treatment, free", lambda: make_estimator("ekf-rts", **graph_like), None),
            ("ekf-rts with the graph's bias treatment, laps", lambda: make_estimator("ekf-rts", **graph_like), laps)):
        if make == "cold":
            tr, est, dt = cold_batch(rec, cons)
        else:
            est = make()
            t0 = time.perf_counter()
            tr = est.estimate(rec, constraints=cons)
            dt = time.perf_counter() - t0
        m = evaluate(tr, rec)
        p = tr.position
        its = getattr(est, "iterations_", None)
        rows.append((label, float(np.linalg.norm(p[-1, :2] - p[0, :2])), m["ate_m"], dt, "" if its is None else its))
        print(rows[-1], flush=True)
    lines = [f"## Simulated 9-lap track ({rec.primary.duration_s / 60:.0f} min) with its true lap times", "",
             "| run | end error m | ATE m (aligned, truth positions) | s | LM iterations |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {b:.2f} | {c:.2f} | {d:.1f} | {e} |" for a, b, c, d, e in rows]
    whole, cold, windowed = rows[1][2], rows[2][2], rows[3][2]
    lines += ["", f"Windowed ATE / one-batch ATE (graph): {windowed / whole:.3f} (against the batch from dead "
                  f"reckoning: {windowed / cold:.3f}). The one batch's seconds include the lap windows it starts from.", "",
              "EKF-RTS with laps: each lap boundary is a measurement of the position against a clone of the "
              "first boundary's (`footnav.estimators.ekf_anchors`), gated like an anchor, with the same "
              "`anchor_drift` position random walk; the default EKF has no bias states (9 states), the bias-state "
              "rows use the 3DM-GX5-25 sensor model the walk was simulated with; the graph's bias treatment is bias "
              "states with its turn-on prior (generic σ × 0.1) and a zero-angular-rate update on still stance samples "
              "weighted as its no-motion factor.", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--skip-laps", action="store_true")
    args = ap.parse_args()
    rev = commit()
    lines = ["# Constraints known after the walk: measured", "",
             f"Commit {rev}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, `python benchmarks/bench_constraints.py`. "
             "Datasets: llio-own (exps 15, 31-44; truth `GCP_meters`, y negated), simulated track. "
             "Graph defaults (constraint_alpha 1e-3, constrained_bias_prior_scale 1.0), compute_covariance off.", "",
             "Selection: constrained_bias_prior_scale was chosen on the anchored walks 31-44 (in-sample for that "
             "table); exp 15 was held out of that choice. The snapping rule (a constraint time with no detected "
             "stance within 0.5 s is tied to the keyframe at its time, not to another footfall's stance) was found "
             "on walk 38 of this table (in-sample; it changes walks 38 and 44, the two with such an anchor).", ""]
    lines += closed_loop_section()
    lines += anchors_section()
    if not args.skip_laps:
        lines += laps_section()
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        write(args.out, text)


if __name__ == "__main__":
    main()
