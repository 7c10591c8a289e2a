"""``footnav tune``: the run-spec options and a grid search cross-checked by hand."""

from __future__ import annotations

import json

import pytest

from footnav.cli import main
from tests.contract import short_walk


@pytest.fixture(scope="module")
def walk_file(tmp_path_factory):
    from footnav.data import native

    p = tmp_path_factory.mktemp("tune") / "walk.h5"
    native.write_recording(short_walk(), p)
    return p


def test_tune_grid_finds_the_best_of_the_grid(walk_file, capsys):
    from footnav.data.readers import load_recording
    from footnav.eval.metrics import evaluate
    from footnav.pipeline import RunSpec, run_one

    code = main(["tune", str(walk_file), "--estimator", "ekf", "--detector", "shoe", "--set", "zaru=off",
                 "--space", "detector.threshold=1e5:1e7", "--grid", "3", "--method", "grid", "--metric", "ate_m",
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    rec = load_recording(walk_file)
    assert code == 0 and out["evaluations"] == 3 and out["recordings"] == [rec.name]
    by_hand = {th: evaluate(run_one(RunSpec("ekf", detector="shoe", settings={"zaru": False,
                                                                          "detector__threshold": th}), rec).trajectory,
                            rec)["ate_m"] for th in (1e5, 1e6, 1e7)}
    assert len({round(v, 9) for v in by_hand.values()}) == 3  # the thresholds matter here
    best = min(by_hand, key=by_hand.get)
    assert out["settings"] == {"detector__threshold": pytest.approx(best)}
    assert out["score"] == pytest.approx(by_hand[best])
    default = evaluate(run_one(RunSpec("ekf", detector="shoe", settings={"zaru": False}), rec).trajectory, rec)
    assert out["default_score"] == pytest.approx(default["ate_m"])


def test_tune_refuses_bad_spaces_and_settings_in_one_line(walk_file, capsys):
    for extra, msg in ((["--space", "k=1"], "--space expects KEY=LOW:HIGH"),
                       (["--space", "zupt_sigma=a:b"], "LOW and HIGH must be numbers"),
                       (["--space", "zupt_sigma=0.1:0.01"], "must satisfy 0 < low < high"),
                       (["--space", "zupt_sigma=0.01:0.1", "--set", "zaru=maybe"], "'zaru' is a boolean"),
                       (["--space", "zupt_sigma=0.01:0.1", "--space", "zupt_sigma=0.02:0.2"], "is given twice"),
                       (["--space", "zupt_sigma=0.01:0.1", "--set", "detector.threshold=abc"],
                        "threshold must be a number, got 'abc'"),
                       (["--space", "init_samples=1:100"], "a whole-number setting; tune searches continuous ones"),
                       (["--space", "zupt_sigma=0.01:0.1", "--max-evals", "0"], "--max-evals and --grid must be at least 1"),
                       (["--space", "zupt_sigma=0.01:0.1", "--metric", "truth_kind"], "unknown metric 'truth_kind'")):
        assert main(["tune", str(walk_file), "--estimator", "ekf", *extra]) == 2
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, err
