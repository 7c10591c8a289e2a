"""Speed of the ZUPT EKF on one hour of 200 Hz data.

    python benchmarks/bench_ekf.py [--minutes 60] [--slow-seconds 30]

The hour is a real pyshoe-vicon walk (MicroStrain, 200 Hz) repeated end to end
(each trial starts and ends at rest). Timed: the numba backend of ``ekf`` and
``ekf-rts`` on the whole hour, and the straightforward per-sample loop (backend
``filterpy``: one ``KalmanFilter.predict/update`` per sample in Python) on a
``--slow-seconds`` slice, extrapolated per sample to the hour. Prints samples/s
and the speed-up. A warm-up call of each (compilation / cache load) is excluded.
The machine's load matters: run it on an idle machine for absolute figures.
"""

from __future__ import annotations

import argparse
import glob
import time

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.model import ImuStream, Recording
from footnav.estimators.ekf import ZuptEKF, ZuptEKFRTS


def hour_recording(minutes: float) -> Recording:
    d = dataset_dir("pyshoe-vicon")
    if d is None:
        raise SystemExit("pyshoe-vicon dataset not found (set FOOTNAV_DATASETS)")
    rec = load_recording(sorted(glob.glob(str(d / "*.mat")))[38])
    s = rec.primary
    n = int(minutes * 60 * 200)
    reps = int(np.ceil(n / s.n_samples))
    gyro = np.tile(s.gyro, (reps, 1))[:n]
    accel = np.tile(s.accel, (reps, 1))[:n]
    t = np.arange(n) / 200.0
    return Recording((ImuStream("imu0", t, gyro, accel, placement="foot", nominal_rate_hz=200.0),))


def timed(est, rec) -> float:
    t0 = time.perf_counter()
    est.estimate(rec)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--slow-seconds", type=float, default=30.0)
    args = ap.parse_args()
    rec = hour_recording(args.minutes)
    n = rec.primary.n_samples
    settings = dict(estimate_biases=True, zaru=True)  # the full 15-state filter
    warm = rec.with_streams([rec.primary.slice(0, 2000)])
    for cls in (ZuptEKF, ZuptEKFRTS):
        for backend in ("numba", "filterpy"):
            cls.from_preset("pyshoe", backend=backend, **settings).estimate(warm)
    print(f"data: {n} samples ({n / 200 / 60:.1f} min at 200 Hz), 15-state EKF with ZUPT + ZARU")
    fast = timed(ZuptEKF.from_preset("pyshoe", **settings), rec)
    print(f"ekf     numba    : {fast:8.2f} s  {n / fast:12,.0f} samples/s")
    rts = timed(ZuptEKFRTS.from_preset("pyshoe", **settings), rec)
    print(f"ekf-rts numba    : {rts:8.2f} s  {n / rts:12,.0f} samples/s")
    m = int(args.slow_seconds * 200)
    part = rec.with_streams([rec.primary.slice(0, m)])
    slow = timed(ZuptEKF.from_preset("pyshoe", backend="filterpy", **settings), part)
    slow_rts = timed(ZuptEKFRTS.from_preset("pyshoe", backend="filterpy", **settings), part)
    print(f"ekf     filterpy : {slow:8.2f} s on {m} samples  {m / slow:12,.0f} samples/s "
          f"(extrapolated to the hour: {slow * n / m:,.0f} s)")
    print(f"ekf-rts filterpy : {slow_rts:8.2f} s on {m} samples  {m / slow_rts:12,.0f} samples/s "
          f"(extrapolated: {slow_rts * n / m:,.0f} s)")
    print(f"speed-up numba / per-sample loop: ekf {(n / fast) / (m / slow):.1f}x, "
          f"ekf-rts {(n / rts) / (m / slow_rts):.1f}x")


if __name__ == "__main__":
    main()
