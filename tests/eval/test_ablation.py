"""The ablation of the stance pipeline: variants switch exactly one step off,
steps without a counterpart are reported n/a, the CLI flags produce the table."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, ClassVar

import pytest

from footnav.cli import main
from footnav.data import native
from footnav.estimators import REGISTRY
from footnav.eval.ablation import (NA, OFF_BY_DEFAULT, STEPS, ablation_table, flat_params, plan_ablation,
                                   step_switches)
from footnav.pipeline import RunSpec
from tests.eval.fakes import FakeGraph, walking_recording


@dataclass
class GatedGraph(FakeGraph):
    """A fake smoother with two robustness steps: switching the gate off triples
    its heading drift, switching the trust limit off doubles it (known answers)."""

    name: ClassVar[str] = "graph"
    zupt_gate: float = 16.0
    gyro_trust_limit: Any = "auto"
    desaturation: Any = None

    def estimate(self, rec):
        base = self.drift
        self.drift = base * (3.0 if self.zupt_gate == 0 else 1.0) * (2.0 if self.gyro_trust_limit is None else 1.0)
        try:
            return super().estimate(rec)
        finally:
            self.drift = base


def _differences(a: dict, b: dict) -> set[str]:
    keys = set(a) | set(b)
    return {k for k in keys if repr(a.get(k)) != repr(b.get(k))}


def test_each_variant_differs_from_the_default_in_exactly_its_step():
    plan = plan_ablation([RunSpec("graph"), RunSpec("ekf-rts")])
    defaults = {v.base: flat_params(v.spec.build().get_params(deep=True)) for v in plan.variants if v.step is None}
    assert {v.name for v in plan.ablated} >= {"graph[-rejection]", "graph[-gap-fill]", "graph[-trust-limit]",
                                               "graph[-no-motion]",
                                               "ekf-rts[-rejection]", "ekf-rts[-trust-limit]"}
    for v in plan.ablated:
        params = flat_params(v.spec.build().get_params(deep=True))
        changed = _differences(params, defaults[v.base])
        # the setting itself, its own parameters when it is a nested algorithm switched
        # off, and the nested algorithms holding it (their dicts): nothing else
        assert v.setting in changed
        assert all(k == v.setting or k.startswith(v.setting + "__") or v.setting.startswith(k + "__")
                   for k in changed), (v.name, changed)
        step = next(s for s in STEPS if s.name == v.step)
        assert repr(params[v.setting]) == repr(dict(step.switches)[v.setting])
        assert v.spec.name == v.name and v.name == f"{v.base}[-{v.step}]"


def test_steps_an_estimator_lacks_are_reported_not_skipped():
    plan = plan_ablation([RunSpec("ekf-rts"), RunSpec("pns")])
    ekf, pns = plan.steps["ekf-rts"], plan.steps["pns"]
    assert set(ekf) == set(pns) == {s.name for s in STEPS}
    # the filter's rejection is its innovation gate, its trust limit the noise inflation
    assert ekf["rejection"] == "on (zupt_gate)" and ekf["trust-limit"] == "on (gyro_trust_limit)"
    # the graph's no-motion factor has the filter's ZARU as counterpart, off by default
    assert ekf["no-motion"] == OFF_BY_DEFAULT and pns["no-motion"] == NA
    assert pns["rejection"] == NA and pns["gap-fill"] == NA and pns["desaturation"] == OFF_BY_DEFAULT
    assert not [v for v in plan.ablated if v.base == "pns"]


def test_a_user_setting_that_already_switches_a_step_off_gives_no_variant():
    plan = plan_ablation([RunSpec("ekf", settings={"zupt_gate": "0"})])
    assert plan.steps["ekf"]["rejection"] == OFF_BY_DEFAULT
    assert "ekf[-rejection]" not in {v.name for v in plan.variants}
    found = step_switches(RunSpec("ekf").build().get_params(deep=True))
    assert found["rejection"][:2] == ("zupt_gate", 0.0)


def test_the_table_writes_the_change_lower_first_against_the_default():
    plan = plan_ablation([RunSpec(GatedGraph())])
    assert [v.name for v in plan.ablated] == ["graph[-trust-limit]", "graph[-rejection]"]
    entries = [("trajectory", f"r{i}", name, {"ate_m": v})
               for i in range(3) for name, v in (("graph", 1.0 + i), ("graph[-rejection]", 2.0 * (1.0 + i)),
                                                 ("graph[-trust-limit]", 0.5 * (1.0 + i)))]
    rows = {r["variant"]: r for r in ablation_table(entries, plan)}
    assert rows["graph"]["median"] == 2.0 and rows["graph"]["change"] is None
    assert rows["graph[-rejection]"]["change"] == ("graph is 50.0 % lower than graph[-rejection] "
                                                   "(graph lower on 3, graph[-rejection] on 0 of 3 recordings)")
    assert rows["graph[-trust-limit]"]["change"].startswith("graph[-trust-limit] is 50.0 % lower than graph (")
    assert rows["graph[-rejection]"]["n"] == 3 and rows["graph[-rejection]"]["ratio"] == 2.0
    # a step that changes only one recording of three: median gain 0, the winner named first
    entries = [("t", f"r{i}", "graph", {"ate_m": 1.0}) for i in range(3)]
    entries += [("t", f"r{i}", "graph[-rejection]", {"ate_m": 2.0 if i == 0 else 1.0}) for i in range(3)]
    row = next(r for r in ablation_table(entries, plan) if r["variant"] == "graph[-rejection]")
    assert row["change"] == ("graph is 0.0 % lower than graph[-rejection] "
                             "(graph lower on 1, graph[-rejection] on 0 of 3 recordings)")
    same = [(g, r, "graph[-trust-limit]" if n == "graph" else n, m) for g, r, n, m in entries]
    row = next(r for r in ablation_table(entries + same, plan) if r["variant"] == "graph[-trust-limit]")
    assert row["change"] == "no change on any of 3 recordings" and row["ratio"] == 1.0


@pytest.fixture
def gated_registry(monkeypatch):
    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.test_ablation:GatedGraph")
    monkeypatch.setitem(REGISTRY, "ekf", "tests.eval.fakes:FakeEKF")


def test_cli_compare_ablation_writes_the_table_to_metrics_and_report(tmp_path, gated_registry):
    rec_path = tmp_path / "walk.h5"
    native.write_recording(walking_recording(), rec_path)
    out = tmp_path / "out"
    assert main(["compare", str(rec_path), "--estimators", "ekf,graph", "--ablation", "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    ab = doc["ablation"]
    assert ab["steps"]["ekf"]["rejection"] == NA and ab["steps"]["graph"]["rejection"] == "on (zupt_gate)"
    rows = {r["variant"]: r for r in ab["rows"] if r["metric"] == "ate_m"}
    assert set(rows) == {"graph", "graph[-rejection]", "graph[-trust-limit]", "ekf"}
    # known answers: more drift without each step, the default is lower
    assert rows["graph[-rejection]"]["median"] > rows["graph[-trust-limit]"]["median"] > rows["graph"]["median"]
    assert rows["graph[-rejection]"]["change"].startswith("graph is ")
    assert " % lower than graph[-rejection] (" in rows["graph[-rejection]"]["change"]
    # the main comparison is unchanged: the variants are not estimators of the verdict
    assert doc["estimators"] == ["ekf", "graph"] and "[-" not in doc["verdict"]
    page = (out / "report.html").read_text()
    assert "id='ablation'" in page and "graph[-rejection]" in page


def test_cli_compare_without_ablation_has_no_table(tmp_path, gated_registry):
    rec_path = tmp_path / "walk.h5"
    native.write_recording(walking_recording(), rec_path)
    out = tmp_path / "out"
    assert main(["compare", str(rec_path), "--estimators", "graph", "--out", str(out)]) == 0
    assert "ablation" not in json.loads((out / "metrics.json").read_text())


def test_cli_bench_ablation_adds_the_table_to_the_summary(tmp_path, gated_registry, capsys):
    """Task records stored beforehand are reused, so no Dask cluster is needed (as in test_batch)."""
    from footnav.eval.batch import TASKS_DIR, find_recordings, plan_tasks, task_file

    folder = tmp_path / "data"
    folder.mkdir()
    native.write_recording(walking_recording(), folder / "walk.h5")
    out = tmp_path / "out"
    (out / TASKS_DIR).mkdir(parents=True)
    paths, _ = find_recordings(folder)
    plan = plan_ablation([RunSpec("graph")])
    tasks, _ = plan_tasks(paths, [v.spec for v in plan.variants])
    ate = {"graph": 0.2, "graph[-rejection]": 0.4, "graph[-trust-limit]": 0.25}
    for t in tasks:
        task_file(out / TASKS_DIR, t).write_text(json.dumps({
            "key": t.key, "path": t.path, "dataset": t.dataset, "recording": t.recording, "estimator": t.estimator,
            "status": "ok", "error": None, "runtime_s": 0.1,
            "metrics": {"ate_m": ate[t.estimator], "truth_kind": "trajectory"}}))
    assert main(["bench", str(folder), "--out", str(out), "--estimators", "graph", "--ablation", "--no-progress"]) == 0
    assert "0 run, 3 reused" in capsys.readouterr().out
    summary = (out / "summary.md").read_text()
    main_part, _, table = summary.partition("## Ablation")
    assert "graph[-rejection]" not in main_part  # the main table keeps the defaults
    assert "| data | ate_m | graph | 0.2000 | 1.00 | 1 | default |" in table  # grouped by dataset (the folder)
    assert ("| data | ate_m | graph[-rejection] | 0.4000 | 2.00 | 1 | graph is 50.0 % lower than graph[-rejection] "
            "(graph lower on 1, graph[-rejection] on 0 of 1 recordings) |") in table
    assert "| graph | " in table and "n/a" in table
