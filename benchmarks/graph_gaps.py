"""The EKF-RTS and the graph across timestamp gaps cut into real walks; writes
docs/results/graph-gaps.md.

Run: /work/bin/heavy python benchmarks/graph_gaps.py [--trials 14] [--workers 2]

Every third pyshoe-vicon trial (by name). Each walk is run whole, then with one
gap cut into it (:func:`footnav.data.simulate.gaps.drop_samples`), one gap per run:

- swing, 0.1 s and 0.3 s lost: 20 or 60 samples from the middle of a swing of
  the VICON stance labels at least 0.5 s long, nearest a third and two thirds of
  the walk (both estimators bridge them: over their ``gap_limit``);
- swing, 1e6 s: one sample lost there and the clock jumped by 1e6 s (both join
  the two ends with a 1 s step);
- stance, 3600 s: one sample lost in the middle of the longest stance and the
  clock jumped by an hour (the foot stood: nothing should change).

Both estimators at their defaults, which bridge a gap by the same rules
(:mod:`footnav.preprocessing.gaps`, ``gap_limit``, ``gap_accel_sigma``,
``gap_rate_sigma``); the error is the horizontal ATE against VICON (yaw +
translation alignment). The defaults were not chosen on gapped walks; the rule of
the gap sample (the mean of the gap's ends where they tell the motion, neutral
where not) was chosen on these cases, so its figures here are **in-sample**.
"""

from __future__ import annotations

import argparse
import datetime as dt
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.model import intervals
from footnav.data.simulate import simulate
from footnav.data.simulate.gaps import drop_samples
from footnav.estimators import make_estimator

from _scores import ate
from _stamp import commit, write

ESTIMATORS = ("ekf-rts", "graph")
LABEL = "vicon_opt"


