"""Running estimators on recordings and scoring them (fake estimators)."""

import json

import numpy as np
import pytest

from footnav.cli import main
from footnav.data import native
from footnav.errors import ConfigError, EstimationError, EstimatorUnavailable
from footnav.estimators import REGISTRY
from footnav.eval.compare import compare, pairwise, verdict
from tests.eval.fakes import FailingEstimator, FakeEKF, FakeGraph, walking_recording


def _unavailable(name):
    raise EstimatorUnavailable(f"estimator {name!r} is not available in this build")


def test_compare_scores_each_run_and_the_better_estimator_wins():
    recs = [walking_recording(name="a"), walking_recording(name="b", footprints=True)]
    comp = compare(recs, [FakeEKF(), FakeGraph()])
    assert [r.status for r in comp.runs] == ["ok"] * 4
    for r in comp.runs:
        for key in ("ate_m", "end_error_m", "end_error_pct", "distance_m", "steps", "runtime_s"):
            assert r.metrics[key] is not None, key
    a_graph, a_ekf = comp.run("a", "graph"), comp.run("a", "ekf")
    # a larger heading drift gives a larger error, and drift is measured back
    assert a_graph.metrics["ate_m"] < a_ekf.metrics["ate_m"]
    assert a_ekf.metrics["heading_drift_deg_per_min"] == pytest.approx(np.degrees(0.01) * 60, rel=0.1)
    assert comp.run("b", "ekf").metrics["ate_source"] == "footprints"
    assert a_graph.metrics["steps"] == a_graph.metrics["steps_true"] == 40
    p = pairwise(comp, "graph", "ekf")
    assert p["wins"] == 2 and p["n"] == 2 and 0 < p["median_gain_pct"] < 100
    assert verdict(comp).startswith(f"graph beats ekf by {p['median_gain_pct']:.1f} % in ATE on 2/2 recordings")


def test_unavailable_estimators_are_skipped_with_a_note_and_errors_are_kept():
    def make(name):
        return {"graph": FakeGraph, "broken": FailingEstimator}[name]() if name in ("graph", "broken") else _unavailable(name)

    comp = compare([walking_recording()], ["ekf", "graph", "broken"], make=make)
    assert comp.run("walk", "ekf").status == "unavailable"
    assert "not available" in comp.notes[0]
    assert comp.run("walk", "graph").status == "ok"
    failed = comp.run("walk", "broken")
    assert failed.status == "failed" and "diverged" in failed.note
    assert failed.as_json()["ate_m"] is None and failed.as_json()["runtime_s"] is None
    assert "Only graph" in verdict(comp)
    with pytest.raises(ConfigError, match="none of the estimators"):
        compare([walking_recording()], ["ekf"], make=_unavailable)


def test_real_errors_are_not_swallowed():
    def make(name):
        raise ConfigError("estimator 'ekf' has no setting 'bogus'")

    with pytest.raises(ConfigError, match="bogus"):
        compare([walking_recording()], ["ekf"], make=make)


@pytest.fixture
def fake_registry(monkeypatch):
    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.fakes:FakeGraph")
    monkeypatch.setitem(REGISTRY, "ekf", "tests.eval.fakes:FakeEKF")
    monkeypatch.setitem(REGISTRY, "ekf-rts", "footnav.estimators.not_in_this_build:Nothing")


