"""``footnav bench`` on real pyshoe-vicon trials: on a LocalCluster, on an external
``dask scheduler`` + two ``dask worker`` processes on loopback (identical results),
and resuming without redoing finished work."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from footnav.cli import main
from footnav.eval.batch import plan_tasks, results_csv_text, spread, summary_markdown, task_key
from tests.conftest import require_dataset

# Short trials of the default run; pns and ekf are the fast estimators.
SUBSET = "2017-11-22-11-2*.mat"  # 3 trials
SUBSET_4 = "2017-11-22-11-[23][0-8]-[0-3]*.mat"  # 4 trials
FAST = "pns,ekf"


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _comparable(rows: list[dict]) -> list[dict]:
    """Rows without timing (runtime, warm-up compile time), keyed by recording × estimator."""
    drop = {"runtime_s", "warmup_compile_s"}
    return sorted(({k: v for k, v in r.items() if k not in drop} for r in rows),
                  key=lambda r: (r["recording"], r["estimator"]))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def external_dask(tmp_path: Path, n_workers: int = 2):
    """A ``dask scheduler`` and ``n_workers`` ``dask worker`` processes on 127.0.0.1,
    each in its own process group, torn down (TERM, then KILL) on exit."""
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    log = open(tmp_path / "dask.log", "w")
    common = dict(stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path, start_new_session=True)
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], **common))
        for k in range(n_workers):
            procs.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                 "--no-dashboard", "--name", f"w{k}", "--local-directory", str(tmp_path / f"w{k}")], **common))
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(address, timeout="5s") as c:
                    c.wait_for_workers(n_workers, timeout=60)
                break
            except (OSError, TimeoutError):
                if time.time() > deadline or any(p.poll() is not None for p in procs):
                    raise
                time.sleep(0.5)
        yield address
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)
        log.close()


def test_task_key_depends_on_path_estimator_and_settings(tmp_path):
    a = task_key("/x/a.mat", "pns", {"k_d": 0.01})
    assert a == task_key("/x/a.mat", "pns", {"k_d": 0.01})
    assert len({a, task_key("/x/b.mat", "pns", {"k_d": 0.01}), task_key("/x/a.mat", "ekf", {"k_d": 0.01}),
                task_key("/x/a.mat", "pns", {"k_d": 0.02})}) == 4


def test_plan_uses_full_settings_and_skips_unknown_builds(tmp_path):
    tasks, notes = plan_tasks([tmp_path / "a.mat"], ["pns"], {"pns": {"k_d": 0.02}})
    (t,) = tasks
    assert t.params["k_d"] == 0.02 and t.settings == {"k_d": 0.02}
    assert "detector" in t.params  # nested settings hashed too
    default, _ = plan_tasks([tmp_path / "a.mat"], ["pns"])
    assert default[0].key != t.key
    assert t.dataset == tmp_path.name


def test_summary_statistics_known_answer():
    assert spread([1.0, 2.0, 3.0, 4.0, None, float("nan")]) == (2.5, 1.75, 3.25, 4)
    assert spread([None]) is None
    recs = [{"dataset": "d", "recording": f"r{i}", "estimator": "pns", "status": "ok", "error": None,
             "runtime_s": 0.1, "path": f"/d/r{i}.mat", "key": str(i), "metrics": {"ate_m": v, "n_samples": 10}}
            for i, v in enumerate([1.0, 2.0, 3.0, 4.0])]
    recs.append({"dataset": "d", "recording": "r9", "estimator": "pns", "status": "error", "error": "DataError: x",
                 "runtime_s": None, "path": "/d/r9.mat", "key": "9", "metrics": {}})
    md = summary_markdown(recs, notes=["skipped estimator 'graph'"])
    assert "| pns | 4/5 | 2.5 [1.75, 3.25] (4) | 0.1 [0.1, 0.1] (4) |" in md
    assert "r9 × pns: DataError: x" in md and "skipped estimator 'graph'" in md
    rows = list(csv.DictReader(results_csv_text(recs).splitlines()))
    assert rows[0]["ate_m"] == "1.0" and rows[4]["status"] == "error" and rows[4]["ate_m"] == ""
    assert "Pairwise" not in md  # one estimator: nothing to pair


def test_summary_pairs_estimators_recording_by_recording():
    def rec(i, est, v):
        return {"dataset": "d", "recording": f"r{i}", "estimator": est, "status": "ok", "error": None,
                "runtime_s": 0.1, "path": f"/d/r{i}.mat", "key": f"{est}{i}", "metrics": {"ate_m": v}}

    # graph halves the error on 6 recordings: gain 50 % everywhere, sign test 2/64
    recs = [rec(i, "ekf", 1.0 + i) for i in range(6)] + [rec(i, "graph", 0.5 * (1.0 + i)) for i in range(6)]
    md = summary_markdown(recs)
    assert "| ate_m | graph is 50.0 % lower than ekf | 6/6 | +50.0 to +50.0 | 0.031 |" in md
    # the denominator is the worse one: an error of 3 against 1 is "66.7 % lower", never "-200 %"
    worse = [rec(i, "ekf", 1.0) for i in range(6)] + [rec(i, "graph", 3.0) for i in range(6)]
    assert "| ate_m | ekf is 66.7 % lower than graph | 6/6 |" in summary_markdown(worse)
    # a metric with the same numbers as one already paired is not listed again
    for r in recs:
        r["metrics"]["footprint_rmse_m"] = r["metrics"]["ate_m"]
    assert "| footprint_rmse_m | graph is" not in summary_markdown(recs)


def test_bench_local_then_resume_then_external_scheduler(tmp_path):
    folder = require_dataset("pyshoe-vicon")
    out = tmp_path / "local"
    args = ["bench", str(folder), "--pattern", SUBSET_4, "--estimators", FAST, "--out", str(out), "--no-progress"]
    assert main(args + ["--workers", "2"]) == 0
    rows = _rows(out / "results.csv")
    assert len(rows) == 8 and {r["estimator"] for r in rows} == {"pns", "ekf"}
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert all(float(r["pyshoe_m"]) > 0 for r in rows)
    summary = (out / "summary.md").read_text()
    assert "## pyshoe-vicon" in summary and "| pns | 4/4 |" in summary
    task_files = sorted((out / "tasks").glob("*.json"))
    assert len(task_files) == 8
    stamps = {p.name: p.stat().st_mtime_ns for p in task_files}

    # Resume: nothing is recomputed, the task files are untouched.
    assert main(args + ["--workers", "2"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "tasks").glob("*.json")} == stamps
    assert _comparable(_rows(out / "results.csv")) == _comparable(rows)

    # The same bench on an external scheduler with two workers gives identical results.
    ext = tmp_path / "external"
    with external_dask(tmp_path) as address:
        assert main(["bench", str(folder), "--pattern", SUBSET_4, "--estimators", FAST, "--out", str(ext),
                     "--no-progress", "--scheduler", address]) == 0
        workers_used = {json.loads(p.read_text())["worker"] for p in (ext / "tasks").glob("*.json")}
    assert workers_used
    assert _comparable(_rows(ext / "results.csv")) == _comparable(rows)


def test_partial_results_resume_only_missing_tasks(tmp_path, capsys):
    folder = require_dataset("pyshoe-vicon")
    out = tmp_path / "b"
    args = ["bench", str(folder), "--pattern", SUBSET, "--estimators", "pns", "--out", str(out),
            "--workers", "1", "--no-progress"]
    assert main(args) == 0
    files = sorted((out / "tasks").glob("*.json"))
    assert len(files) == 3
    files[0].unlink()
    capsys.readouterr()
    assert main(args) == 0
    assert "1 run, 2 reused" in capsys.readouterr().out
    assert len(list((out / "tasks").glob("*.json"))) == 3


def test_bad_invocations(tmp_path, capsys):
    folder = require_dataset("pyshoe-vicon")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    assert main(["bench", str(folder), "--out", str(busy), "--estimators", "pns"]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["bench", str(folder), "--out", str(tmp_path / "o"), "--estimators", "nope"]) == 2
    assert "unknown estimator" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing created for a refused run
    assert main(["bench", str(tmp_path / "missing"), "--out", str(tmp_path / "o2")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["bench", str(folder), "--out", str(tmp_path / "o3"), "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
                 "--estimators", "pns", "--pattern", SUBSET, "--no-progress"]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


@pytest.mark.slow
def test_full_pyshoe_vicon_bench_all_estimators(tmp_path):
    """All 40 trials × pns, ekf, ekf-rts, graph: local cluster, resume, and an
    external scheduler with two workers, identical results."""
    folder = require_dataset("pyshoe-vicon")
    out = tmp_path / "full"
    assert main(["bench", str(folder), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    rows = _rows(out / "results.csv")
    assert len(rows) == 40 * 4
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) >= 0.9 * len(rows)
    assert main(["bench", str(folder), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    assert _comparable(_rows(out / "results.csv")) == _comparable(rows)
    ext = tmp_path / "external"
    with external_dask(tmp_path) as address:
        assert main(["bench", str(folder), "--out", str(ext), "--scheduler", address, "--no-progress"]) == 0
    assert _comparable(_rows(ext / "results.csv")) == _comparable(rows)


def test_set_option_parses_per_estimator_overrides():
    from footnav.errors import ConfigError
    from footnav.pipeline import parse_specs

    pns, ekf = parse_specs(["pns", "ekf"], ["pns:detector.threshold=0.4", "pns:k_d=0.01", "ekf:zupt_sigma=0.02"])
    assert pns.settings == {"detector__threshold": "0.4", "k_d": "0.01"} and ekf.settings == {"zupt_sigma": "0.02"}
    with pytest.raises(ConfigError, match="'graph' is not one of the estimators"):
        parse_specs(["pns"], ["graph:k_d=1"])
    tasks, _ = plan_tasks(["/x/a.mat"], [pns])
    assert tasks[0].params["detector"]["threshold"] == 0.4 and tasks[0].params["k_d"] == 0.01


def test_find_recordings_skips_unrecognised_files():
    from footnav.eval.batch import find_recordings

    folder = require_dataset("pyshoe-vicon")
    paths, notes = find_recordings(folder, "2017-11-22-11-2*")
    assert [p.name for p in paths] == ["2017-11-22-11-22-03.mat", "2017-11-22-11-27-30.mat", "2017-11-22-11-28-39.mat"]
    assert len(notes) == 1 and notes[0].startswith("skipped 3 file(s) that are no recording a reader recognises (2017-11-22-11-22-03_stride")


def test_unavailable_estimator_is_skipped_with_a_note(monkeypatch, tmp_path):
    from footnav import estimators

    monkeypatch.setitem(estimators.REGISTRY, "ghost", "footnav.estimators.ghost_not_built:Ghost")
    tasks, notes = plan_tasks([tmp_path / "a.mat"], ["pns", "ghost"])
    assert [t.estimator for t in tasks] == ["pns"]
    assert notes == ["skipped estimator 'ghost': estimator 'ghost' is not available in this build"]


def test_run_task_warms_up_once_per_estimator_setting_and_times_after_it(tmp_path, monkeypatch):
    from footnav.data import native
    from footnav.estimators import REGISTRY
    from footnav.eval import batch
    from footnav.eval.batch import plan_tasks, run_task
    from tests.eval.fakes import CompilingGraph, walking_recording

    monkeypatch.setitem(REGISTRY, "graph", "tests.eval.fakes:CompilingGraph")
    monkeypatch.setattr(batch, "_WARMED", {})
    CompilingGraph.compiled = False
    paths = []
    for name in ("a", "b"):
        paths.append(tmp_path / f"{name}.h5")
        native.write_recording(walking_recording(name=name), paths[-1])
    tasks, _ = plan_tasks(paths, ["graph"])
    first, second = (run_task(t, tmp_path) for t in tasks)
    assert first["status"] == second["status"] == "ok"
    assert first["warmup"]["compile_s"] >= 0.9 * CompilingGraph.compile_s
    assert first["runtime_s"] < CompilingGraph.compile_s and "warmup" not in second
    md = summary_markdown([first, second])
    assert "after a warm-up" in md and f"graph {first['warmup']['compile_s']:.2f} s" in md


def _one_recording_folder(tmp_path):
    from footnav.data import native
    from tests.eval.fakes import walking_recording

    folder = tmp_path / "recs"
    folder.mkdir()
    native.write_recording(walking_recording(seconds=6.0), folder / "walk.h5")
    return folder


def test_task_key_covers_recording_content_format_fusion_and_version(tmp_path):
    """issue 18.1: a recording replaced at the same path (same size, even the same
    mtime), other reader options or another footnav version is a new task."""
    p = tmp_path / "a.csv"
    p.write_text("t,ax\n0,1\n")
    (t1,), _ = plan_tasks([p], ["pns"])
    st = p.stat()
    p.write_text("t,ax\n0,2\n")  # same size
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))  # same mtime
    (t2,), _ = plan_tasks([p], ["pns"])
    assert t1.source["size"] == t2.source["size"] and t1.source["mtime_ns"] == t2.source["mtime_ns"]
    assert t1.source["sha256"] != t2.source["sha256"] and t1.key != t2.key
    (t3,), _ = plan_tasks([p], ["pns"], fmt="generic-csv?units=accel=g")
    assert t3.key != t2.key
    base = dict(source=t2.source, fmt=None)
    assert task_key(p, "pns", t2.params, **base) == t2.key
    assert task_key(p, "pns", t2.params, **base, version="0.0.0-other") != t2.key
    assert task_key(p, "pns", t2.params, **base, fusion="weighted") != t2.key
    (missing,), _ = plan_tasks([tmp_path / "gone.mat"], ["pns"])
    assert missing.source == {"missing": True}


@pytest.mark.parametrize("content, why", [
    ("[]", "holds a JSON list, not a task record"),
    ('{"status": "ok"}', "lacks key, path, dataset, recording, estimator, metrics"),
    ("{not json", "unreadable (JSONDecodeError)"),
])
def test_a_malformed_task_file_is_a_miss_with_a_note(tmp_path, content, why):
    """issue 18.7: ``[]`` or ``{"status":"ok"}`` in a task file gave AttributeError/KeyError."""
    from footnav.eval.batch import load_result, task_file

    (task,), _ = plan_tasks([tmp_path / "a.mat"], ["pns"])
    f = task_file(tmp_path, task)
    f.write_text(content)
    notes = []
    assert load_result(tmp_path, task, notes) is None
    assert notes == [f"{f}: {why}; ran the task again"]


def test_a_task_file_of_another_task_is_a_miss(tmp_path):
    from footnav.eval.batch import load_result, task_file

    (a,), _ = plan_tasks([tmp_path / "a.mat"], ["pns"])
    (b,), _ = plan_tasks([tmp_path / "b.mat"], ["pns"])
    record = {"key": b.key, "path": b.path, "dataset": b.dataset, "recording": b.recording, "estimator": "pns",
              "status": "ok", "metrics": {}, "error": None}
    task_file(tmp_path, a).write_text(json.dumps(record))
    notes = []
    assert load_result(tmp_path, a, notes) is None and notes == [f"{task_file(tmp_path, a)}: is the record of task {b.key}; ran the task again"]
    task_file(tmp_path, b).write_text(json.dumps(record))
    assert load_result(tmp_path, b, notes) == record and len(notes) == 1


def test_bench_exits_1_and_says_how_many_tasks_failed(tmp_path, capsys):
    """issue 18.13: bench exited 0 when tasks failed. Failed records are stored (and
    reused, so no Dask cluster is needed here): the rerun reports them."""
    from footnav.eval.batch import TASKS_DIR, find_recordings, task_file

    folder = _one_recording_folder(tmp_path)
    out = tmp_path / "out"
    (out / TASKS_DIR).mkdir(parents=True)
    paths, _ = find_recordings(folder)
    tasks, _ = plan_tasks(paths, ["pns", "ekf"])
    for t in tasks:
        status, error = ("error", "EstimationError: no stance") if t.estimator == "ekf" else ("ok", None)
        task_file(out / TASKS_DIR, t).write_text(json.dumps({
            "key": t.key, "path": t.path, "dataset": t.dataset, "recording": t.recording, "estimator": t.estimator,
            "status": status, "error": error, "metrics": {"ate_m": 0.5}, "runtime_s": 0.1,
            "notes": ["walk has 2 IMU streams: pns ran on their 'average' fusion"] if status == "ok" else []}))
    code = main(["bench", str(folder), "--out", str(out), "--estimators", "pns,ekf", "--no-progress"])
    cap = capsys.readouterr()
    assert code == 1
    assert "2 tasks (1 recordings × 2 estimators): 0 run, 2 reused, 1 failed" in cap.out
    assert cap.err.strip() == f"footnav: error: 1 of 2 tasks failed (see {out / 'summary.md'})"
    summary = (out / "summary.md").read_text()
    assert "walk × ekf: EstimationError: no stance" in summary
    assert "note: walk has 2 IMU streams: pns ran on their 'average' fusion" in cap.out  # runner notes surface
    assert "- walk has 2 IMU streams: pns ran on their 'average' fusion" in summary


def test_bench_set_reaches_every_estimator_that_has_the_setting(tmp_path, capsys):
    folder = _one_recording_folder(tmp_path)
    assert main(["bench", str(folder), "--out", str(tmp_path / "o"), "--estimators", "pns,ekf",
                 "--set", "no_such_setting=1"]) == 2
    assert "no estimator of pns, ekf has a setting 'no_such_setting'" in capsys.readouterr().err
    assert main(["bench", str(folder), "--out", str(tmp_path / "o"), "--estimators", "ekf",
                 "--set", "estimate_biases=maybe"]) == 2
    assert "'estimate_biases' is a boolean" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["nonsense", "tcp://host-without-port", "tcp://:8786"])
def test_a_malformed_scheduler_address_is_one_config_error(address):
    from footnav.errors import ConfigError
    from footnav.eval.batch import _check_reachable

    with pytest.raises(ConfigError, match="expected a Dask scheduler address such as tcp://host:8786"):
        _check_reachable(address)


def test_far_more_local_workers_than_cores_is_refused_before_the_work(tmp_path, capsys):
    """Before: --workers 1000 started hundreds of Dask processes on 2 cores."""
    (tmp_path / "in").mkdir()
    n = 4 * (os.cpu_count() or 1) + 1
    assert main(["bench", str(tmp_path / "in"), "--workers", str(n), "--out", str(tmp_path / "b")]) == 2
    assert f"--workers must be between 1 and {n - 1}" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
