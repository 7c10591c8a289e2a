"""Stance scoring: known answers, interval references and real labels."""

from __future__ import annotations

import glob

import numpy as np
import pytest

from footnav.detectors import make_detector
from footnav.detectors.evaluation import match_intervals, score_stance
from footnav.errors import DataError
from tests.conftest import require_dataset


def _flags(n, runs):
    f = np.zeros(n, bool)
    for a, b in runs:
        f[a:b] = True
    return f


def test_known_answer():
    ref = _flags(100, [(10, 30), (50, 70), (85, 95)])
    det = _flags(100, [(12, 30), (48, 66), (75, 78)])  # late onset, early onset+offset, one false, one missed
    s = score_stance(det, ref, rate_hz=100.0)
    tp = 18 + 16
    assert s.precision == pytest.approx(tp / (18 + 18 + 3))
    assert s.recall == pytest.approx(tp / 50)
    assert s.f1 == pytest.approx(2 * tp / (2 * tp + 5 + 16))
    assert (s.n_reference, s.n_detected, s.n_matched, s.n_missed, s.n_false) == (3, 3, 2, 1, 1)
    assert s.onset_error_mean_s == pytest.approx((2 - 2) / 2 / 100)
    assert s.onset_error_mad_s == pytest.approx(0.02)
    assert s.offset_error_mean_s == pytest.approx((0 - 4) / 2 / 100)


def test_interval_reference_equals_flag_reference_and_perfect_score():
    ref = _flags(60, [(5, 15), (30, 41)])
    iv = np.array([[5, 15], [30, 41]])
    a = score_stance(ref, ref, 50.0)
    b = score_stance(ref, iv, 50.0)
    assert a == b
    assert a.precision == a.recall == a.f1 == 1.0 and a.onset_error_mad_s == 0.0
    assert list(match_intervals(iv, iv)) == [0, 1]
    with pytest.raises(DataError):
        score_stance(ref, np.array([[5, 70]]), 50.0)
    with pytest.raises(DataError):
        score_stance(ref, ref[:-1], 50.0)


def test_merge_gaps_closes_only_short_interior_gaps():
    from footnav.detectors.evaluation import merge_gaps

    f = _flags(30, [(0, 5), (7, 12), (20, 25)])
    assert np.array_equal(merge_gaps(f, 2), _flags(30, [(0, 12), (20, 25)]))
    assert np.array_equal(merge_gaps(~_flags(30, [(0, 2)]), 5), ~_flags(30, [(0, 2)]))  # leading gap kept


@pytest.mark.parametrize("trial", [5, 20])
def test_shoe_against_vicon_labels(trial):
    """SHOE (pyshoe block mode) at each trial's optimal threshold against the
    VICON-derived labels, gaps under 0.1 s merged: on these walking trials the two
    agree on most samples and events, and stance timing to within 0.1 s on average."""
    from footnav.data import load_recording

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(sorted(glob.glob(str(d / "*.mat")))[trial])
    vicon = rec.truth.zero_velocity["vicon_opt"]
    det = make_detector("shoe", threshold=rec.metadata["G_shoe_opt"], mode="block")
    s = score_stance(det.detect(rec.primary), vicon, 200.0, merge_gap_s=0.1)
    assert s.f1 > 0.8 and s.precision > 0.75 and s.recall > 0.75
    assert s.n_matched >= 0.9 * s.n_reference and s.n_false <= 2
    assert abs(s.onset_error_mean_s) < 0.1 and abs(s.offset_error_mean_s) < 0.1
    # a detector that flags everything: recall 1, precision = stance fraction
    everything = score_stance(np.ones_like(vicon), vicon, 200.0)
    assert everything.recall == 1.0 and everything.precision == pytest.approx(vicon.mean())
