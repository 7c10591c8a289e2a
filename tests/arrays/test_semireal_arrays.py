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


@pytest.mark.parametrize("seed", [0, 1])
def test_four_semireal_units_beat_a_single_good_unit_on_real_motion(short_trial, seed):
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
    assert g4 < 0.95 * single  # the array gains on real foot dynamics
    assert g4 < 1.1 * g3  # the poor unit does not spoil it
    single_ekf = np.median([ekf(arr.with_streams([s])) for s in good.streams])
    assert ekf(make_fusion("weighted").fuse(arr)) < 0.95 * single_ekf
