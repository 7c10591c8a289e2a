"""Running estimators on recordings and scoring them (fake estimators)."""

import json

import numpy as np
import pytest

from footnav.cli import main
from footnav.data import native
from footnav.errors import ConfigError, EstimatorUnavailable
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
        for key in ("end_error_m", "end_error_pct", "distance_m", "steps", "runtime_s"):
            assert r.metrics[key] is not None, key
        # the trajectory error and the footprint error are separate metrics
        primary = {"a": "ate_m", "b": "footprint_rmse_m"}[r.recording]
        other = {"a": "footprint_rmse_m", "b": "ate_m"}[r.recording]
        assert r.metrics["primary_metric"] == primary
        assert r.metrics[primary] is not None and r.metrics[other] is None
    a_graph, a_ekf = comp.run("a", "graph"), comp.run("a", "ekf")
    # a larger heading drift gives a larger error, and drift is measured back
    assert a_graph.metrics["ate_m"] < a_ekf.metrics["ate_m"]
    assert a_ekf.metrics["heading_drift_deg_per_min"] == pytest.approx(np.degrees(0.01) * 60, rel=0.1)
    assert comp.run("b", "ekf").metrics["truth_kind"] == "footprints"
    assert a_graph.metrics["steps"] == a_graph.metrics["steps_true"] == 40
    assert comp.kinds == {"ekf": "filter", "graph": "smoother"}
    p = pairwise(comp, "graph", "ekf")
    assert p["n"] == 1 and p["wins"] == 1 and 0 < p["median_gain_pct"] < 100
    g, e = a_graph.metrics["ate_m"], a_ekf.metrics["ate_m"]
    assert p["median_gain_pct"] == pytest.approx(100 * (e - g) / e)
    # the lower one comes first whichever order it is asked in
    assert pairwise(comp, "ekf", "graph") == p
    assert verdict(comp).startswith(
        f"ATE against truth positions (1 recording): best smoother (graph, median {g:.3f} m) against best "
        f"filter (ekf, median {e:.3f} m): graph is {p['median_gain_pct']:.1f} % lower than ekf (graph lower "
        f"on 1 of 1 recordings). Footprint RMSE against measured footprints (1 recording): ")


def test_unavailable_estimators_are_skipped_with_a_note_and_errors_are_kept():
    def make(name):
        return {"graph": FakeGraph, "broken": FailingEstimator}[name]() if name in ("graph", "broken") else _unavailable(name)

    comp = compare([walking_recording()], ["ekf", "graph", "broken"], make=make)
    assert comp.run("walk", "ekf").status == "unavailable"
    assert "not available" in comp.notes[0]
    assert comp.run("walk", "graph").status == "ok"
    failed = comp.run("walk", "broken")
    assert failed.status == "failed" and "diverged" in failed.note
    assert failed.to_dict()["ate_m"] is None and failed.to_dict()["runtime_s"] is None
    assert "only graph has one" in verdict(comp)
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
    assert "graph is " in doc["verdict"] and "% lower than ekf" in doc["verdict"]
    assert (out / "report.html").stat().st_size > 10_000
    assert "% lower than ekf" in capsys.readouterr().out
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
    assert rec["licence"] and rec["truth_kind"] == "footprints"
    assert rec["estimators"]["graph"]["footprint_rmse_m"] is not None and rec["estimators"]["graph"]["ate_m"] is None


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
    assert (p["a"], p["wins"], p["losses"], p["n"]) == ("graph", 6, 0, 6)
    assert p["sign_test_p"] == pytest.approx(2 / 64)
    lo, hi = p["gain_interval_pct"]
    assert lo <= p["median_gain_pct"] <= hi
    assert f"graph lower on 6 of 6 recordings; 95 % bootstrap interval {lo:+.1f} to {hi:+.1f} %, sign test p = 0.031)" \
        in verdict(comp)
    # with fewer recordings the sentence stops before the tests
    assert "graph lower on 2 of 2 recordings)." in verdict(compare(recs[:2], [FakeEKF(), FakeGraph()]))


def _known(values: dict[str, dict[str, dict[str, float]]]):
    """A Comparison with given metrics: recording → estimator → metrics."""
    from footnav.eval.compare import Comparison, Run

    ests = ["pns", "ekf", "ekf-rts", "graph"]
    kinds = {"pns": "filter", "ekf": "filter", "ekf-rts": "smoother", "graph": "smoother"}
    runs = [Run(r, e, "ok", metrics=dict(m)) for r, by in values.items() for e, m in by.items()]
    return Comparison({r: walking_recording(name=r) for r in values}, ests, runs, [], kinds)


def _ate(**v):
    return {e.replace("_", "-"): {"ate_m": x, "footprint_rmse_m": None, "truth_kind": "trajectory"}
            for e, x in v.items()}


def _fp(**v):
    return {e.replace("_", "-"): {"ate_m": None, "footprint_rmse_m": x, "truth_kind": "footprints"}
            for e, x in v.items()}


