"""The graph smoother's stance selection by held-out stance prediction."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.model import intervals
from footnav.detectors.labels import GivenStance, LabelDetector
from footnav.errors import ConfigError, DataError
from footnav.estimators.graph import GraphSmoother
from footnav.detectors.stance_pipeline import StancePipeline
from footnav.estimators.stance_selection import HeldOutStanceSelection
from footnav.rotations import euler_to_quat
from tests.conftest import require_dataset
from tests.estimators.graph_synthetic import FalseStance, array_recording

KW = {"gravity": 9.80665, "backend": "standard", "compute_covariance": False}


def _pipe(detector, **kw) -> StancePipeline:
    return StancePipeline(detector=detector, gap_fill=0.0, **kw)


@pytest.fixture(scope="module")
def walk():
    rec, _ = array_recording([euler_to_quat(0.0, 0.0, 0.0)], [[0.002, -0.001, 0.001]], [[0.02, 0.01, -0.02]],
                             seed=3, n_steps=12)
    return rec


def _rmse(traj, rec):
    true = rec.truth.position - rec.truth.position[0]
    return float(np.sqrt(np.mean(np.sum((traj.position - true) ** 2, axis=1))))


def test_settings_are_checked():
    for bad in ({"switch_ratio": 0.0}, {"switch_ratio": 1.5}, {"folds": 1}, {"folds": 2.5},
                {"log10_low": 9.0, "log10_high": 8.0}, {"log10_step": 0.0}, {"min_swing": -1.0},
                {"min_stance_ratio": 1.5}):
        with pytest.raises(ConfigError):
            HeldOutStanceSelection(**bad)
    with pytest.raises(ConfigError, match="stance_selection takes"):
        GraphSmoother(stance_selection={"fold": 3})
    with pytest.raises(ConfigError, match="stance_selection must be"):
        GraphSmoother(stance_selection="yes")
    assert GraphSmoother(stance_selection={"folds": 3}).stance_selection.folds == 3
    assert isinstance(GraphSmoother().set_params(stance_selection=True).stance_selection, HeldOutStanceSelection)
    assert GraphSmoother().stance_selection is None
    thr = HeldOutStanceSelection(log10_low=6.0, log10_high=7.0, log10_step=0.5).thresholds()
    assert np.allclose(thr, [1e6, 10**6.5, 1e7])


def test_given_stance_replays_its_flags_and_checks_their_length(walk):
    flags = walk.truth.zero_velocity["truth"]
    det = GivenStance.of(flags)
    assert np.array_equal(det.detect(walk.primary), flags)
    assert "_flags" not in det.get_params()
    with pytest.raises(DataError, match="samples"):
        GivenStance.of(flags[:-5]).detect(walk.primary)
    with pytest.raises(ConfigError, match="GivenStance.of"):
        GivenStance().detect(walk.primary)
    # the smoother run on replayed flags is the smoother run on the labels themselves
    a = GraphSmoother(stance=_pipe(GivenStance.of(flags)), **KW).estimate(walk)
    b = GraphSmoother(stance=_pipe(LabelDetector(label="truth")), **KW).estimate(walk)
    assert np.allclose(a.position, b.position)


def test_false_stances_lose_to_a_shoe_candidate(walk):
    """A detector with a false stance in every 3rd swing and no ZUPT rejection: the
    walk is badly bent; held-out prediction prefers a SHOE candidate (the false
    stances contradict the IMU, so the probes are found moving) and the error
    falls by more than half."""
    plain = GraphSmoother(stance=_pipe(FalseStance(), rejection=None), **KW)
    chosen = GraphSmoother(stance=_pipe(FalseStance(), rejection=None), stance_selection=True, **KW)
    e_plain, e_chosen = _rmse(plain.estimate(walk), walk), _rmse(chosen.estimate(walk), walk)
    sel = chosen.stance_selection
    assert sel.chosen_ > 0 and sel.threshold_ == sel.thresholds_[sel.chosen_ - 1]
    assert sel.scores_[sel.chosen_] < sel.switch_ratio * sel.scores_[0]
    assert e_chosen < 0.5 * e_plain, (e_chosen, e_plain)
    assert "stance selection" in chosen.timing_
    assert chosen.notes() == [sel.describe()] and "replaces the detector's flags" in sel.describe()
    assert plain.notes() == []


def test_true_stances_are_kept(walk):
    """On the true stance flags no candidate predicts the held-out stances much
    better, so the detector's flags and the trajectory are unchanged."""
    plain = GraphSmoother(stance=_pipe(LabelDetector(label="truth")), **KW).estimate(walk)
    est = GraphSmoother(stance=_pipe(LabelDetector(label="truth")), stance_selection=True, **KW)
    kept = est.estimate(walk)
    assert est.stance_selection.chosen_ == 0 and est.stance_selection.threshold_ is None
    assert "kept the detector's flags" in est.notes()[0]
    scores = est.stance_selection.scores_
    # SHOE at a stance-level threshold finds the same stances and scores the same
    assert np.isfinite(scores[0]) and abs(scores[1] / scores[0] - 1) < 0.1, scores
    assert np.array_equal(kept.stance, plain.stance)
    assert np.allclose(kept.position, plain.position)


