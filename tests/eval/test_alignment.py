"""Alignment by a rotation about the vertical plus a translation."""

import numpy as np
import pytest

from footnav.errors import DataError
from footnav.eval.alignment import (
    YawTransform,
    align_first_distance,
    align_yaw_translation,
    first_index_beyond,
)


def _walk(n=400, seed=1):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0, 0.05, n))
    step = np.column_stack([np.cos(heading), np.sin(heading), rng.normal(0, 0.01, n)]) * 0.02
    return np.cumsum(step, axis=0)


def test_umeyama_recovers_a_known_yaw_and_translation():
    truth = _walk()
    T = YawTransform(yaw=0.7, translation=np.array([3.0, -2.0, 0.5]))
    est = T.apply(truth)  # est is truth moved; aligning est onto truth inverts T
    fit = align_yaw_translation(est, truth)
    assert fit.yaw == pytest.approx(-0.7, abs=1e-9)
    np.testing.assert_allclose(fit.apply(est), truth, atol=1e-9)


def test_umeyama_2d_input_and_no_reflection():
    truth = _walk()[:, :2]
    mirrored = truth * np.array([1.0, -1.0])
    fit = align_yaw_translation(mirrored, truth)
    # a proper rotation cannot undo a mirror image: a real residual remains
    assert np.sqrt(np.mean(np.sum((fit.apply(mirrored) - truth) ** 2, axis=1))) > 0.05
    assert np.allclose(np.linalg.det(fit.matrix), 1.0)


def test_umeyama_is_least_squares_against_a_brute_force_search():
    rng = np.random.default_rng(3)
    truth = _walk(200, seed=4)[:, :2]
    est = YawTransform(0.3, np.array([1.0, 2.0, 0.0])).apply(truth) + rng.normal(0, 0.05, truth.shape)
    fit = align_yaw_translation(est, truth)

    def cost(yaw):
        e = YawTransform(yaw, np.zeros(3)).apply(est)
        e = e - e.mean(axis=0) + truth.mean(axis=0)
        return np.sum((e - truth) ** 2)

    grid = np.linspace(-np.pi, np.pi, 20001)
    best = grid[np.argmin([cost(y) for y in grid])]
    assert fit.yaw == pytest.approx(best, abs=1e-3)


def test_first_distance_alignment_uses_the_estimates_first_sample_beyond_the_distance():
    # truth: 1 m along x, then along y. estimate: same, but drifting sideways after 1 m
    s = np.linspace(0, 1, 101)
    truth = np.concatenate([np.column_stack([s, 0 * s]), np.column_stack([1 + 0 * s[1:], s[1:]])])
    est = truth.copy()
    est[101:, 0] += np.linspace(0, 0.5, 100)
    turned = YawTransform(-1.2, np.array([5.0, 5.0, 0.0])).apply(est)
    idx = first_index_beyond(turned, 0.8)
    assert idx == 80
    fit = align_first_distance(turned, truth, 0.8)
    assert fit.yaw == pytest.approx(1.2, abs=1e-9)
    np.testing.assert_allclose(fit.apply(turned)[:101], truth[:101], atol=1e-9)


def test_first_distance_alignment_of_a_path_that_never_moves_is_a_translation():
    est = np.zeros((10, 3)) + 2.0
    truth = np.ones((10, 3))
    fit = align_first_distance(est, truth)
    assert fit.yaw == 0.0
    np.testing.assert_allclose(fit.apply(est), truth)


def test_alignment_rejects_mismatched_or_bad_input():
    with pytest.raises(DataError, match="samples"):
        align_yaw_translation(np.zeros((5, 3)), np.zeros((4, 3)))
    bad = np.zeros((5, 3))
    bad[2, 1] = np.nan
    with pytest.raises(DataError, match="sample 2"):
        align_yaw_translation(bad, np.zeros((5, 3)))
    with pytest.raises(DataError, match="N×2 or N×3"):
        align_yaw_translation(np.zeros(5), np.zeros(5))