def test_verdict_sets_the_best_smoother_against_the_best_filter_and_the_graph_against_each():
    comp = _known({
        "r1": _ate(pns=0.20, ekf=0.10, ekf_rts=0.0625, graph=0.05),
        "r2": _ate(pns=0.40, ekf=0.20, ekf_rts=0.125, graph=0.10),
        "f1": _fp(pns=2.0, ekf=1.0, ekf_rts=0.9, graph=1.2),
    })
    assert verdict(comp) == (
        "ATE against truth positions (2 recordings): best smoother (graph, median 0.075 m) against best filter "
        "(ekf, median 0.150 m): graph is 50.0 % lower than ekf (graph lower on 2 of 2 recordings). graph against "
        "each other estimator: graph is 75.0 % lower than pns (graph lower on 2 of 2 recordings); graph is "
        "20.0 % lower than ekf-rts (graph lower on 2 of 2 recordings). "
        "Footprint RMSE against measured footprints (1 recording): best smoother (ekf-rts, median 0.900 m) "
        "against best filter (ekf, median 1.000 m): ekf-rts is 10.0 % lower than ekf (ekf-rts lower on 1 of 1 "
        "recordings). graph against each other estimator: graph is 40.0 % lower than pns (graph lower on 1 of 1 "
        "recordings); ekf is 16.7 % lower than graph (ekf lower on 1 of 1 recordings); ekf-rts is 25.0 % lower "
        "than graph (ekf-rts lower on 1 of 1 recordings). "
        "(X % lower: the median over recordings of (B - A)/B.)")


def test_the_ate_median_never_includes_footprint_recordings():
    from footnav.eval.compare import by_truth, median_metric

    comp = _known({"r1": _ate(pns=0.2, ekf=0.1, ekf_rts=0.1, graph=0.05),
                   "f1": _fp(pns=3.0, ekf=2.0, ekf_rts=2.0, graph=1.0)})
    assert median_metric(comp, "graph", "ate_m") == 0.05
    assert median_metric(comp, "graph", "footprint_rmse_m") == 1.0
    # a motion-capture recording that also has footprints counts as a trajectory recording only
    comp.runs[0].metrics["footprint_rmse_m"] = 0.01
    assert median_metric(by_truth(comp, "footprints"), "pns", "footprint_rmse_m") == 3.0
    assert "Footprint RMSE against measured footprints (1 recording)" in verdict(comp)


def test_a_gain_is_always_written_lower_first_with_the_worse_one_as_denominator():
    comp = _known({"r1": _ate(pns=0.3, ekf=0.1, ekf_rts=0.1, graph=0.2)})
    p = pairwise(comp, "graph", "ekf")
    assert (p["a"], p["b"]) == ("ekf", "graph") and p["median_gain_pct"] == pytest.approx(50.0)
    assert "ekf is 50.0 % lower than graph" in verdict(comp)
    assert "beats" not in verdict(comp) and "trails" not in verdict(comp)


def test_runtimes_are_measured_after_a_warm_up_and_compile_time_is_reported_apart(tmp_path):
    from footnav.eval.report import metrics_document
    from tests.eval.fakes import CompilingGraph

    CompilingGraph.compiled = False
    recs = [walking_recording(name="a"), walking_recording(name="b")]
    comp = compare(recs, [CompilingGraph()])
    w = comp.warmup["graph"]
    assert w["recording"] == "a" and w["warmup_error"] is None
    assert w["warmup_samples"] == 1001  # the first 10 s at 100 Hz, both ends included
    assert w["compile_s"] >= 0.9 * CompilingGraph.compile_s
    assert w["warmup_s"] >= w["compile_s"] and w["warm_short_s"] < CompilingGraph.compile_s
    for r in comp.runs:
        assert r.metrics["runtime_s"] < CompilingGraph.compile_s  # no compilation in the timed runs
    doc = metrics_document(comp)
    assert set(doc["warmup"]["graph"]) >= {"warmup_s", "warm_short_s", "compile_s", "warmup_samples", "recording"}
    # without the warm-up the first run pays the compilation
    CompilingGraph.compiled = False
    cold = compare(recs, [CompilingGraph()], warmup=False)
    assert cold.warmup == {} and cold.run("a", "graph").metrics["runtime_s"] >= 0.9 * CompilingGraph.compile_s


def test_without_a_smoother_the_verdict_says_so_and_ranks_the_filters():
    from footnav.eval.compare import Comparison, Run

    runs = [Run("r1", "pns", "ok", metrics={"ate_m": 0.2, "truth_kind": "trajectory"}),
            Run("r1", "ekf", "ok", metrics={"ate_m": 0.1, "truth_kind": "trajectory"})]
    comp = Comparison({"r1": walking_recording(name="r1")}, ["pns", "ekf"], runs, [], {"pns": "filter", "ekf": "filter"})
    assert verdict(comp) == (
        "ATE against truth positions (1 recording): no smoother has one here, so there "
        "is no filter-against-smoother comparison. lowest two medians: ekf is 50.0 % lower than pns (ekf lower on "
        "1 of 1 recordings). (X % lower: the median over recordings of (B - A)/B.)")
