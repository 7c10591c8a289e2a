"""Navigation with fused arrays (slow: whole simulated laps through the ZUPT EKF)."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.arrays.align import TimeAligner
from footnav.arrays.fusion import make_fusion
from footnav.data.simulate import SampleTiming, simulate


def _ekf():
    from footnav.detectors import make_detector
    from footnav.estimators import make_estimator

    return make_estimator("ekf", sensor_model="yei-3space", zaru=True, estimate_biases=True, timing="timestamps",
                          detector=make_detector("labels", label="truth"))


def _end_error(traj) -> float:
    return float(np.linalg.norm(traj.position[-1, :2] - traj.position[0, :2]))


@pytest.mark.slow
def test_weighting_protects_the_array_from_a_poor_unit():
    """Over five laps: the plain 4-unit average (one unit degraded) is worse than the
    3-unit average, the weighted 4-unit fusion is not (the thesis's finding and its fix)."""
    err = {k: [] for k in ("avg3", "avg4", "w4", "single")}
    for seed in range(5):
        rec = TimeAligner().fit_transform(simulate("track", 4, degraded=1, seed=seed,
                                                   timing=SampleTiming(rates_hz=(215.0, 240.0), drop_rates_hz=())))
        three = rec.with_streams(rec.streams[:3])
        err["single"].append(_end_error(_ekf().estimate(rec.with_streams(rec.streams[:1]))))
        err["avg3"].append(_end_error(_ekf().estimate(make_fusion("average").fuse(three))))
        err["avg4"].append(_end_error(_ekf().estimate(make_fusion("average").fuse(rec))))
        err["w4"].append(_end_error(_ekf().estimate(make_fusion("weighted").fuse(rec))))
    mean = {k: float(np.mean(v)) for k, v in err.items()}
    assert mean["avg4"] > mean["avg3"]
    assert mean["w4"] < mean["avg4"]
    assert mean["w4"] < mean["single"]