def gap_cases(rec):
    """(name, start, stop, shift s) of the gaps cut into ``rec``."""
    iv = intervals(rec.truth.zero_velocity[LABEL])
    swings = np.array([(a, b) for a, b in zip(iv[:-1, 1], iv[1:, 0]) if b - a >= 100])
    cases = []
    n = rec.primary.n_samples
    for frac in (1 / 3, 2 / 3):
        if len(swings):
            a, b = swings[np.argmin(np.abs(swings.mean(axis=1) - frac * n))]
            m = (a + b) // 2
            cases += [(f"swing at {frac:.2f}, 0.1 s lost", m - 10, m + 10, 0.0),
                      (f"swing at {frac:.2f}, 0.3 s lost", m - 30, m + 30, 0.0),
                      (f"swing at {frac:.2f}, 1e6 s", m, m + 1, 1e6)]
    inner = iv[1:-1] if len(iv) > 2 else iv
    a, b = inner[np.argmax(inner[:, 1] - inner[:, 0])]
    cases.append(("stance, 3600 s", (a + b) // 2, (a + b) // 2 + 1, 3600.0))
    return cases


def trial_rows(path: Path) -> list[tuple]:
    rec = load_recording(path)
    base = [ate(e, rec) for e in ESTIMATORS]
    rows = [(path.stem, "none", *base)]
    for case, a, b, shift in gap_cases(rec):
        cut = drop_samples(rec, int(a), int(b), shift)
        rows.append((path.stem, case, *[ate(e, cut) for e in ESTIMATORS]))
    return rows


def simulated_rows() -> list[tuple]:
    """The simulator's error-free track lap at its irregular ~62 Hz: a gap that
    covers most of a swing (30 samples, about 0.5 s), or a 1e6 s clock jump there,
    at four places; the error is the horizontal RMSE against the true path."""
    rec = simulate("track", ideal=True, rate_hz=100.0, seed=1)
    iv = intervals(rec.truth.zero_velocity["truth"])

    def rmse(name, r):
        try:
            d = make_estimator(name).estimate(r).position[:, :2] - r.truth.position[:, :2]
        except Exception as exc:  # a failure is a result here, reported as such
            print(f"simulated {name}: {exc}")
            return float("nan")
        d -= d[0]
        return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))

    rows = [("none", *[rmse(e, rec) for e in ESTIMATORS])]
    for frac in (0.2, 0.4, 0.6, 0.8):
        k = int(frac * len(iv))
        m = int((iv[k - 1][1] + iv[k][0]) // 2)
        rows.append((f"swing at {frac:.1f}, 30 samples lost", *[rmse(e, drop_samples(rec, m - 15, m + 15)) for e in ESTIMATORS]))
        rows.append((f"swing at {frac:.1f}, 1e6 s", *[rmse(e, drop_samples(rec, m, m + 1, 1e6)) for e in ESTIMATORS]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/graph-gaps.md")
    ap.add_argument("--trials", type=int, default=14)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("needs pyshoe-vicon under FOOTNAV_DATASETS")
    paths = sorted(root.glob("*.mat"))[::3][: args.trials]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for rs in pool.map(trial_rows, paths) for r in rs]
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# Timestamp gaps in real walks: the EKF-RTS and the graph", "",
             f"Written by `benchmarks/graph_gaps.py` at commit {commit()}, {when}. Data: pyshoe-vicon "
             f"({len(paths)} trials, every third by name: {root}). Both estimators at their defaults; horizontal "
             "ATE (m) against VICON. The gaps are cut into the recordings (the script's docstring says where). "
             "Both estimators bridge a gap by the same rules (`footnav.preprocessing.gaps`): the mean of its two "
             "ends where they tell the motion, attitude and velocity kept where not (joined gaps, or ends whose "
             "mean rate turns the foot past a quarter turn), the variance of what a foot can do unseen added "
             "outside stance. Those rules were chosen on these cases (**in-sample**); the numeric defaults "
             "(`gap_limit`, `gap_accel_sigma`, `gap_rate_sigma`, the EKF's) were not.", "",
             "| trial | gap | EKF-RTS ATE m | graph ATE m |", "|---|---|---|---|"]
    for trial, case, e, g in rows:
        lines.append(f"| {trial} | {case} | {e:.3f} | {g:.3f} |")
    lines += ["", "## Summary", "",
              "| gap | cases | EKF-RTS median m | graph median m | graph lower on |", "|---|---|---|---|---|"]
    kinds = [("none", lambda c: c == "none"), ("swing, 0.1 s lost", lambda c: c.endswith("0.1 s lost")),
             ("swing, 0.3 s lost", lambda c: c.endswith("0.3 s lost")),
             ("swing, 1e6 s", lambda c: c.endswith("1e6 s")), ("stance, 3600 s", lambda c: c.startswith("stance"))]
    for kind, test in kinds:
        sel = [(e, g) for _, c, e, g in rows if test(c)]
        if not sel:
            continue
        e, g = np.array(sel).T
        lines.append(f"| {kind} | {len(sel)} | {np.nanmedian(e):.3f} | {np.nanmedian(g):.3f} | "
                     f"{int(np.sum(g < e))} of {len(sel)} |")
    sim = simulated_rows()
    lines += ["", "## Simulated: gaps that cover most of a swing", "",
              "The simulator's error-free track lap (`simulate('track', ideal=True, seed=1)`, its default irregular "
              "~62 Hz stamps), horizontal RMSE (m) against the true path, first sample aligned. Here the graph is the "
              "worse of the two on most cases; without a gap it is already above the EKF-RTS on this walk "
              "(its first-order preintegration at ~62 Hz; at 200 Hz the two are close).", "",
              "| gap | EKF-RTS RMSE m | graph RMSE m |", "|---|---|---|"]
    lines += [f"| {case} | {e:.2f} | {g:.2f} |" for case, e, g in sim]
    lines.append("")
    write(Path(args.out), "\n".join(lines))


if __name__ == "__main__":
    main()
