"""The embedded default recording ships, loads, and equals its source."""

from __future__ import annotations

import numpy as np

from footnav.data.embedded import default_recording_path, load_default
from footnav.data.readers import detect_format, load_recording
from footnav.data.validation import GRAVITY, rest_gravity
from tests.conftest import require_dataset


def test_embedded_recording_is_small_licensed_and_valid():
    path = default_recording_path()
    assert path.stat().st_size < 2_000_000
    assert (path.parent / "LICENSE").read_text().startswith("MIT License")
    assert "llio-own" in (path.parent / "ATTRIBUTION.md").read_text()
    assert detect_format(path) == "native"
    rec = load_default()
    s = rec.primary
    assert rec.source.licence == "MIT"
    assert s.n_samples == 8549 and s.has_mag
    assert abs(rest_gravity(s) - GRAVITY) < 0.02 * GRAVITY
    assert rec.truth.footprints.shape == (34, 2)
    assert abs(rec.truth.path_length_m - 47.85) < 0.1


def test_embedded_recording_equals_reader_output():
    d = require_dataset("llio-own")
    src = load_recording(d / "SensorConnectData_31.csv")
    emb = load_default()
    for key in ("t", "gyro", "accel", "mag"):
        np.testing.assert_array_equal(getattr(emb.primary, key), getattr(src.primary, key))
    np.testing.assert_array_equal(emb.truth.footprint_indices, src.truth.footprint_indices)
    np.testing.assert_array_equal(emb.truth.footprints, src.truth.footprints)
