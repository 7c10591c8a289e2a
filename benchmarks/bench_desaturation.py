"""Speed of gyro clip detection and peak restoration: ``python benchmarks/bench_desaturation.py``.

Input: the pyshoe-vicon trial 2017-11-27-11-22-22 (a run whose y gyro clips near
-8.9 rad/s) repeated to one hour at 200 Hz. Prints the best of 5 wall times of
:meth:`GyroDesaturation.apply` and the samples restored.
"""

from __future__ import annotations

import time

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.model import ImuStream
from footnav.preprocessing import GyroDesaturation


def main() -> None:
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("pyshoe-vicon dataset not found")
    s = load_recording(root / "2017-11-27-11-22-22.mat").primary
    reps = int(np.ceil(3600 * 200 / s.n_samples))
    n = reps * s.n_samples
    stream = ImuStream("imu0", np.arange(n) / 200.0, np.tile(s.gyro, (reps, 1)), np.tile(s.accel, (reps, 1)))
    best = np.inf
    for _ in range(5):
        d = GyroDesaturation()
        t0 = time.perf_counter()
        d.apply(stream)
        best = min(best, time.perf_counter() - t0)
    print(f"{n} samples ({n / 200 / 3600:.2f} h at 200 Hz): {best:.3f} s, {n / best / 1e6:.1f} M samples/s; "
          f"levels {np.round(d.levels_, 2).tolist()}, {d.restored_} samples restored")


if __name__ == "__main__":
    main()
