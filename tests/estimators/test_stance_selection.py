"""Held-out stance selection as a wrapper around any estimator (GridSearchCV-like):
around the EKF, around the graph, and the graph's opt-in setting giving the
wrapper's answer exactly."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.detectors.labels import GivenStance
from footnav.detectors.stance_pipeline import StancePipeline
from footnav.errors import ConfigError
from footnav.estimators.base import Estimator
from footnav.estimators.ekf import ZuptEKF
from footnav.estimators.graph import GraphSmoother
from footnav.estimators.stance_selection import HeldOutStanceSelection
from footnav.rotations import euler_to_quat
from tests.estimators.graph_synthetic import FalseStance, array_recording

KW = {"gravity": 9.80665, "backend": "standard", "compute_covariance": False}


@pytest.fixture(scope="module")
def walk():
    rec, _ = array_recording([euler_to_quat(0.0, 0.0, 0.0)], [[0.002, -0.001, 0.001]], [[0.02, 0.01, -0.02]],
                             seed=3, n_steps=12)
    return rec


class _FalseStanceWithStatistic(FalseStance):
    """FalseStance with the statistic the EKF plots (0 in stance, 1 elsewhere)."""

    def prepare(self, recording):
        bound = _FalseStanceWithStatistic()
        bound._flags = FalseStance.prepare(self, recording)._flags
        return bound

    def statistic(self, stream):
        return (~self.detect(stream)).astype(float)


def _rmse(traj, rec):
    true = rec.truth.position - rec.truth.position[0]
    return float(np.sqrt(np.mean(np.sum((traj.position - true) ** 2, axis=1))))


def test_it_is_an_estimator_and_checks_what_it_wraps(walk):
    sel = HeldOutStanceSelection(estimator=ZuptEKF())
    assert isinstance(sel, Estimator)
    assert sel.get_params()["estimator"]["name"] == "ekf"
    with pytest.raises(ConfigError, match="estimator must be"):
        HeldOutStanceSelection(estimator="ekf")
    with pytest.raises(ConfigError, match="no estimator"):
        HeldOutStanceSelection().estimate(walk)
    clone = sel.clone()
    assert clone.estimator is not sel.estimator and clone.get_params() == sel.get_params()


def test_the_ekf_wrapped_gets_its_false_stances_replaced(walk):
    """The EKF has no rejection: stances flagged on a moving foot pull its
    velocity to zero mid-swing. Wrapped, a SHOE candidate is chosen, handed to the
    EKF through a GivenStance detector, and the path is closer to the truth."""
    ekf = ZuptEKF(detector=_FalseStanceWithStatistic())
    plain = ekf.clone().estimate(walk)
    sel = HeldOutStanceSelection(estimator=ekf)
    chosen = sel.estimate(walk)
    assert sel.chosen_ > 0 and sel.threshold_ is not None
    assert isinstance(sel.estimator_.detector, GivenStance)
    assert np.array_equal(chosen.stance, sel.stance_)
    assert _rmse(chosen, walk) < 0.5 * _rmse(plain, walk), (_rmse(chosen, walk), _rmse(plain, walk))
    assert isinstance(ekf.detector, _FalseStanceWithStatistic)  # the wrapped estimator is not changed
    assert any("stance selection: SHOE" in n for n in sel.notes())


def test_the_graphs_setting_is_the_wrapper_around_the_graph(walk):
    pipe = StancePipeline(detector=FalseStance(), gap_fill=0.0, rejection=None)
    by_setting = GraphSmoother(stance=pipe, stance_selection=True, **KW)
    a = by_setting.estimate(walk)
    wrapper = HeldOutStanceSelection(estimator=GraphSmoother(stance=pipe.clone(), **KW))
    b = wrapper.estimate(walk)
    assert by_setting.stance_selection.chosen_ == wrapper.chosen_ > 0
    np.testing.assert_array_equal(by_setting.stance_selection.scores_, wrapper.scores_)
    for key in ("position", "velocity", "attitude", "stance"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    # the graph reports its own settings, and what the selected run did
    assert a.settings["stance_selection"]["name"] == "held-out-stance"
    assert by_setting.keyframes_.n == wrapper.estimator_.keyframes_.n and "stance selection" in by_setting.timing_
