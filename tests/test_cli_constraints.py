"""``footnav run --anchors/--revisits/--closed-loop/--laps`` and ``compare --anchor-every``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from footnav.cli import main
from tests.conftest import require_dataset


def _exp(n):
    return require_dataset("llio-own") / f"SensorConnectData_{n}.csv"


def test_bad_constraint_file_is_one_line_naming_file_and_row(tmp_path, capsys):
    bad = tmp_path / "rev.csv"
    bad.write_text("t1,t2\n1.0,2.0\n3.0,x\n")
    rc = main(["run", str(_exp(15)), "--estimator", "graph", "--revisits", str(bad), "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "rev.csv, line 3: t2 is 'x', not a number" in err
    late = tmp_path / "a.csv"
    late.write_text("t,x,y\n1e6,0,0\n")
    rc = main(["run", str(_exp(15)), "--estimator", "graph", "--anchors", str(late), "--out", str(tmp_path / "o.csv")])
    assert rc == 2 and "a.csv line 2: time 1000000 s is outside" in capsys.readouterr().err


def test_an_estimator_without_constraints_refuses_them(tmp_path, capsys):
    rc = main(["run", str(_exp(15)), "--estimator", "pns", "--closed-loop", "--out", str(tmp_path / "o.csv")])
    assert rc == 2 and "takes no --anchors" in capsys.readouterr().err
    # the EKF takes a closed loop as a measurement against a cloned position
    out = tmp_path / "e.csv"
    rc = main(["run", str(_exp(15)), "--estimator", "ekf-rts", "--closed-loop", "--out", str(out)])
    assert rc == 0 and "cloned position" in capsys.readouterr().out
    traj = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.linalg.norm(traj[-1, 1:3] - traj[0, 1:3]) < 0.1  # the loop is closed (free: 3.6 m)


@pytest.mark.parametrize("estimator", ["graph", "ekf-rts"])
def test_anchors_from_a_file_put_the_output_in_the_map_frame(tmp_path, capsys, estimator):
    from footnav.data import load_recording

    rec = load_recording(_exp(32))
    idx, fp = rec.truth.footprint_indices, rec.truth.footprints
    rows = [f"{rec.primary.t[idx[k]]:.4f},{fp[k, 0]:.3f},{fp[k, 1]:.3f}" for k in range(0, len(idx), 10)]
    (tmp_path / "a.csv").write_text("t,x,y\n" + "\n".join(rows) + "\n")
    out = tmp_path / "o.csv"
    rc = main(["run", str(_exp(32)), "--estimator", estimator, "--anchors", str(tmp_path / "a.csv"), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "snapped to stance keyframes" in text and "map frame" in text
    traj = np.loadtxt(out, delimiter=",", skiprows=1)
    k = idx[10]
    assert np.linalg.norm(traj[k, 1:3] - fp[10]) < 0.3  # an anchored footprint, in the tile grid's frame


def test_compare_anchor_every_scores_the_others_and_records_constraints(tmp_path):
    out = tmp_path / "cmp"
    rc = main(["compare", str(_exp(32)), "--estimators", "ekf,graph", "--anchor-every", "10", "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    runs = m["recordings"]["SensorConnectData_32"]["estimators"]
    assert runs["graph"]["constraints"]["anchors"] == 7 and runs["graph"]["anchored_rmse_frame"] == "map"
    # the EKF takes the same anchors as position updates and is scored the same way
    assert runs["ekf"]["constraints"]["anchors"] == 7 and runs["ekf"]["anchored_rmse_frame"] == "map"
    assert runs["graph"]["anchored_rmse_m"] < 0.25


def test_a_revisit_within_one_stance_and_a_closed_loop_without_a_walk_are_refused_alike(tmp_path, capsys,
                                                                                       static_recording):
    """Before: the EKF-RTS took a revisit inside one stance, and --closed-loop on a
    recording of one stance ran silently."""
    from footnav.data import native

    rev = tmp_path / "r.csv"
    rev.write_text("t1,t2\n2.0,2.02\n")
    rest = native.write_recording(static_recording, tmp_path / "rest.h5")
    for est in ("graph", "ekf-rts"):
        assert main(["run", str(rest), "--estimator", est, "--revisits", str(rev), "--out", str(tmp_path / "o.csv")]) == 2
        assert "snap to the same stance" in capsys.readouterr().err
        assert main(["run", str(rest), "--estimator", est, "--closed-loop", "--out", str(tmp_path / "o.csv")]) == 2
        assert "--closed-loop needs a walk, but the recording holds a single stance" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_anchor_every_zero_is_refused_before_the_work(tmp_path, capsys, static_recording):
    from footnav.data import native

    rest = native.write_recording(static_recording, tmp_path / "rest.h5")
    assert main(["compare", str(rest), "--estimators", "ekf", "--anchor-every", "0", "--out", str(tmp_path / "c")]) == 2
    assert "--anchor-every must be a whole number >= 2" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
