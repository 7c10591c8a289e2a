"""Cost of the Python yaw CustomFactor against built-in factors.

Run: python benchmarks/bench_factors.py

Prints (1) the time per linearisation (error + Jacobian) and per error evaluation
of one factor, and for one yaw factor per stance keyframe of a 5-minute walk
(≈ 1 stance per second per foot → 300) on a graph holding only those keys;
(2) Levenberg-Marquardt on a graph the size of a 5-minute walk's (11 000 poses)
with 300 yaw measurements as CustomFactors or as the built-in
``make_yaw_prior`` — inside an optimiser the CustomFactor callback receives a copy
of the whole Values, so its cost grows with the graph; (3) the graph smoother end
to end on a simulated 5-minute walk without and with its heading factors.
"""

from __future__ import annotations

import math
import time

import gtsam
import numpy as np

from footnav.factors.yaw import make_yaw_factor, make_yaw_prior
from footnav.rotations import euler_to_quat, quat_to_matrix

STANCES_5_MIN = 300
LM_LINEARISATIONS = 10


def _best(fn, repeat: int = 5, number: int = 2000) -> float:
    """Best-of-``repeat`` seconds per call."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main() -> None:
    rng = np.random.default_rng(0)
    k = STANCES_5_MIN
    values = gtsam.Values()
    yaw_graph = gtsam.NonlinearFactorGraph()
    prior_graph = gtsam.NonlinearFactorGraph()
    sig6 = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e3, 1e3, 0.05, 1e3, 1e3, 1e3]))
    for i in range(k):
        key = gtsam.symbol("x", i)
        R = quat_to_matrix(euler_to_quat(rng.uniform(-0.4, 0.4), rng.uniform(-0.7, 0.7), rng.uniform(-3, 3)))
        pose = gtsam.Pose3(gtsam.Rot3(R), rng.normal(0, 10, 3))
        values.insert(key, pose)
        yaw_graph.add(make_yaw_factor(key, rng.uniform(-3, 3), 0.05, robust="huber"))
        prior_graph.add(gtsam.PriorFactorPose3(key, pose, sig6))

    one_yaw = yaw_graph.at(0)
    one_prior = prior_graph.at(0)
    t_yaw_lin = _best(lambda: one_yaw.linearize(values))
    t_prior_lin = _best(lambda: one_prior.linearize(values))
    t_yaw_err = _best(lambda: one_yaw.error(values))
    t_prior_err = _best(lambda: one_prior.error(values))
    t_graph_yaw = _best(lambda: yaw_graph.linearize(values), number=20)
    t_graph_prior = _best(lambda: prior_graph.linearize(values), number=20)

    print("one factor on one Pose3 key (best of 5):")
    print(f"  linearise  yaw CustomFactor {t_yaw_lin * 1e6:8.2f} µs   PriorFactorPose3 {t_prior_lin * 1e6:8.2f} µs   ratio {t_yaw_lin / t_prior_lin:5.1f}×")
    print(f"  error      yaw CustomFactor {t_yaw_err * 1e6:8.2f} µs   PriorFactorPose3 {t_prior_err * 1e6:8.2f} µs   ratio {t_yaw_err / t_prior_err:5.1f}×")
    print(f"{k} stance keyframes (a 5-min walk), one factor each:")
    print(f"  graph.linearize  yaw {t_graph_yaw * 1e3:7.3f} ms   prior {t_graph_prior * 1e3:7.3f} ms")
    print(
        f"  per LM solve (~{LM_LINEARISATIONS} linearisations, plus ~2 error passes each): "
        f"yaw ≈ {LM_LINEARISATIONS * (t_graph_yaw + 2 * k * t_yaw_err) * 1e3:6.1f} ms, "
        f"prior ≈ {LM_LINEARISATIONS * (t_graph_prior + 2 * k * t_prior_err) * 1e3:6.1f} ms"
    )


def in_large_graph(n_poses: int = 11000, n_yaw: int = STANCES_5_MIN) -> None:
    """Inside an optimiser the CustomFactor callback gets a copy of the whole
    ``Values``: its cost grows with the graph. A chain of ``n_poses`` Pose3 (the
    size of a 5-minute walk's graph) with odometry, and ``n_yaw`` yaw measurements
    as CustomFactors or as the built-in :func:`make_yaw_prior`."""
    rng = np.random.default_rng(1)
    truth = [gtsam.Pose3()]
    for _ in range(n_poses - 1):
        d = gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(0, 0.02, 3)), rng.normal(0, 0.1, 3))
        truth.append(truth[-1].compose(d))
    odo = gtsam.noiseModel.Isotropic.Sigma(6, 0.01)
    base = gtsam.NonlinearFactorGraph()
    base.add(gtsam.PriorFactorPose3(0, truth[0], gtsam.noiseModel.Isotropic.Sigma(6, 1e-3)))
    for i in range(n_poses - 1):
        base.add(gtsam.BetweenFactorPose3(i, i + 1, truth[i].between(truth[i + 1]), odo))
    init = gtsam.Values()
    for i, p in enumerate(truth):
        init.insert(i, p.retract(rng.normal(0, 0.01, 6)))
    where = np.linspace(1, n_poses - 1, n_yaw).astype(int)
    print(f"LM on a {n_poses}-pose chain with {n_yaw} yaw measurements (one run each):")
    for label in ("none", "CustomFactor", "make_yaw_prior"):
        g = base.clone()
        for i in where:
            R = truth[i].rotation().matrix()
            yaw = math.atan2(R[1, 0], R[0, 0])
            if label == "CustomFactor":
                g.add(make_yaw_factor(int(i), yaw, 0.05, robust="huber"))
            elif label == "make_yaw_prior":
                g.add(make_yaw_prior(int(i), yaw, 0.05, init.atPose3(int(i)), robust="huber"))
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(3)
        t0 = time.perf_counter()
        opt = gtsam.LevenbergMarquardtOptimizer(g, init, params)
        opt.optimize()
        dt = time.perf_counter() - t0
        print(f"  {label:15s} {dt:7.3f} s for {opt.iterations()} LM iterations ({dt / max(opt.iterations(), 1):.3f} s per iteration)")


def in_smoother() -> None:
    """End to end: the graph smoother on a simulated 5-minute walk, without and with
    the heading factor (one per gate-accepted stance)."""
    try:
        from footnav.data.simulate import simulate
        from footnav.estimators.graph import GraphSmoother
    except ImportError as exc:  # the smoother or simulator is not there yet
        print(f"(smoother comparison skipped: {exc})")
        return
    rec = simulate("track", seed=1)
    s = rec.primary
    print(f"graph smoother on a simulated {s.duration_s:.0f} s walk at {s.measured_rate_hz:.0f} Hz (best of 3):")
    for use in (False, True):
        best = None
        for _ in range(3):
            est = GraphSmoother(compute_covariance=False, use_magnetometer=use)
            t0 = time.perf_counter()
            est.estimate(rec)
            total = time.perf_counter() - t0
            if best is None or total < best[0]:
                best = (total, dict(est.timing_), getattr(est, "heading_factors_", 0), getattr(est, "iterations_", -1))
        total, timing, nfac, iters = best
        parts = ", ".join(f"{k} {v:.3f}" for k, v in timing.items())
        print(f"  use_magnetometer={use!s:5}  total {total:.3f} s  ({parts}; {nfac} yaw factors, {iters} LM iterations)")


if __name__ == "__main__":
    main()
    in_large_graph()
    in_smoother()
