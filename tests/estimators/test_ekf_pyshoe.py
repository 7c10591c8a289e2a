"""The ZUPT EKF against the published pyshoe-vicon table (Wagstaff, Peretroukhin,
Kelly): each trial's optimal SHOE threshold ``G_shoe_opt``, W = 5 blocks, the
authors' filter settings (preset ``pyshoe``), scored with their error
(:func:`footnav.eval.metrics.pyshoe_error`) against ``trial_error[0]``."""

from __future__ import annotations

import glob

import numpy as np
import pytest

from footnav.estimators.ekf import ZuptEKF, ZuptEKFRTS
from footnav.eval.metrics import pyshoe_error
from tests.conftest import require_dataset

SUBSET = (0, 10, 20, 30)  # every 10th trial, the worst-matching one (0) included


def _trials():
    d = require_dataset("pyshoe-vicon")
    files = sorted(glob.glob(str(d / "*.mat")))
    if len(files) != 40:
        pytest.skip(f"expected the 40 pyshoe-vicon trials, found {len(files)}")
    return files


def _load(path):
    from footnav.data import load_recording

    return load_recording(path)


def _errors(rec, cls=ZuptEKF, **settings):
    th = settings.pop("threshold", rec.metadata["G_shoe_opt"])
    traj = cls.from_preset("pyshoe", detector__threshold=th, **settings).estimate(rec)
    return pyshoe_error(traj.position, rec.truth.position)


def test_reader_truth_shares_the_ins_handedness():
    """The strapdown's right-handed NED path matches the reader's truth by a
    rotation, not a mirror image (a mirrored truth gives errors of ~0.4 m here)."""
    rec = _load(_trials()[1])
    traj = ZuptEKF.from_preset("pyshoe", detector__threshold=rec.metadata["G_shoe_opt"]).estimate(rec)
    assert pyshoe_error(traj.position, rec.truth.position) < 0.03
    assert pyshoe_error(traj.position, rec.truth.position * np.array([1.0, -1.0, 1.0])) > 0.2


def test_subset_reproduces_published_errors_and_rts_improves():
    files = _trials()
    ours, theirs, smoothed = [], [], []
    for i in SUBSET:
        rec = _load(files[i])
        ours.append(_errors(rec))
        smoothed.append(_errors(rec, ZuptEKFRTS))
        theirs.append(rec.metadata["trial_error"][0])
    ours, theirs, smoothed = map(np.array, (ours, theirs, smoothed))
    # published errors of these trials: 0.032, 0.028, 0.123, 0.072 m (median 0.052)
    assert abs(np.median(ours) / np.median(theirs) - 1) < 0.15, (ours, theirs)
    assert np.all(np.abs(ours / theirs - 1) < 0.15), ours / theirs
    assert np.mean(smoothed) < np.mean(ours), (smoothed, ours)


def test_preset_matches_an_independent_rewrite_of_the_authors_filter():
    """The preset on the authors' own SHOE labels against a per-sample rewrite of
    their filter and error (tests/estimators/pyshoe_authors.py): same path to a
    few mm, same error to 1 %. Catches timing (their fixed T, not the median
    period: 7 % on trial 0), initialisation and alignment-index differences."""
    from footnav.detectors.labels import LabelDetector
    from tests.estimators.pyshoe_authors import authors_error, authors_filter

    rec = _load(_trials()[12])  # the shortest trial, 3424 samples
    s = rec.primary
    zv = rec.truth.zero_velocity["shoe_opt"]
    ref = authors_filter(s.accel, s.gyro, zv)
    ours = ZuptEKF.from_preset("pyshoe").set_params(detector=LabelDetector(label="shoe_opt")).estimate(rec)
    assert np.max(np.abs(ours.position - ref)) < 2e-3
    truth = rec.truth.position
    assert pyshoe_error(ours.position, truth) == pytest.approx(authors_error(ref, truth), rel=0.01)
    assert pyshoe_error(ref, truth) == pytest.approx(authors_error(ref, truth), rel=1e-9)


def test_backends_agree_on_a_real_trial():
    rec = _load(_trials()[12])  # the shortest trial, 3424 samples
    for cls, update in ((ZuptEKF, "pyshoe"), (ZuptEKFRTS, "exact")):
        est = cls.from_preset("pyshoe", detector__threshold=rec.metadata["G_shoe_opt"],
                              estimate_biases=True, zaru=True, position_update=update)
        a = est.estimate(rec)
        b = est.clone().set_params(backend="filterpy").estimate(rec)
        assert np.max(np.abs(a.position - b.position)) < 1e-8
        assert np.max(np.abs(a.position_cov - b.position_cov)) < 1e-12


def test_cli_run_writes_a_trajectory(tmp_path):
    from footnav.cli import main

    path = _trials()[12]
    out = tmp_path / "traj.csv"
    argv = ["run", path, "--estimator", "ekf-rts", "--preset", "pyshoe", "--detector", "shoe",
            "--threshold", "1.5e7", "--out", str(out)]
    assert main(argv) == 0
    rows = out.read_text().strip().splitlines()
    assert rows[0].startswith("t,x,y,z") and len(rows) == 3424 + 1
    assert main(argv) == 2  # exists, no --force


@pytest.mark.slow
def test_whole_table():
    """All 40 trials: median within 15 % of the authors' SHOE median; RTS lowers
    the median; a single fixed threshold is worse than per-trial tuning."""
    ours, theirs, smoothed, fixed = [], [], [], []
    for path in _trials():
        rec = _load(path)
        ours.append(_errors(rec))
        smoothed.append(_errors(rec, ZuptEKFRTS))
        fixed.append(_errors(rec, threshold=ZuptEKF.presets["pyshoe"]["detector__threshold"]))
        theirs.append(rec.metadata["trial_error"][0])
    ours, theirs, smoothed, fixed = map(np.array, (ours, theirs, smoothed, fixed))
    assert np.median(theirs) == pytest.approx(0.0495)
    assert abs(np.median(ours / theirs) - 1) < 0.02, np.round(ours / theirs, 3)
    ratio = ours / theirs  # published errors are rounded to 1 mm
    assert np.sum(np.abs(ratio - 1) < 0.10) >= 36, np.round(ratio, 3)
    assert np.all(np.abs(ratio - 1) < 0.2), np.round(ratio, 3)
    assert np.median(smoothed) < np.median(ours)
    assert np.median(fixed) > np.median(ours)
