"""What resampling a recording to a lower rate costs the estimators, with and
without the anti-aliasing filter of ``resample_uniform``; writes
docs/results/resample.md.

Run: /work/bin/heavy python benchmarks/bench_resample.py

Every fourth pyshoe-vicon trial (by name, 200 Hz), as recorded and resampled to
100 and 50 Hz by ``footnav convert --resample`` (``resample_recording``: a zero-phase
low-pass, then linear interpolation) and, for comparison, by linear interpolation
alone (the point samples a device at that rate would give, aliasing included).
The EKF and the graph at their defaults; horizontal ATE against VICON. The filter's
cutoff and order were not chosen on these trials.
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.validation import resample_recording
from footnav.data.validation import timing as vt

from _scores import ate
from _stamp import commit, write

RATES = (100.0, 50.0)
ESTIMATORS = ("ekf", "graph")


def interpolated_only(rec, rate):
    """``resample_recording`` without its anti-aliasing filter."""
    original = vt.anti_alias
    vt.anti_alias = lambda stream, rate_hz: stream
    try:
        return resample_recording(rec, rate)
    finally:
        vt.anti_alias = original


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/resample.md")
    args = ap.parse_args()
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("needs pyshoe-vicon under FOOTNAV_DATASETS")
    paths = sorted(root.glob("*.mat"))[::4]
    cols = [("recorded", None, None)] + [(f"{r:g} Hz, {k}", r, k) for r in RATES for k in ("filtered", "interpolated")]
    table = {(c, e): [] for c, _, _ in cols for e in ESTIMATORS}
    for p in paths:
        rec = load_recording(p)
        for c, rate, kind in cols:
            r = rec if rate is None else (resample_recording(rec, rate) if kind == "filtered" else interpolated_only(rec, rate))
            for e in ESTIMATORS:
                table[(c, e)].append(ate(e, r))
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# Resampling to a lower rate: the anti-aliasing filter", "",
             f"Written by `benchmarks/bench_resample.py` at commit {commit()}, {when}. Data: pyshoe-vicon "
             f"({len(paths)} trials, every fourth by name, 200 Hz: {root}). Median horizontal ATE (m) over the "
             f"trials, estimators at their defaults. `filtered`: `resample_recording` (zero-phase Butterworth of "
             f"order {vt.ANTI_ALIAS_ORDER} at {vt.ANTI_ALIAS_FRACTION:g} of the new Nyquist frequency, then linear "
             "interpolation); `interpolated`: linear interpolation alone, as before the filter.", "",
             "| recording | " + " | ".join(ESTIMATORS) + " |", "|---|" + "---|" * len(ESTIMATORS)]
    for c, _, _ in cols:
        lines.append(f"| {c} | " + " | ".join(f"{np.nanmedian(table[(c, e)]):.4f}" for e in ESTIMATORS) + " |")
    lines.append("")
    write(Path(args.out), "\n".join(lines))


if __name__ == "__main__":
    main()
