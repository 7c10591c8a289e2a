"""The generic CSV reader: column/unit mapping, index columns, rate without time,
gravity-sign option, duplicate policy — checked against the values written."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.readers import detect_format, load_recording, split_format
from footnav.errors import DataError


def _walk(n=1500, fs=100.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    swing = (t > 3) & ((t % 1.0) < 0.6)
    gyro = rng.normal(0, 0.003, (n, 3))
    gyro[:, 1] += swing * 4.0 * np.sin(np.pi * (t % 1.0) / 0.6)
    acc = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    return t, gyro, acc


def test_mapping_with_units(tmp_path):
    t, gyro, acc = _walk()
    p = tmp_path / "log.csv"
    cols = np.column_stack([t * 1000, np.rad2deg(gyro), acc / 9.80665])
    np.savetxt(p, cols, delimiter=";", fmt="%.10g", header="ms;wx_deg;wy_deg;wz_deg;fx_g;fy_g;fz_g", comments="")
    rec = load_recording(
        p, "generic-csv",
        columns="t=ms,gx=wx_deg,gy=wy_deg,gz=wz_deg,ax=fx_g,ay=fy_g,az=fz_g",
        units={"t": "ms", "gyro": "deg/s", "accel": "g"},
    )
    s = rec.primary
    np.testing.assert_allclose(s.t, t, atol=1e-12)
    np.testing.assert_allclose(s.gyro, gyro, atol=1e-12)
    np.testing.assert_allclose(s.accel, acc, rtol=1e-9)
    assert rec.metadata["units"]["gyro"] == "deg/s"


def test_auto_names_index_columns_rate_and_negation(tmp_path):
    t, gyro, acc = _walk()
    p = tmp_path / "plain.csv"
    np.savetxt(p, np.column_stack([gyro, -acc]), delimiter=",", fmt="%.10g", header="c1,c2,c3,c4,c5,c6", comments="")
    fmt = "generic-csv?columns=gx=#1,gy=#2,gz=#3,ax=#4,ay=#5,az=#6&rate_hz=100&negate_accel=true"
    name, opts = split_format(fmt)
    assert name == "generic-csv" and opts["rate_hz"] == "100"
    s = load_recording(p, fmt).primary
    np.testing.assert_allclose(s.t, t)
    np.testing.assert_allclose(s.accel, acc, atol=1e-12)
    q = tmp_path / "named.csv"
    np.savetxt(q, np.column_stack([t, acc, gyro]), delimiter=",", fmt="%.10g",
               header="time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z", comments="")
    assert detect_format(q) == "generic-csv"
    np.testing.assert_allclose(load_recording(q).primary.gyro, gyro, atol=1e-12)


def test_duplicates_error_or_merge(tmp_path):
    t, gyro, acc = _walk()
    t = t.copy()
    t[500] = t[499]
    p = tmp_path / "dup.csv"
    np.savetxt(p, np.column_stack([t, acc, gyro]), delimiter=",", fmt="%.10g",
               header="t,ax,ay,az,gx,gy,gz", comments="")
    with pytest.raises(DataError, match="duplicate timestamp") as e:
        load_recording(p)
    assert e.value.sample == 500
    rec = load_recording(p, "generic-csv", duplicates="merge")
    assert rec.primary.n_samples == len(t) - 1
    np.testing.assert_allclose(rec.primary.accel[499], (acc[499] + acc[500]) / 2)
    assert any("merged" in w for w in rec.metadata["warnings"])


def test_bad_options_are_data_errors(tmp_path):
    t, gyro, acc = _walk(200)
    p = tmp_path / "x.csv"
    np.savetxt(p, np.column_stack([t, acc, gyro]), delimiter=",", header="t,ax,ay,az,gx,gy,gz", comments="")
    for kwargs, match in (({"columns": "t=t,ax"}, "key=value"), ({"columns": "q=t"}, "unknown quantity"),
                          ({"units": "gyro=rpm"}, "unknown gyro unit"), ({"skip_lines": "x"}, "integer"),
                          ({"nonsense": 1}, "unknown option"), ({"columns": "gx=#9,gy=gy,gz=gz,ax=ax,ay=ay,az=az"}, "out of range")):
        with pytest.raises(DataError, match=match):
            load_recording(p, "generic-csv", **kwargs)


@pytest.mark.parametrize("fmt, needle", [
    ("generic-csv?columns=t=time,ax=acc_x,ay=acc_x,az=acc_x,gx=gyro_x,gy=gyro_y,gz=gyro_z",
     "columns: ax and ay both read column 'acc_x'"),
    ("generic-csv?columns=t=time,ax=acc_x,ay=acc_y,az=acc_z,gx=gyro_x,gy=gyro_y,gz=gyro_z,mx=acc_x",
     "the magnetometer needs mx, my and mz, got only mx"),
    ("generic-csv?rate_hz=abc", "rate_hz is for files without a time column"),
])
def test_mappings_that_would_be_silently_wrong_are_refused(tmp_path, fmt, needle):
    """Before: one column for three axes passed, a lone mx and a rate_hz beside a
    time column were ignored."""
    t, gyro, acc = _walk()
    p = tmp_path / "named.csv"
    np.savetxt(p, np.column_stack([t, acc, gyro]), delimiter=",", fmt="%.10g",
               header="time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z", comments="")
    with pytest.raises(DataError, match=needle):
        load_recording(p, fmt)


def test_a_reader_option_given_twice_is_refused():
    """Before: units=accel=g&units=accel=m/s^2 took the last one, silently."""
    with pytest.raises(DataError, match="format option 'units' is given twice"):
        split_format("generic-csv?units=accel=g&units=accel=m/s^2")
