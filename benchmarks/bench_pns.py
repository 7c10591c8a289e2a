"""Speed of the PNS estimator on one hour of 200 Hz data (720,000 samples).

    python benchmarks/bench_pns.py [--hours H] [--repeats R]

The input is a real pyshoe-vicon walking trial tiled to the requested length (so
the gait-phase pattern and the FQA branch mix are real); without the shared
datasets a synthetic stance/swing pattern is used instead. Prints samples per
second of ``PNS().estimate`` (whole pipeline: detector, attitude loop, navigation
acceleration, ZUPT, integration) and of the numba attitude loop alone, best of
``--repeats`` after one warm-up (numba compilation / cache load).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from footnav.data.model import ImuStream, Recording
from footnav.estimators.pns import PNS
from footnav.estimators.pns.complementary import attitude_loop

RATE = 200.0


def _base_samples():
    try:
        from footnav.data import load_recording
        from footnav.data.datasets import dataset_dir

        d = dataset_dir("pyshoe-vicon")
        if d is not None:
            s = load_recording(d / "2017-11-22-11-22-03.mat").primary
            return s.gyro, s.accel, "pyshoe-vicon 2017-11-22-11-22-03 tiled"
    except Exception as exc:  # benchmark fallback only
        print(f"(datasets unavailable: {exc}; using a synthetic pattern)")
    n = 2000
    rng = np.random.default_rng(0)
    phase = (np.arange(n) % 220) < 140
    gyro = rng.normal(0, 0.01, (n, 3)) + np.where(phase[:, None], [0.0, 4.0, 0.5], 0.0)
    accel = rng.normal(0, 0.05, (n, 3)) + [0.0, 0.0, -9.81]
    return gyro, accel, "synthetic stance/swing pattern"


def make_recording(hours: float) -> tuple[Recording, str]:
    gyro, accel, what = _base_samples()
    n = int(hours * 3600 * RATE)
    reps = int(np.ceil(n / len(gyro)))
    g = np.tile(gyro, (reps, 1))[:n]
    a = np.tile(accel, (reps, 1))[:n]
    t = np.arange(n) / RATE
    return Recording((ImuStream("imu0", t, g, a, placement="foot"),)), what


def best_of(fn, repeats: int) -> float:
    fn()  # warm-up (compilation or cache load)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rec, what = make_recording(args.hours)
    s = rec.primary
    n = s.n_samples
    print(f"input: {n} samples ({args.hours:g} h at {RATE:g} Hz), {what}")
    est = PNS()
    dt = best_of(lambda: est.estimate(rec), args.repeats)
    print(f"PNS().estimate      : {dt:8.3f} s  {n / dt / 1e6:6.2f} M samples/s")
    t, g, a = np.ascontiguousarray(s.t), np.ascontiguousarray(s.gyro), np.ascontiguousarray(s.accel)
    cf = np.zeros(n, bool)
    cf[::2] = True
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    dt = best_of(lambda: attitude_loop(t, g, a, a, False, 1.0, 0.0, cf, 1.0, 0.01, q0, 0, 0, 0), args.repeats)
    print(f"attitude loop alone : {dt:8.3f} s  {n / dt / 1e6:6.2f} M samples/s")


if __name__ == "__main__":
    main()
