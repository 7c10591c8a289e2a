"""Speed of the graph smoother end to end: ``python benchmarks/bench_graph.py``.

Inputs: the simulator's 5-minute ``track`` walk at 200 Hz (footnav.data.simulate,
3DM-GX5-25 error model, one logger for the whole bracket) as a single IMU and as
the 2×2 bracket of 4 IMUs (mountings and lever arms of the bracket); and, as a
real-data check, pyshoe-vicon walking trials concatenated to 5 minutes (their
joins are not continuous, so LM needs more iterations there). Prints the total
and the breakdown (detection, initialise, preintegration, build, solve, output) of
the best of a few runs, with and without marginal covariances.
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
            best = (total, dict(est.timing_), est.keyframes_.n, traj.n_samples, getattr(est, "iterations_", -1))
    total, timing, nkf, n, iters = best
    parts = ", ".join(f"{k} {v:.3f}" for k, v in timing.items())
    rt = rec.primary.duration_s / total
    print(f"{label}: {n} samples, {nkf} keyframes, {iters} LM iterations, {total:.3f} s ({rt:.0f}x real time) [{parts}]")


def main() -> None:
    from footnav.data.simulate import simulate

    sim = simulate("track", n_imus=4, rate_hz=200.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=0)
    single = sim.with_streams(sim.streams[:1])
    # warm the numba caches
    GraphSmoother(compute_covariance=False).estimate(single.with_streams([single.primary.slice(0, 4000)]))
    print(f"simulated track: {sim.primary.duration_s:.0f} s at 200 Hz")
    bench("1 IMU, covariances", single)
    bench("1 IMU, no covariances", single, compute_covariance=False)
    bench("4 IMUs, covariances", sim, repeats=2)
    bench("4 IMUs, no covariances", sim, repeats=2, compute_covariance=False)
    real = Recording((five_minute_walk(),), metadata={"sensor_model": "3dm-gx3-25"})
    print("pyshoe-vicon trials concatenated:")
    bench("1 IMU, covariances", real)
    bench("1 IMU, no covariances", real, compute_covariance=False)


if __name__ == "__main__":
    main()
