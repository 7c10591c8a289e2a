"""``footnav info`` and ``footnav convert`` on real and embedded recordings."""

from __future__ import annotations

import json

import numpy as np
import pytest

from footnav.cli import main
from footnav.data.embedded import default_recording_path
from footnav.data.native import read_recording
from footnav.data.readers import load_recording
from tests.conftest import require_dataset


def test_info_json_embedded(capsys):
    assert main(["info", str(default_recording_path()), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("duration_s", "n_samples", "rate_hz", "sensors", "has_truth", "warnings", "gaps",
                "channels", "truth_kinds", "static_periods"):
        assert key in d
    assert d["n_samples"] == 8549
    assert d["duration_s"] == pytest.approx(42.739, abs=1e-3)
    assert d["rate_hz"]["median"] == pytest.approx(200.0, abs=0.1)
    assert d["has_truth"] and "footprints" in d["truth_kinds"]
    assert d["channels"]["mag"] == "gauss"
    assert d["static_periods"]["count"] >= 1 and d["static_periods"]["first"][0][0] == 0.0
    assert d["sensors"][0]["placement"] == "foot"


def test_info_text_lists_warnings_for_ngimu(capsys):
    d = require_dataset("xio-gait-tracking")
    assert main(["info", str(d / "short_walk.csv")]) == 0
    out = capsys.readouterr().out
    assert "xio-ngimu-csv" in out and "merged" in out and "gap" in out
    assert "16334 samples" in out


def test_convert_round_trip_and_force(tmp_path, capsys):
    d = require_dataset("pyshoe-vicon")
    src = d / "2017-11-22-11-22-03.mat"
    out = tmp_path / "trial.h5"
    assert main(["convert", str(src), "--out", str(out)]) == 0
    a, b = load_recording(src), read_recording(out)
    np.testing.assert_array_equal(a.primary.accel, b.primary.accel)
    np.testing.assert_array_equal(a.truth.position, b.truth.position)
    assert b.metadata["trial_error"] == a.metadata["trial_error"]
    assert main(["convert", str(src), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["convert", str(src), "--out", str(out), "--force", "--resample", "100"]) == 0
    r = read_recording(out)
    np.testing.assert_allclose(np.diff(r.primary.t), 0.01, atol=1e-9)
    assert r.truth.zero_velocity["vicon_opt"].shape == (r.primary.n_samples,)


def test_convert_rejects_non_h5_name(tmp_path, capsys):
    assert main(["convert", str(default_recording_path()), "--out", str(tmp_path / "x.csv")]) == 2
    assert "HDF5" in capsys.readouterr().err
