"""The graph's joint trust-limit masks of a co-located array (footnav.estimators.graph.array)."""

from __future__ import annotations

import numpy as np

from footnav.estimators.graph.array import joint_masks
from footnav.estimators.graph.gyro_limit import axes_flagged


def _rot_z90() -> np.ndarray:
    # sensor -> body: sensor x is body y, sensor y is body -x
    return np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def test_a_member_flagged_on_its_x_axis_flags_the_rotated_members_y_axis():
    n = 20
    a = np.zeros((n, 3), bool)
    b = np.zeros((n, 3), bool)
    a[5, 0] = True   # member a (identity mounting) beyond the limit about body x
    b[12, 2] = True  # member b beyond the limit about its z (= body z)
    ja, jb = joint_masks([a, b], [np.eye(3), _rot_z90()])
    # body x is b's sensor -y: flagged on b's y axis; b's z is a's z
    assert jb[5].tolist() == [False, True, False] and ja[5].tolist() == [True, False, False]
    assert ja[12].tolist() == [False, False, True] and jb[12].tolist() == [False, False, True]
    assert np.count_nonzero(ja) == 2 and np.count_nonzero(jb) == 2


def test_joint_masks_give_the_or_of_the_members_interval_flags():
    """The mask form equals the interval-flag form (OR over samples commutes with
    OR over members), so loosening by joint masks is the interval rule it replaced."""
    rng = np.random.default_rng(4)
    masks = [rng.random((300, 3)) > 0.995 for _ in range(3)]
    kf = np.r_[0, np.sort(rng.choice(np.arange(1, 300), 25, replace=False)), 300]
    joint = joint_masks(masks, [np.eye(3)] * 3)
    want = np.logical_or.reduce([axes_flagged(m, kf) for m in masks])
    for j in joint:
        assert np.array_equal(axes_flagged(j, kf), want)


def test_no_limit_leaves_the_masks_alone():
    assert joint_masks([None, None], [np.eye(3), np.eye(3)]) == [None, None]
