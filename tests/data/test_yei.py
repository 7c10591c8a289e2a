"""YEI 3-Space logs: parsing against the generator's truth, midnight roll-over,
and bounded memory while streaming."""

from __future__ import annotations

import datetime as dt
import tracemalloc

import numpy as np
import pytest

from footnav.data.readers import detect_format, load_recording
from footnav.data.readers.yei import iter_chunks
from footnav.data.validation import GRAVITY, rest_gravity, validate_recording
from tests.data.yei_synth import write_yei_log


@pytest.fixture(scope="module")
def yei_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("yei") / "log_0001.txt"
    info = write_yei_log(p, 1200.0, start=dt.datetime(2026, 12, 14, 23, 50, 0), seed=3)
    return p, info


def test_values_times_and_units(yei_file):
    p, info = yei_file
    assert detect_format(p) == "yei-3space-txt"
    rec = load_recording(p, chunk_bytes=1 << 18)  # many chunk boundaries
    s = rec.primary
    assert s.n_samples == info["n"]
    # crosses midnight at 600 s: times stay continuous
    np.testing.assert_allclose(s.t, info["t"], atol=2e-6)
    assert abs(rest_gravity(s) - GRAVITY) < 0.02 * GRAVITY
    assert s.accel[:100, 2].mean() < -9.7  # z down, specific force
    # same result as one big chunk, and as Python's own float parsing of a line
    whole = load_recording(p)
    np.testing.assert_array_equal(whole.primary.accel, s.accel)
    line = p.read_text().splitlines()[2 + 1000]
    fields = [float(x) for x in line[24:].replace(",", " ").split()]
    np.testing.assert_array_equal(s.gyro[1000], fields[0:3])
    np.testing.assert_array_equal(s.mag[1000], fields[6:9])
    np.testing.assert_allclose(s.accel[1000], np.array(fields[3:6]) * 9.80665, rtol=1e-15)
    warnings = validate_recording(rec)
    assert any("rate drop" in w for w in warnings)


def test_streaming_memory_is_bounded(yei_file):
    p, info = yei_file
    size = p.stat().st_size
    assert size > 6e6
    chunk = 1 << 18
    list(iter_chunks(p, chunk))  # compile outside the measurement
    tracemalloc.start()
    n = 0
    for key, tod, v in iter_chunks(p, chunk):
        n += len(key)
        del key, tod, v
    _, peak_iter = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert n == info["n"]
    assert peak_iter < 12 * chunk  # a few chunk-sized buffers, not the 7 MB file
    tracemalloc.start()
    rec = load_recording(p, chunk_bytes=chunk)
    _, peak_read = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out_bytes = rec.primary.n_samples * 10 * 8
    # the output arrays, one copy while building them, and validation temporaries
    assert peak_read < 4 * out_bytes + 12 * chunk
