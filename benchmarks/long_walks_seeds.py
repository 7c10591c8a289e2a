"""Long free walks over several seeds: is one seed's verdict a property of the
estimator or of that seed's sensor errors?

    python benchmarks/long_walks_seeds.py [--seeds 10] [--laps 4] [--lengths 1 6 12]
        [--length-seeds 5] [--out docs/results/long-walks-seeds.md]
    python benchmarks/long_walks_seeds.py --bias-cases 1:1 12:1 --out docs/results/long-walks-seeds-biases.md
    python benchmarks/long_walks_seeds.py --seeds 0 --lengths --lap-seeds 10 --out docs/results/long-walks-seeds-laps.md
    python benchmarks/long_walks_seeds.py --no-scale-errors --seeds 0 --out docs/results/long-walks-seeds-no-scale.md

``bench_long_walks.py`` measures every length on seed 0 only. On a free walk the
heading is unobservable (zero-velocity updates only), so the loop-closure error is
a random walk of the heading error that each seed's turn-on biases and noise
drive; one seed can make either estimator look better. Here:

1. a walk of ``--laps`` laps (the simulator's ``track``, 404.6 m per lap, about
   4.9 min per lap, 200 Hz, 3DM-GX5-25 errors) per seed: the graph smoother in one
   batch (``window="off"``) against windows of 300 s (``window="fixed"``), and the
   EKF beside them: ATE (yaw + translation aligned, the truth's positions) and
   loop-closure error (first against last sample);
2. walks of ``--lengths`` laps for ``--length-seeds`` seeds: the graph at its
   defaults (windowed automatically above ``window_above_s``) against the EKF,
   loop-closure error, and on how many seeds the graph's is no larger;
3. with ``--lap-seeds``: the ``--laps`` walk with its true lap times as constraints,
   one batch (``window="off"``, which starts from the lap windows' solution, and the
   same batch from dead reckoning) against lap-by-lap windows (``window="laps"``),
   ATE per seed and the batches' final cost.

No constraints; defaults of both estimators, compute_covariance off.
``--no-scale-errors`` simulates the same walks without the sensors' scale-factor,
non-linearity and misalignment errors (biases and noise kept): neither estimator
models them, and the question is how much of each one's loop error they make.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from _stamp import commit, write


#: simulate without scale-factor, non-linearity and misalignment errors (``--no-scale-errors``)
NO_SCALE = {"gyro_scale_sigma": 0.0, "accel_scale_sigma": 0.0, "gyro_nonlinearity": 0.0, "accel_nonlinearity": 0.0,
            "misalignment_sigma": 0.0}


def simulate_walk(laps: int, seed: int, errors: dict | None = None):
    """The track walked ``laps`` times (seed ``seed``); ``errors``: UnitErrors fields
    to change (e.g. :data:`NO_SCALE`)."""
    from footnav.data.simulate import simulate
    from footnav.data.simulate.sensors import UnitErrors

    return simulate("track", laps=laps, rate_hz=200.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=seed,
                    errors=UnitErrors(**(errors or {})))


def estimate(rec, name: str, constraints=None, **settings):
    """(trajectory, estimator, seconds) of estimator ``name`` at its defaults plus
    ``settings`` on ``rec`` with ``constraints`` (the graph without covariances or a
    progress bar)."""
    from footnav.estimators import make_estimator

    est = make_estimator(name)
    if name == "graph":
        est.set_params(compute_covariance=False, progress=False)
    est.set_params(**settings)
    t0 = time.perf_counter()
    tr = est.estimate(rec) if constraints is None else est.estimate(rec, constraints=constraints)
    return tr, est, time.perf_counter() - t0


def loop_error(traj) -> float:
    """Horizontal distance between the first and last sample, m (the track is closed)."""
    p = traj.position
    return float(np.linalg.norm(p[-1, :2] - p[0, :2]))


def run(rec, name: str, **settings) -> tuple[float, float, float]:
    """(ATE m, loop-closure error m, seconds) of estimator ``name`` on ``rec``."""
    from footnav.eval.metrics import evaluate

    tr, _, dt = estimate(rec, name, **settings)
    return float(evaluate(tr, rec)["ate_m"]), loop_error(tr), dt


def windowed_section(laps: int, seeds: int, errors: dict | None = None) -> list[str]:
    rows = []
    for seed in range(seeds):
        rec = simulate_walk(laps, seed, errors)
        batch, win, ekf = run(rec, "graph", window="off"), run(rec, "graph", window="fixed"), run(rec, "ekf")
        rows.append((seed, batch, win, ekf))
        print("windowed", seed, batch, win, ekf, flush=True)
    minutes = rec.primary.duration_s / 60
    out = [f"## One batch against windows of 300 s, {laps} laps ({minutes:.1f} min), seeds 0-{seeds - 1}", "",
           "| seed | graph batch ATE m | graph windowed ATE m | windowed / batch | graph batch loop m | "
           "graph windowed loop m | EKF ATE m | EKF loop m |", "|---|---|---|---|---|---|---|---|"]
    for seed, b, w, e in rows:
        out.append(f"| {seed} | {b[0]:.2f} | {w[0]:.2f} | {w[0] / b[0]:.2f} | {b[1]:.2f} | {w[1]:.2f} | "
                   f"{e[0]:.2f} | {e[1]:.2f} |")
    b = np.array([r[1][0] for r in rows])
    w = np.array([r[2][0] for r in rows])
    e = np.array([r[3][0] for r in rows])
    out += [f"| **median** | {np.median(b):.2f} | {np.median(w):.2f} | {np.median(w / b):.2f} | "
            f"{np.median([r[1][1] for r in rows]):.2f} | {np.median([r[2][1] for r in rows]):.2f} | "
            f"{np.median(e):.2f} | {np.median([r[3][1] for r in rows]):.2f} |", "",
            f"Windows lower the ATE on {int(np.sum(w < b))} of {len(rows)} seeds; windowed / batch ATE per seed "
            f"ranges {np.min(w / b):.2f}-{np.max(w / b):.2f}. The graph's ATE (windowed) is no larger than the EKF's "
            f"on {int(np.sum(w <= e))} of {len(rows)} seeds.", ""]
    return out


def cold_batch(rec, constraints):
    """(trajectory, estimator, seconds) of one batch started from dead reckoning: the
    smoother's batch solve called directly, on its deep-stack thread as the smoother
    runs it (``window="off"`` over lap times starts from the lap windows' solution
    instead)."""
    from footnav.estimators import make_estimator
    from footnav.estimators.graph.deep_stack import call_with_deep_stack
    from footnav.estimators.graph.fitting import estimate_batch
    from footnav.estimators.graph.prepare import prepare

    est = make_estimator("graph")
    est.set_params(compute_covariance=False, progress=False, window="off")
    t0 = time.perf_counter()
    tr = call_with_deep_stack(estimate_batch, est, rec, prepare(est, rec, constraints))
    return tr, est, time.perf_counter() - t0


def laps_section(laps: int, seeds: int, errors: dict | None = None) -> list[str]:
    from footnav.data.constraints import Constraints, Laps
    from footnav.eval.metrics import evaluate

    runs = (("one batch (window=off: from the lap windows)", {"window": "off"}),
            ("one batch from dead reckoning", None),
            ("lap by lap, no look-ahead", {"window": "laps", "window_lookahead": "off"}),
            ("lap by lap (default: one lap ahead)", {"window": "laps"}))
    rows = []
    for seed in range(seeds):
        rec = simulate_walk(laps, seed, errors)
        cons = Constraints(laps=Laps(tuple(rec.truth.lap_times)))
        res = []
        for _, settings in runs:
            tr, est, dt = cold_batch(rec, cons) if settings is None else estimate(rec, "graph", constraints=cons, **settings)
            res.append((float(evaluate(tr, rec)["ate_m"]), dt, float(est.final_error_)))
        rows.append((seed, res))
        print("laps", seed, res, flush=True)
    minutes = rec.primary.duration_s / 60
    ate = np.array([[r[0] for r in res] for _, res in rows])
    secs = np.array([[r[1] for r in res] for _, res in rows])
    cost = np.array([[r[2] for r in res[:2]] for _, res in rows])
    ratio = ate[:, 1:] / ate[:, :1]
    out = [f"## With the true lap times: one batch against lap by lap, {laps} laps ({minutes:.1f} min), "
           f"seeds 0-{seeds - 1}", "",
           "ATE m (yaw + translation aligned, the truth's positions); in brackets the ratio to the first column's "
           "batch. Cost: the batch's final ½ Σ whitened residual² (lower is a better optimum of the same problem, "
           "up to the ZUPTs each rejection dropped).", "",
           "| seed | " + " | ".join(name for name, _ in runs) + " | cost, from the windows | cost, from dead reckoning |",
           "|---|" + "---|" * (len(runs) + 2)]
    for (seed, _), a, q, c in zip(rows, ate, ratio, cost):
        out.append(f"| {seed} | {a[0]:.3f} | " + " | ".join(f"{x:.3f} ({r:.3f})" for x, r in zip(a[1:], q))
                   + f" | {c[0]:.1f} | {c[1]:.1f} |")
    med = np.median(ate, axis=0)
    out += ["| **median** | " + f"{med[0]:.3f} | " + " | ".join(f"{x:.3f} ({r:.3f})" for x, r in
                                                               zip(med[1:], np.median(ratio, axis=0))) + " | | |",
            "| median s | " + " | ".join(f"{x:.1f}" for x in np.median(secs, axis=0)) + " | | |", "",
            f"The batch from the lap windows has the lower cost on {int(np.sum(cost[:, 0] < cost[:, 1] - 1e-6))} of "
            f"{len(rows)} seeds and the higher on {int(np.sum(cost[:, 0] > cost[:, 1] + 1e-6))} (its seconds include "
            "the windows it starts from).", ""]
    for j, (name, _) in enumerate(runs[1:]):
        out.append(f"{name}: within 5 % of one batch (ratio at most 1.05) on {int(np.sum(ratio[:, j] <= 1.05))} of "
                   f"{len(rows)} seeds; ratio per seed {np.min(ratio[:, j]):.3f}-{np.max(ratio[:, j]):.3f}.")
    return out + [""]


#: the filter with the smoother's bias treatment: bias states with its turn-on prior
#: (σ × 0.1) and a zero-angular-rate update on still stance samples weighted as its
#: no-motion factor. Not the EKF's default (leave-one-dataset-out on the real, short
#: walks keeps the 9-state filter, docs/results/ekf-defaults.md).
EKF_BIASES = {"estimate_biases": True, "bias_prior_scale": 0.1, "zaru": True, "zaru_samples": "still"}


def lengths_section(lengths: list[int], seeds: int, errors: dict | None = None) -> list[str]:
    out = [f"## Loop-closure error at defaults, seeds 0-{seeds - 1}", "",
           "`EKF+b`: the EKF with bias states, the graph's turn-on prior and a ZARU on still samples "
           f"(`{EKF_BIASES}`), the filter given the smoother's bias treatment.", "",
           "| laps | min | seed | graph loop m | EKF loop m | EKF+b loop m | graph windows | graph s | EKF s |",
           "|---|---|---|---|---|---|---|---|---|"]
    summary = []
    for laps in lengths:
        wins = wins_b = 0
        for seed in range(seeds):
            rec = simulate_walk(laps, seed, errors)
            g_tr, est, gs = estimate(rec, "graph")
            e_tr, _, es = estimate(rec, "ekf")
            g_loop, e_loop = loop_error(g_tr), loop_error(e_tr)
            b_loop = loop_error(estimate(rec, "ekf", **EKF_BIASES)[0])
            nw = 0 if est.windows_ is None else len(est.windows_.windows)
            wins += g_loop <= e_loop
            wins_b += g_loop <= b_loop
            out.append(f"| {laps} | {rec.primary.duration_s / 60:.1f} | {seed} | {g_loop:.2f} | {e_loop:.2f} | "
                       f"{b_loop:.2f} | {nw} | {gs:.1f} | {es:.1f} |")
            print("length", laps, seed, g_loop, e_loop, b_loop, flush=True)
        summary.append(f"{laps} laps: graph no larger on {wins} of {seeds} seeds against the EKF, {wins_b} against EKF+b")
    out += ["", "Graph's loop-closure error no larger than the filter's: " + "; ".join(summary) + ".", ""]
    return out


def without_biases(rec):
    """``rec`` with the simulator's true turn-on and drifting biases taken out of its
    primary stream (the truth's ``true_gyro_bias`` / ``true_accel_bias``)."""
    import dataclasses

    s = rec.primary
    bg = np.asarray(rec.truth.extras[f"true_gyro_bias/{s.name}"])
    ba = np.asarray(rec.truth.extras[f"true_accel_bias/{s.name}"])
    s2 = dataclasses.replace(s, gyro=s.gyro - bg, accel=s.accel - ba)
    return dataclasses.replace(rec, streams=(s2,) + tuple(rec.streams[1:]))


def bias_section(cases: list[tuple[int, int]], errors: dict | None = None) -> list[str]:
    """Loop-closure error of both estimators on ``(laps, seed)`` walks as simulated
    and with the true biases removed: is a filter's win the filter, or a bias that
    happened to cancel the other sensor errors?"""
    out = ["## Where the EKF wins: the same walks with the true biases removed", "",
           "| laps | seed | graph loop m | EKF loop m | graph, biases removed | EKF, biases removed |",
           "|---|---|---|---|---|---|"]
    rows = []
    for laps, seed in cases:
        rec = simulate_walk(laps, seed, errors)
        clean = without_biases(rec)
        g, e = (loop_error(estimate(rec, name)[0]) for name in ("graph", "ekf"))
        gc, ec = (loop_error(estimate(clean, name)[0]) for name in ("graph", "ekf"))
        rows.append((g, e, gc, ec))
        out.append(f"| {laps} | {seed} | {g:.2f} | {e:.2f} | {gc:.2f} | {ec:.2f} |")
        print("bias", laps, seed, g, e, gc, ec, flush=True)
    r = np.array(rows).reshape(-1, 4)
    worse = int(np.sum(r[:, 3] > r[:, 1]))
    flips = int(np.sum((r[:, 1] < r[:, 0]) & (r[:, 2] <= r[:, 3])))
    wins = int(np.sum(r[:, 1] < r[:, 0]))
    rel = 100.0 * (r[:, 2] - r[:, 0]) / r[:, 0]
    out += ["", f"The EKF (no bias states) integrates the biases. With them taken out its loop error grows on "
                f"{worse} of {len(r)} walks, and of the {wins} where it beat the graph, the graph is no worse on "
                f"{flips}: there the filter's small loop error came from a bias that cancelled the other sensor "
                "errors (scale factor, misalignment, noise), which the graph, estimating the bias, does not get. "
                f"The graph's own loop error changes by {np.min(rel):+.0f} to {np.max(rel):+.0f} %.", ""]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--laps", type=int, default=4)
    ap.add_argument("--lengths", type=int, nargs="*", default=[1, 6, 12])
    ap.add_argument("--length-seeds", type=int, default=5)
    ap.add_argument("--out", default="docs/results/long-walks-seeds.md")
    ap.add_argument("--bias-cases", nargs="*", default=None, metavar="LAPS:SEED",
                    help="only the biases-removed check on these walks (written to --out)")
    ap.add_argument("--lap-seeds", type=int, default=0,
                    help="also one batch against lap-by-lap windows with the true lap times on this many seeds")
    ap.add_argument("--no-scale-errors", action="store_true",
                    help="simulate without scale-factor, non-linearity and misalignment errors")
    args = ap.parse_args()
    errors = NO_SCALE if args.no_scale_errors else None
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()[0]
    lines = ["# Long walks over several seeds" if args.lap_seeds else "# Long free walks over several seeds", "",
             f"Written by `benchmarks/long_walks_seeds.py` at commit {commit()}, {stamp}. Dataset: simulated `track` "
             "laps (404.6 m each), 200 Hz, 3DM-GX5-25 error model"
             + (" **without scale-factor, non-linearity and misalignment errors** (`--no-scale-errors`: biases and "
                "noise only)" if args.no_scale_errors else "")
             + ", one simulation per seed; "
             + ("no constraints but in the lap section (the true lap times)" if args.lap_seeds else "no constraints")
             + "; both "
             "estimators at their defaults. Loop-closure error: first against last sample (the track ends where it "
             f"starts). `bench_long_walks.py` uses seed 0 alone. Load average {load:.1f} at the start (the seconds "
             "columns move with other work on the machine; `bench_long_walks.py` is the timing benchmark).", ""]
    if args.bias_cases is not None:
        lines += bias_section([tuple(int(x) for x in c.split(":")) for c in args.bias_cases], errors)
        write(args.out, "\n".join(lines))
        print("wrote", args.out)
        return
    if args.seeds:
        lines += windowed_section(args.laps, args.seeds, errors)
    if args.lengths:
        lines += lengths_section(args.lengths, args.length_seeds, errors)
    if args.lap_seeds:
        lines += laps_section(args.laps, args.lap_seeds, errors)
    write(args.out, "\n".join(lines))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
