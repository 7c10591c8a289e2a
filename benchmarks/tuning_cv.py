"""Cross-validated tuning on pyshoe-vicon: does an estimator need per-recording tuning?

For each estimator, a small log-scale grid over its zero-velocity threshold (and,
for the PNS baseline, its swing gain k_d) is run on every trial once; then, per
trial, the settings tuned on that trial alone ("self") and on all the other trials
("cross", leave-one-recording-out) are compared on that trial
(:func:`footnav.eval.tuning.cross_validate`). Prints one table row per estimator.

    python benchmarks/tuning_cv.py [--estimators pns,ekf,graph] [--grid 5] [--limit 40]
                                   [--aggregate mean|median] [--detector shoe]

An entry ``NAME:PRESET`` starts from a preset (``ekf:pyshoe``: the authors' filter
with their block-mode SHOE); ``--detector`` gives the entries without a preset that
detector instead of their default (``shoe``: a fixed threshold, where the default
adapts it). The "self-tuned" column is then each trial's best threshold on the
grid, an oracle like the authors' ``G_shoe_opt`` (theirs ~40 thresholds per
decade): ``--estimators ekf:pyshoe,ekf-rts:pyshoe,graph --detector shoe --grid 61``
compares the filter and the smoother under the same oracle.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.detectors import make_detector
from footnav.errors import ConfigError
from footnav.estimators import make_estimator
from footnav.eval.tuning import cross_validate

#: Search spaces (set_params names → (low, high), log scale) around each default.
SPACES = {
    "pns": {"detector__threshold": (0.05, 2.0), "k_d": (1e-4, 1.0)},
    "ekf": {"detector__threshold": (1e6, 1e9)},
    "ekf-rts": {"detector__threshold": (1e6, 1e9)},
    "graph": {"stance__detector__threshold": (1e6, 1e9)},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--estimators", default="pns,ekf,graph")
    ap.add_argument("--grid", type=int, default=5, help="grid points per tuned setting")
    ap.add_argument("--limit", type=int, default=None, help="use only the first N trials")
    ap.add_argument("--metric", default="pyshoe_m")
    ap.add_argument("--aggregate", default="mean", choices=("mean", "median"),
                    help="what tuning minimises over the tuning recordings (default mean)")
    ap.add_argument("--detector", default=None,
                    help="detector for the entries without a preset (default: each estimator's own)")
    args = ap.parse_args(argv)

    folder = dataset_dir("pyshoe-vicon")
    if folder is None:
        print("pyshoe-vicon not found", file=sys.stderr)
        return 1
    paths = sorted(folder.glob("*.mat"))[: args.limit]
    t0 = time.perf_counter()
    recs = [load_recording(p) for p in paths]
    print(f"{len(recs)} pyshoe-vicon trials loaded in {time.perf_counter() - t0:.1f} s; metric {args.metric}, "
          f"grid {args.grid} per setting, leave-one-recording-out, tuning minimises the {args.aggregate}")
    published = [r.metadata.get("trial_error") for r in recs]
    if all(p is not None for p in published):
        shoe = np.array([p[0] for p in published], dtype=float)
        print(f"published per-trial-tuned SHOE error (authors' G_shoe_opt): median {np.median(shoe):.3f} m, "
              f"mean {np.mean(shoe):.3f} m")
    header = (f"{'estimator':16s} {'tuned settings':38s} {'default':>15s} {'self-tuned':>15s} "
              f"{'cross-tuned':>15s} {'gap':>15s} {'runs':>5s} {'fail':>4s} {'time':>7s}")
    rows = []
    for entry in [n.strip() for n in args.estimators.split(",") if n.strip()]:
        name, _, preset = entry.partition(":")
        try:
            est = make_estimator(name, preset=preset or None)
            if args.detector and not preset:
                est.set_params(**{est.detector_setting: make_detector(args.detector)})
        except ConfigError as exc:
            print(f"{entry}: skipped ({exc})")
            continue
        if name not in SPACES:
            print(f"{entry}: skipped (no search space for {name!r})")
            continue
        space = SPACES[name]
        label = entry if preset or not args.detector else f"{entry}+{args.detector}"
        t0 = time.perf_counter()
        cv = cross_validate(est, space, recs, metric=args.metric, method="grid", n_grid=args.grid,
                            aggregate=args.aggregate)
        elapsed = time.perf_counter() - t0
        s = cv.summary()
        cell = lambda k: f"{s[k + '_median']:.3f}/{s[k + '_mean']:.3f}"  # noqa: E731
        spec = ", ".join(f"{k.replace('detector__', 'det.')} {lo:g}..{hi:g}" for k, (lo, hi) in space.items())
        rows.append(f"{label:16s} {spec:38s} {cell('default'):>15s} {cell('self'):>15s} {cell('cross'):>15s} "
                    f"{cell('gap'):>15s} {cv.n_runs:5d} {len(cv.failures):4d} {elapsed:6.0f}s")
        print(f"{label}: done in {elapsed:.0f} s, {len(cv.failures)} failed runs (scored 100 m)", file=sys.stderr)
        for what, msg in list(cv.failures.items())[:5]:
            print(f"  failed: {what}: {msg[:160]}", file=sys.stderr)
        worst = sorted(cv.folds, key=lambda f: -f.gap)[:3]
        for f in worst:
            print(f"  largest gap {f.recording}: self {f.self_error:.3f} m at {_fmt(f.self_settings)}, "
                  f"cross {f.cross_error:.3f} m at {_fmt(f.cross_settings)}", file=sys.stderr)
    print("errors in m, median/mean over trials")
    print(header)
    for r in rows:
        print(r)
    return 0


def _fmt(settings):
    return ", ".join(f"{k.replace('detector__', 'det.')}={v:.3g}" for k, v in settings.items())


if __name__ == "__main__":
    raise SystemExit(main())
