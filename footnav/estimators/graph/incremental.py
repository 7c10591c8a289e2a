"""Incremental (online) solving of the smoother's graph with ISAM2.

The batch graph is replayed keyframe by keyframe: at step k, every factor whose
newest keyframe is k is added together with keyframe k's variables (initialised
from ZUPT-reset dead reckoning) and ISAM2 updates its Bayes tree. The estimate after
step k is what an online system would know at keyframe k; the returned values are
those after the last step (equal to the batch solution up to relinearisation).
"""

from __future__ import annotations

import gtsam
import numpy as np

from footnav.errors import EstimationError


def _keyframe_of(key: int) -> int:
    sym = gtsam.Symbol(key)
    idx = sym.index()
    if chr(sym.chr()) == "b":
        idx &= 0xFFFFFFFF
    return int(idx)


def solve_incremental(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, n_keyframes: int, n_imus: int,
                      relinearize_threshold: float = 0.01, final_updates: int = 2) -> gtsam.Values:
    """ISAM2 over ``graph`` fed in keyframe order; returns the final estimate."""
    buckets: list[list[int]] = [[] for _ in range(n_keyframes)]
    for i in range(graph.size()):
        f = graph.at(i)
        if f is None:
            continue
        newest = max(_keyframe_of(k) for k in f.keys())
        buckets[newest].append(i)
    keys_by_kf: list[list[int]] = [[] for _ in range(n_keyframes)]
    for key in values.keys():
        keys_by_kf[_keyframe_of(key)].append(key)
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(relinearize_threshold)
    params.relinearizeSkip = 1
    isam = gtsam.ISAM2(params)
    try:
        for k in range(n_keyframes):
            new_f = gtsam.NonlinearFactorGraph()
            for i in buckets[k]:
                new_f.add(graph.at(i))
            new_v = gtsam.Values()
            for key in keys_by_kf[k]:
                _copy_value(new_v, values, key)
            isam.update(new_f, new_v)
        for _ in range(final_updates):
            isam.update()
        return isam.calculateEstimate()
    except RuntimeError as exc:
        raise EstimationError(
            f"graph: the incremental (ISAM2) solve failed ({str(exc).splitlines()[0][:160]}); "
            "likely a keyframe without enough constraints (no stance yet, or a too small integration covariance)"
        ) from None


def _copy_value(dst: gtsam.Values, src: gtsam.Values, key: int) -> None:
    c = chr(gtsam.Symbol(key).chr())
    if c == "x":
        dst.insert(key, src.atPose3(key))
    elif c == "v":
        dst.insert(key, np.asarray(src.atVector(key)))
    else:
        dst.insert(key, src.atConstantBias(key))
