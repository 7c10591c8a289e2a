"""Locating the shared datasets and listing llio-own's walks."""

from __future__ import annotations

from footnav.data.datasets import ENV_VAR, dataset_dir, llio_walks


def test_llio_walks_lists_recordings_not_footprint_files(tmp_path, monkeypatch):
    d = tmp_path / "llio-own"
    d.mkdir()
    for name in ("SensorConnectData_32.csv", "SensorConnectData_15.csv", "SensorConnectData_15.mat",
                 "SensorConnectData_32_strideIndex_timestamp_gcpX_gcpY.csv", "LICENSE"):
        (d / name).write_text("x")
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    assert dataset_dir("llio-own") == d
    assert [p.name for p in llio_walks()] == ["SensorConnectData_15.csv", "SensorConnectData_32.csv"]
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "missing"))
    assert llio_walks() == [] and dataset_dir("llio-own") is None
