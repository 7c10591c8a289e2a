"""LabelDetector replays a recording's stance labels."""

from __future__ import annotations

import glob

import numpy as np
import pytest

from footnav.data.model import GroundTruth
from footnav.detectors import make_detector
from footnav.detectors.labels import LabelDetector
from footnav.errors import ConfigError, DataError
from tests.conftest import require_dataset


def test_prepare_binds_labels_and_leaves_the_original_unbound(static_recording):
    det = LabelDetector(label="truth")
    bound = det.prepare(static_recording)
    assert bound.detect(static_recording.primary).all()
    assert np.all(bound.statistic(static_recording.primary) == 0.0)
    with pytest.raises(ConfigError, match="prepare"):
        det.detect(static_recording.primary)


def test_missing_label_and_length_mismatch(static_recording):
    with pytest.raises(ConfigError, match="available: truth"):
        LabelDetector(label="vicon_opt").prepare(static_recording)
    import dataclasses

    rec = dataclasses.replace(static_recording, truth=GroundTruth(zero_velocity={"truth": np.ones(10, bool)}))
    bound = LabelDetector(label="truth").prepare(rec)
    with pytest.raises(DataError, match="10 samples"):
        bound.detect(rec.primary)


def test_pyshoe_vicon_labels_drive_the_ekf():
    from footnav.data import load_recording
    from footnav.estimators.ekf import ZuptEKF

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(sorted(glob.glob(str(d / "*.mat")))[1])
    det = make_detector("labels", label="vicon_opt")
    traj = ZuptEKF.from_preset("pyshoe").set_params(detector=det).estimate(rec)
    assert np.array_equal(traj.stance, rec.truth.zero_velocity["vicon_opt"])