def test_a_candidate_with_too_few_stances_is_not_smoothed(walk):
    """A threshold below every stance's statistic finds no stance at all: the
    candidate scores inf without a smoothing and the detector's flags stay."""
    sel = HeldOutStanceSelection(log10_low=-3.0, log10_high=-3.0)
    est = GraphSmoother(stance=_pipe(LabelDetector(label="truth")), stance_selection=sel, **KW)
    est.estimate(walk)
    assert len(sel.scores_) == 2 and np.isfinite(sel.scores_[0]) and sel.scores_[1] == np.inf
    assert sel.chosen_ == 0


def test_too_few_stances_skip_the_selection(walk):
    flags = np.zeros(walk.primary.n_samples, bool)
    st = intervals(walk.truth.zero_velocity["truth"])
    for a, b in st[:5]:  # 3 inner stances: fewer than 2 per fold
        flags[a:b] = True
    est = GraphSmoother(stance=_pipe(GivenStance.of(flags)), stance_selection=True, **KW)
    traj = est.estimate(walk)
    assert "fewer than 2 per fold" in est.stance_selection.skipped_
    assert est.notes()[0].startswith("stance selection skipped")
    assert np.array_equal(traj.stance, flags)


def test_footnav_run_says_what_the_selection_chose(walk, tmp_path, capsys):
    from footnav.cli import main
    from footnav.data import native

    path = native.write_recording(walk, tmp_path / "walk.h5")
    rc = main(["run", str(path), "--estimator", "graph", "--set", "stance_selection=true", "--out", str(tmp_path / "t.csv")])
    out = capsys.readouterr().out
    assert rc == 0
    assert any(line.startswith("graph: stance selection: ") for line in out.splitlines()), out


def test_a_run_gets_the_stances_the_walking_threshold_missed():
    """pyshoe-vicon 2017-11-27-11-13-41, a run: with the default detector and no
    gyro trust limit the pyshoe-style error is 0.25 m; the selection switches to a
    SHOE threshold and gets 0.045 m (with the limit, the default: 0.108 → 0.059 m).
    A walking trial (2017-11-22-11-22-03) keeps its flags."""
    from footnav.data import load_recording
    from footnav.eval.metrics import estimate_at_truth, pyshoe_error

    root = require_dataset("pyshoe-vicon")
    errors = {}
    for name in ("2017-11-27-11-13-41", "2017-11-22-11-22-03"):
        rec = load_recording(root / f"{name}.mat")
        for limit in (None, "auto"):
            for on in (False, True):
                est = GraphSmoother(compute_covariance=False, stance_selection=on, stance=StancePipeline(trust_limit=limit))
                _, e, g = estimate_at_truth(est.estimate(rec), rec.truth)
                errors[name, limit, on] = pyshoe_error(e, g)
                if on:
                    errors[name, limit, "chosen"] = est.stance_selection.chosen_
    run, walk_ = "2017-11-27-11-13-41", "2017-11-22-11-22-03"
    assert errors[run, None, False] > 0.2 and errors[run, None, True] < 0.08 and errors[run, None, "chosen"] > 0, errors
    assert errors[run, "auto", True] < 0.6 * errors[run, "auto", False], errors
    for limit in (None, "auto"):
        assert errors[walk_, limit, "chosen"] == 0 and errors[walk_, limit, True] == errors[walk_, limit, False], errors
