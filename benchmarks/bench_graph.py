"""Speed of the graph smoother end to end: ``python benchmarks/bench_graph.py``.

A 5-minute single-IMU walk at 200 Hz (pyshoe-vicon walking trials concatenated,
timestamps made continuous) and the same walk as a 4-IMU array (each unit the
walk seen through a different mounting rotation, plus white noise). Prints the
total and the breakdown (detection, initialise, preintegration, build, solve,
output) of the best of a few runs, with and without marginal covariances.
"""

from __future__ import annotations

import time

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.model import ImuStream, Recording
from footnav.estimators.graph import GraphSmoother
from footnav.rotations import euler_to_quat, quat_to_matrix

TRIALS = ("2017-11-22-11-48-35", "2017-11-22-11-52-02", "2017-11-27-11-11-24", "2018-02-09-11-16-53",
          "2018-02-09-11-32-01", "2017-12-15-18-00-13", "2017-11-22-11-22-03", "2017-11-22-11-38-45")


def five_minute_walk(seconds: float = 300.0) -> ImuStream:
    root = dataset_dir("pyshoe-vicon")
    if root is None:
        raise SystemExit("pyshoe-vicon dataset not found")
    gyro, accel = [], []
    n_total = int(seconds * 200)
    i = 0
    while sum(len(g) for g in gyro) < n_total:
        s = load_recording(root / f"{TRIALS[i % len(TRIALS)]}.mat").primary
        gyro.append(np.asarray(s.gyro))
        accel.append(np.asarray(s.accel))
        i += 1
    g = np.concatenate(gyro)[:n_total]
    a = np.concatenate(accel)[:n_total]
    t = np.arange(n_total) / 200.0
    return ImuStream("imu0", t, g, a, placement="foot", nominal_rate_hz=200.0)


def array_of(stream: ImuStream, n: int = 4, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        q = euler_to_quat(0.1 * i, -0.05 * i, i * np.pi / 2)
        R = quat_to_matrix(q)
        g = stream.gyro @ R + rng.normal(0, 1e-3, stream.gyro.shape)
        a = stream.accel @ R + rng.normal(0, 1e-2, stream.accel.shape)
        out.append(ImuStream(f"imu{i}", stream.t, g, a, mounting=q, placement="foot", nominal_rate_hz=200.0))
    return Recording(tuple(out), metadata={"sensor_model": "3dm-gx3-25"})


def bench(label: str, rec: Recording, repeats: int = 3, **settings) -> None:
    best = None
    for _ in range(repeats):
        est = GraphSmoother(**settings)
        t0 = time.perf_counter()
        traj = est.estimate(rec)
        total = time.perf_counter() - t0
        if best is None or total < best[0]:
            best = (total, dict(est.timing_), est.keyframes_.n, traj.n_samples)
    total, timing, nkf, n = best
    parts = ", ".join(f"{k} {v:.3f}" for k, v in timing.items())
    rt = rec.primary.duration_s / total
    print(f"{label}: {n} samples, {nkf} keyframes, {total:.3f} s ({rt:.0f}x real time) [{parts}]")


def main() -> None:
    stream = five_minute_walk()
    single = Recording((stream,), metadata={"sensor_model": "3dm-gx3-25"})
    # warm the numba caches
    GraphSmoother(compute_covariance=False).estimate(Recording((stream.slice(0, 4000),)))
    bench("1 IMU, 5 min, covariances", single)
    bench("1 IMU, 5 min, no covariances", single, compute_covariance=False)
    arr = array_of(stream)
    bench("4 IMUs, 5 min, covariances", arr, repeats=1)
    bench("4 IMUs, 5 min, no covariances", arr, repeats=1, compute_covariance=False)


if __name__ == "__main__":
    main()