def test_cli_compare_writes_json_and_report_and_refuses_to_overwrite(tmp_path, fake_registry, capsys):
    rec_path = tmp_path / "walk.h5"
    native.write_recording(walking_recording(), rec_path)
    out = tmp_path / "out"
    rc = main(["compare", str(rec_path), "--estimators", "ekf,ekf-rts,graph", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "metrics.json").read_text())
    runs = doc["recordings"]["walk"]["estimators"]
    assert runs["ekf-rts"]["status"] == "unavailable" and runs["ekf-rts"]["ate_m"] is None
    assert runs["graph"]["ate_m"] < runs["ekf"]["ate_m"]
    assert set(runs["graph"]) >= {"ate_m", "end_error_m", "end_error_pct", "distance_m", "steps", "runtime_s"}
    assert doc["verdict"].startswith("graph beats ekf")
    assert (out / "report.html").stat().st_size > 10_000
    assert "graph beats ekf" in capsys.readouterr().out
    # a second run must not overwrite
    before = (out / "metrics.json").read_bytes()
    assert main(["compare", str(rec_path), "--estimators", "ekf", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "metrics.json").read_bytes() == before
    assert main(["compare", str(rec_path), "--estimators", "ekf", "--out", str(out), "--force"]) == 0
    assert json.loads((out / "metrics.json").read_text())["estimators"] == ["ekf"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]  # no temp folders left


def test_cli_compare_reports_failures_with_exit_status_1(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.fakes:FailingEstimator")
    monkeypatch.setitem(REGISTRY, "ekf", "tests.eval.fakes:FakeEKF")
    rec_path = tmp_path / "walk.h5"
    native.write_recording(walking_recording(), rec_path)
    assert main(["compare", str(rec_path), "--estimators", "ekf,graph", "--out", str(tmp_path / "o")]) == 1
    assert "diverged" in capsys.readouterr().err
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert doc["recordings"]["walk"]["estimators"]["graph"]["status"] == "failed"


def test_cli_compare_rejects_unknown_estimators(tmp_path, capsys):
    assert main(["compare", "--estimators", "ekf,nonsense", "--out", str(tmp_path / "o")]) == 2
    assert "nonsense" in capsys.readouterr().err


def test_cli_compare_without_path_uses_the_embedded_recording(tmp_path, fake_registry):
    pytest.importorskip("footnav.data.embedded")
    out = tmp_path / "o"
    assert main(["compare", "--estimators", "graph", "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    (name, rec), = doc["recordings"].items()
    assert rec["licence"] and rec["estimators"]["graph"]["ate_m"] is not None


def test_an_imu_array_is_fused_for_single_imu_estimators_with_a_note():
    import dataclasses

    rec = walking_recording()
    s = rec.primary
    two = rec.with_streams([s, dataclasses.replace(s, name="imu1")])
    comp = compare([two], [FakeGraph()])
    run = comp.run("walk", "graph")
    assert run.status == "ok" and len(run.input.streams) == 1
    assert any("fusion" in n for n in comp.notes)
    assert run.metrics["ate_m"] is not None


def test_non_finite_positions_are_a_failed_run():
    class NaNGraph(FakeGraph):
        def estimate(self, rec):
            traj = super().estimate(rec)
            pos = traj.position.copy()
            pos[100:] = np.nan
            return traj.__class__(traj.t, pos, traj.velocity, traj.attitude, traj.stance, estimator="graph")

    comp = compare([walking_recording()], [NaNGraph()])
    assert comp.run("walk", "graph").status == "failed"
    assert "sample 100" in comp.run("walk", "graph").note


def test_verdict_quotes_the_interval_and_sign_test_from_six_recordings():
    recs = [walking_recording(name=f"w{i}") for i in range(6)]
    comp = compare(recs, [FakeEKF(), FakeGraph()])
    p = pairwise(comp, "graph", "ekf")
    assert (p["wins"], p["losses"], p["n"]) == (6, 0, 6)
    assert p["sign_test_p"] == pytest.approx(2 / 64)
    lo, hi = p["gain_interval_pct"]
    assert lo <= p["median_gain_pct"] <= hi
    assert verdict(comp).endswith(f"95 % bootstrap interval of the gain {lo:+.1f} to {hi:+.1f} %, sign test p = 0.031.")
    # with fewer recordings the sentence stops before the tests
    assert verdict(compare(recs[:2], [FakeEKF(), FakeGraph()])).endswith("both were scored on).")
