"""Cost of the Python yaw CustomFactor against a built-in PriorFactorPose3.

Run: python benchmarks/bench_factors.py

Prints the time per linearisation (error + Jacobian) of one factor, per error
evaluation, and for a graph with one yaw factor per stance keyframe of a 5-minute
walk (≈ 1 stance per second per foot → 300), per linearisation of the whole set
and for a typical Levenberg-Marquardt solve (≈ 10 linearisations).
"""

from __future__ import annotations

import time

import gtsam
import numpy as np

from footnav.factors.yaw import make_yaw_factor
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


if __name__ == "__main__":
    main()
