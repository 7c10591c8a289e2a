"""The graph's looser rotation model beyond the gyro trust limit
(footnav.estimators.graph.gyro_limit): known answers, the setting, and pyshoe-vicon."""

from __future__ import annotations

import numpy as np

from footnav.detectors.stance_pipeline import StancePipeline
from footnav.estimators.graph import GraphSmoother
from footnav.estimators.graph import builder
from footnav.estimators.graph.gyro_limit import axes_beyond, loosen_beyond_limit
from tests.conftest import require_dataset


def _gyro():
    g = np.zeros((12, 3))
    g[2, 1] = -9.5  # interval 0 (samples 0-3), y
    g[5, 0] = 9.1  # interval 1 (samples 4-7), x ...
    g[6, 1] = 9.2  # ... and y
    g[9, 2] = 8.9  # below the limit
    return g


def test_axes_beyond_known_answer():
    kf = np.array([0, 4, 8, 12])
    axes = axes_beyond(_gyro(), kf, 9.0)
    np.testing.assert_array_equal(axes, [[False, True, False], [True, True, False], [False, False, False]])
    assert not axes_beyond(_gyro(), kf, 10.0).any()


def test_only_the_flagged_intervals_are_redone_with_their_axes_scaled():
    calls = []
    pims = ["a", "b", "c"]
    n = loosen_beyond_limit(pims, _gyro(), np.array([0, 4, 8, 12]), 9.0, 50.0,
                            lambda scale, i: calls.append((i, tuple(scale))) or f"loose{i}")
    assert n == 2 and pims == ["loose0", "loose1", "c"]
    assert calls == [(0, (1.0, 50.0, 1.0)), (1, (50.0, 50.0, 1.0))]


def test_preintegration_params_scale_the_gyro_density_per_axis():
    noise = builder.ImuNoise(gyro_density=1e-3, accel_density=0.03, gyro_bias_rw=1e-5, accel_bias_rw=1e-4,
                             gyro_bias_sigma=1e-3, accel_bias_sigma=0.01)
    p = builder.preintegration_params(noise, 9.81, None, False, gyro_axis_scale=[1.0, 50.0, 1.0])
    np.testing.assert_allclose(np.diag(p.getGyroscopeCovariance()), np.array([1.0, 2500.0, 1.0]) * 1e-6)
    np.testing.assert_allclose(np.diag(builder.preintegration_params(noise, 9.81, None, False).getGyroscopeCovariance()),
                               np.full(3, 1e-6))


def _pyshoe_style(rec, **settings):
    from footnav.eval.metrics import estimate_at_truth, pyshoe_error

    est = GraphSmoother(compute_covariance=False, **settings)
    _, e, g = estimate_at_truth(est.estimate(rec), rec.truth)
    n = est.loosened_intervals_
    assert (f"gyro trust limit: {n} IMU factor(s)" in " ".join(est.notes())) == (n > 0)
    return pyshoe_error(e, g), n


def test_pyshoe_trial_beyond_the_limit_gets_its_heading_back_and_one_within_is_untouched():
    """2017-11-27-11-13-10: 34 x and 10 z samples beyond 9 rad/s; the early heading
    was 6.1° off the whole path's and the pyshoe-style error 0.093 m (0.045 m with
    the limit). 2018-02-09-11-16-53 (a shuffle, peaks near 2 rad/s) is unchanged."""
    from footnav.data import load_recording

    root = require_dataset("pyshoe-vicon")
    rec = load_recording(root / "2017-11-27-11-13-10.mat")
    with_limit, n = _pyshoe_style(rec)
    without, n0 = _pyshoe_style(rec, stance=StancePipeline(trust_limit=None))
    assert n > 0 and n0 == 0
    assert with_limit < 0.6 * without, (with_limit, without)
    calm = load_recording(root / "2018-02-09-11-16-53.mat")
    a, n = _pyshoe_style(calm)
    assert n == 0 and a == _pyshoe_style(calm, stance=StancePipeline(trust_limit=None))[0]
