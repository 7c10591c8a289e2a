"""The semi-real array benchmark in small (benchmarks/semireal_arrays.py does all 40
pyshoe-vicon trials): one 20-s real trial made into four co-located units."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.arrays.align import TimeAligner, slice_truth
from footnav.arrays.fusion import make_fusion
from footnav.data.simulate.semireal import semireal_array
from footnav.estimators import make_estimator
from footnav.eval.metrics import ate_horizontal, estimate_at_truth
from tests.conftest import require_dataset


def _ate(traj, rec):
    _, est, true = estimate_at_truth(traj, rec.truth)
    return ate_horizontal(est, true)


@pytest.fixture(scope="module")
def short_trial():
    from footnav.data import load_recording

    rec = load_recording(require_dataset("pyshoe-vicon") / "2017-11-22-11-49-03.mat")
    n = 4000  # 20 s
    return dataclasses.replace(rec.with_streams([rec.primary.slice(0, n)]),
                               truth=slice_truth(rec.truth, 0, n, rec.primary.n_samples))


GRAPH_RATIOS: dict[int, float] = {}


@pytest.mark.parametrize("seed", [0, 1])
def test_four_semireal_units_beat_a_single_good_unit_on_real_motion(short_trial, seed):
    """Per seed the array is no worse than its median good unit; over the two seeds
    it gains (on one 20-s trial the three good units' own draws decide a lot: their
    ATEs are 0.040-0.077 m on seed 0, 0.043-0.048 m on seed 1)."""
    arr = TimeAligner().fit_transform(semireal_array(short_trial, 4, seed=seed))
    head, tail = arr.metadata["alignment"]["trimmed_samples"]
    assert 52 <= head <= 53 and 91 <= tail <= 92  # the common window of offsets -52 / +91 (± drift)

    def graph(r):
        return _ate(make_estimator("graph", compute_covariance=False).estimate(r), r)

    def ekf(r):
        return _ate(make_estimator("ekf").estimate(r), r)

    good = arr.with_streams(arr.streams[:3])
    single = np.median([graph(arr.with_streams([s])) for s in good.streams])
    g3, g4 = graph(good), graph(arr)
    assert g4 < single  # the array does not lose to its median good unit
    GRAPH_RATIOS[seed] = g4 / single
    if len(GRAPH_RATIOS) == 2:  # both seeds: the array gains on real foot dynamics
        assert np.mean(list(GRAPH_RATIOS.values())) < 0.85
    assert g4 < 1.1 * g3  # the poor unit does not spoil it
    single_ekf = np.median([ekf(arr.with_streams([s])) for s in good.streams])
    assert ekf(make_fusion("weighted").fuse(arr)) < 0.95 * single_ekf


@pytest.mark.parametrize("seed", [0, 1])
def test_fused_array_recovers_the_members_mean_gyro_bias(short_trial, seed):
    """The units' 0.01 rad/s turn-on gyro biases are 20x the 3DM-GX3 prior the
    recording names; the array's members show their spread, so the fused IMU's
    prior is loosened to it and its bias is estimated (with the sensor prior alone
    the estimate stayed near zero: errors 0.79 and 0.54 of the true bias)."""
    arr = TimeAligner().fit_transform(semireal_array(short_trial, 4, seed=seed))
    good = arr.with_streams(arr.streams[:3])
    est = make_estimator("graph", compute_covariance=False)
    traj = est.estimate(good)
    w = est.array_fusion_["weights"][:, 0]
    truth = sum(wi * np.asarray(arr.truth.extras[f"true_gyro_bias/{s.name}"]).mean(axis=0)
                for wi, s in zip(w, good.streams))
    err = np.linalg.norm(traj.extras["gyro_bias/fused"].mean(axis=0) - truth)
    assert err < 0.35 * np.linalg.norm(truth)
