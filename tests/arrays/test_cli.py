"""`footnav simulate`, `footnav align` and `footnav run --fusion` end to end."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from footnav.cli import main
from footnav.data.native import read_recording, write_recording


def test_simulate_writes_a_recording_with_truth(tmp_path, capsys):
    out = tmp_path / "lap.h5"
    assert main(["simulate", "--scenario", "corridor", "--imus", "4", "--bracket", "2x2", "--degraded", "1",
                 "--seed", "3", "--out", str(out)]) == 0
    rec = read_recording(out)
    assert [s.name for s in rec.streams] == ["imu0", "imu1", "imu2", "imu3"]
    assert rec.metadata["units"][3]["degraded"] and rec.truth.closed_loop
    assert "corridor" in capsys.readouterr().out
    # same seed → same file content; never overwrite without --force
    assert main(["simulate", "--scenario", "corridor", "--imus", "4", "--seed", "3", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    again = tmp_path / "again.h5"
    assert main(["simulate", "--scenario", "corridor", "--imus", "4", "--bracket", "2x2", "--degraded", "1",
                 "--seed", "3", "--out", str(again)]) == 0
    np.testing.assert_array_equal(read_recording(again).streams[2].gyro, rec.streams[2].gyro)


def test_simulate_rejects_bad_settings_in_one_line(tmp_path, capsys):
    rc = main(["simulate", "--scenario", "moon", "--seed", "1", "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("footnav: error:") and "moon" in err and err.count("\n") == 1
    assert main(["simulate", "--imus", "3", "--bracket", "2x1", "--seed", "1", "--out", str(tmp_path / "x.h5")]) == 2
    assert not (tmp_path / "x.h5").exists()


def test_align_json_report_and_run_with_fusion(tmp_path, capsys):
    from footnav.data.simulate import simulate

    rec = simulate("corridor", 3, seed=8)
    paths = []
    for s in rec.streams:  # one file per logger, as the units would write them
        one = rec.with_streams([s]) if s.name == "imu0" else dataclasses.replace(rec.with_streams([s]), truth=None)
        paths.append(str(write_recording(one, tmp_path / f"{s.name}.h5")))
    out = tmp_path / "array.h5"
    assert main(["align", *paths, "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["offsets_s"][0] == 0.0
    for k, u in enumerate(rec.metadata["units"][1:], start=1):
        assert report["offsets_s"][k] == pytest.approx(u["clock_offset_s"], abs=2e-3)
        assert report["drift_ppm"][k] == pytest.approx(u["clock_drift_ppm"], abs=20.0)
        assert report["residual_samples"][k] <= 1.0
    arr = read_recording(out)
    assert len(arr.streams) == 3 and all(np.array_equal(s.t, arr.primary.t) for s in arr.streams)
    traj = tmp_path / "traj.csv"
    assert main(["run", str(out), "--estimator", "pns", "--fusion", "weighted", "--out", str(traj)]) == 0
    table = np.loadtxt(traj, delimiter=",", skiprows=1)
    assert table.shape[0] == arr.primary.n_samples
    # a single-IMU estimator refuses the array without --fusion
    assert main(["run", str(out), "--estimator", "pns", "--out", str(tmp_path / "t2.csv")]) == 2
    assert "--fusion" in capsys.readouterr().err


def test_align_text_report_and_calibration(tmp_path, capsys):
    from footnav.data.simulate import simulate

    src = write_recording(simulate("corridor", 2, seed=2), tmp_path / "two.h5")
    out = tmp_path / "a.h5"
    assert main(["align", str(src), "--out", str(out), "--calibrate"]) == 0
    text = capsys.readouterr().out
    assert "imu1: offset" in text and "drift" in text
    assert "relative_calibration" in read_recording(out).metadata


def test_graph_with_fusion_runs_on_the_fused_stream_and_says_so(tmp_path, capsys):
    from footnav.data.simulate import simulate
    from footnav.eval.compare import compare
    from footnav.eval.report import metrics_document

    rec = simulate("corridor", 3, seed=8, synchronous=True)
    path = write_recording(rec, tmp_path / "array.h5")
    traj = tmp_path / "traj.h5"
    assert main(["run", str(path), "--estimator", "graph", "--fusion", "weighted", "--set", "compute_covariance=false",
                 "--out", str(traj)]) == 0
    out = capsys.readouterr().out
    assert "ran on the 'weighted' fusion" in out and "3 IMU streams" in out
    # metrics.json records what each estimator got
    comp = compare([rec], ["graph"], fusion="weighted")
    doc = metrics_document(comp)
    run = next(iter(doc["recordings"].values()))["estimators"]["graph"]
    assert run["input"] == {"streams": ["fused"], "fusion": "weighted", "members": ["imu0", "imu1", "imu2"]}
    assert any("ran on the 'weighted' fusion" in n for n in comp.notes)
    fused_traj = comp.runs[0].trajectory
    w = [float(fused_traj.extras[f"unit_weight/imu{i}"][0]) for i in range(3)]
    assert sum(w) == pytest.approx(1.0) and all(x > 0 for x in w)
    assert fused_traj.extras["noise_scale/imu0"].shape == (2,)
    comp2 = compare([rec], ["graph"])
    run2 = next(iter(metrics_document(comp2)["recordings"].values()))["estimators"]["graph"]
    assert run2["input"] == {"streams": ["imu0", "imu1", "imu2"], "fusion": None, "members": ["imu0", "imu1", "imu2"]}
