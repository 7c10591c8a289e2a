"""How finely the pyshoe-vicon medians resolve a difference: the estimators' errors
when their stance flags or their output move by one sample (5 ms), and bootstrap
intervals of the medians over the 40 trials.

Run: python benchmarks/sensitivity_pyshoe.py [--workers 2] [--resamples 10000]

For the graph smoother and the EKF at their defaults, each trial is solved

* as is;
* with the estimator's own final stance flags replayed through
  :class:`~footnav.detectors.labels.GivenStance` (the graph's gap fill off: the
  flags already hold it), which must reproduce the defaults;
* with those flags moved one sample earlier and one sample later (the edge sample
  repeated);

and the default trajectory is also scored with its time axis moved by one sample
either way (the position the estimate had 5 ms later or earlier). A 5 ms move is
well inside what a detector's window (25 ms) or an IMU's output filter decides, so
the spread of these medians is the resolution at which one configuration can be
said to beat another on these trials. Then the 2.5-97.5 % bootstrap interval
(trials resampled with replacement) of each median and of the paired difference
between the graph's median and the authors' best-detector median (their per-trial
optimal thresholds, ``trial_error``), by :func:`footnav.eval.statistics.bootstrap_interval`.
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.readers.pyshoe import published_best_error
from footnav.detectors.labels import GivenStance
from footnav.estimators import estimator_class
from footnav.pipeline import RunSpec, run_one
from footnav.eval.metrics import ate_horizontal, estimate_at_truth, pyshoe_error
from footnav.eval.statistics import bootstrap_interval

ESTIMATORS = ("graph", "ekf")
FLAG_SHIFTS = (-1, 1)
TIME_SHIFTS = (-1, 1)


def _shift_flags(flags: np.ndarray, k: int) -> np.ndarray:
    """``flags`` moved ``k`` samples later (earlier for k < 0), the edge repeated."""
    out = np.empty_like(flags)
    if k > 0:
        out[k:], out[:k] = flags[:-k], flags[0]
    elif k < 0:
        out[:k], out[k:] = flags[-k:], flags[-1]
    else:
        out[:] = flags
    return out


def _score(traj, truth) -> tuple[float, float]:
    _, est, true = estimate_at_truth(traj, truth)
    return pyshoe_error(est, true), ate_horizontal(est, true)


def _trial(task) -> dict[str, tuple[float, float]]:
    """Every variant's (pyshoe-style, ATE) for one trial and estimator."""
    path, name = task
    rec = load_recording(path)
    traj = run_one(RunSpec(name), rec).trajectory
    out = {"defaults": _score(traj, rec.truth)}
    period = float(np.median(np.diff(traj.t)))
    for k in TIME_SHIFTS:
        out[f"output {k:+d} sample"] = _score(dataclasses.replace(traj, t=traj.t - k * period), rec.truth)
    flags = np.asarray(traj.stance, bool)
    for k in (0, *FLAG_SHIFTS):
        settings = {"stance__gap_fill": 0} if name == "graph" else {}
        key = estimator_class(name).detector_setting
        spec = RunSpec(name, settings={key: GivenStance.of(_shift_flags(flags, k)), **settings})
        label = "own flags replayed" if k == 0 else f"flags {k:+d} sample"
        out[label] = _score(run_one(spec, rec).trajectory, rec.truth)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--resamples", type=int, default=10000)
    args = ap.parse_args()
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("pyshoe-vicon dataset not found")
    paths = sorted(root.glob("*.mat"))
    authors = np.array([published_best_error(p) for p in paths])
    results = {}
    with ProcessPoolExecutor(args.workers) as pool:
        for name in ESTIMATORS:
            results[name] = list(pool.map(_trial, [(p, name) for p in paths]))
    for name, rows in results.items():
        bad = [p.stem for p, row in zip(paths, rows) if not np.allclose(row["defaults"], row["own flags replayed"], rtol=1e-6)]
        if bad:
            raise SystemExit(f"{name}: replaying its own stance flags changed {', '.join(bad)}; the flag moves would not be comparable")
    print("| estimator | variant | pyshoe-style median / mean | ATE median / mean |")
    print("|---|---|---|---|")
    for name, rows in results.items():
        for variant in rows[0]:
            r = np.array([row[variant] for row in rows])
            print(f"| {name} | {variant} | {np.median(r[:, 0]):.4f} / {np.mean(r[:, 0]):.4f} | "
                  f"{np.median(r[:, 1]):.4f} / {np.mean(r[:, 1]):.4f} |")
    print(f"\n2.5-97.5 % bootstrap intervals over the {len(paths)} trials ({args.resamples} resamples):")
    for name, rows in results.items():
        r = np.array([row["defaults"] for row in rows])
        lo, hi = bootstrap_interval(r[:, 0], resamples=args.resamples)
        alo, ahi = bootstrap_interval(r[:, 1], resamples=args.resamples)
        print(f"- {name}: pyshoe-style median {np.median(r[:, 0]):.4f} [{lo:.4f}, {hi:.4f}], "
              f"ATE median {np.median(r[:, 1]):.4f} [{alo:.4f}, {ahi:.4f}]")
    lo, hi = bootstrap_interval(authors, resamples=args.resamples)
    print(f"- authors' best detector: median {np.median(authors):.4f} [{lo:.4f}, {hi:.4f}]")
    g = np.array([row["defaults"][0] for row in results["graph"]])
    dlo, dhi = bootstrap_interval(np.stack([g, authors], axis=1), resamples=args.resamples,
                                  statistic=lambda s: np.median(s[..., 0], axis=-1) - np.median(s[..., 1], axis=-1))
    print(f"- graph median minus authors' median: {np.median(g) - np.median(authors):+.4f} m "
          f"[{dlo:+.4f}, {dhi:+.4f}] (paired resampling); "
          f"graph below the authors' best on {int(np.sum(g < authors))} of {len(g)} trials")


if __name__ == "__main__":
    main()
