"""Every registered estimator and detector passes the contract of tests/contract.py."""

from __future__ import annotations

import pytest

from footnav.registry import DETECTORS, ESTIMATORS
from tests.contract import DetectorContract, EstimatorContract


class TestPNS(EstimatorContract):
    name = "pns"
    bad_settings = [{"k_d": -1.0}, {"cf_metric": "nope"}, {"detector": 3.0}]


class TestEKF(EstimatorContract):
    name = "ekf"
    bad_settings = [{"zupt_sigma": -1.0}, {"timing": "nope"}, {"backend": "nope"}]


class TestEKFRTS(EstimatorContract):
    name = "ekf-rts"
    bad_settings = [{"zupt_sigma": -1.0}, {"max_segment": -1}]


class TestGraph(EstimatorContract):
    name = "graph"
    bad_settings = [{"zupt_sigma": -1.0}, {"mode": "nope"}, {"sensor": "nope"}]

    @pytest.fixture(autouse=True)
    def _gtsam(self):
        pytest.importorskip("gtsam")


class TestSHOE(DetectorContract):
    name = "shoe"
    bad_settings = [{"threshold": -1.0}, {"window": 0}, {"mode": "nope"}]


class TestAdaptiveSHOE(DetectorContract):
    name = "shoe-adaptive"
    bad_settings = [{"threshold": -1.0}, {"snap": 2.0}]


class TestARED(DetectorContract):
    name = "ared"
    bad_settings = [{"threshold": 0.0}, {"window": 0}]


class TestAMVD(DetectorContract):
    name = "amvd"
    bad_settings = [{"threshold": -1.0}]


class TestMBGTD(DetectorContract):
    name = "mbgtd"
    bad_settings = [{"threshold": -1.0}]


class TestAngularRate(DetectorContract):
    name = "angular-rate"
    bad_settings = [{"threshold": -1.0}, {"metric": "nope"}, {"n_consecutive": 0}]


class TestLabels(DetectorContract):
    name = "labels"
    bad_settings = [{"threshold": 0.0}, {"threshold": 1.5}, {"label": ""}, {"label": 3}]

    def make(self, **params):
        return super().make(label="truth", **params)


def test_every_registered_estimator_and_detector_has_a_contract_test():
    covered = {c.name for c in globals().values() if isinstance(c, type) and issubclass(c, EstimatorContract | DetectorContract)
               and hasattr(c, "name")}
    assert set(ESTIMATORS) | set(DETECTORS) <= covered
