"""Fuzzing the text readers: arbitrary bytes, and mutations of valid files, either
load or raise DataError — never any other exception."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from footnav.data.readers import load_recording
from footnav.data.readers._fastcsv import parse_numeric
from footnav.errors import DataError

SC = (
    "Time,d:scaledAccelX,d:scaledAccelY,d:scaledAccelZ,d:scaledGyroX,d:scaledGyroY,d:scaledGyroZ\n"
    + "".join(f"{k * 0.005:.3f},0.01,0.02,-1.0,0.001,0.002,0.003\n" for k in range(60))
)
NGIMU = (
    "Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)\n"
    + "".join(f"{k * 0.0025:.4f},0.1,0.2,0.3,0.0,0.0,1.0\n" for k in range(60))
)
XSENS = "Acquisition frequency: 100 Hz\nPacketCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\n" + "".join(
    f"{k}\t0.1\t0.2\t9.8\t0.01\t0.0\t0.0\n" for k in range(60)
)
YEI = "".join(
    f"14/12/26 10:00:{k / 60:09.6f}, 0.00100, 0.00200,-0.00100, 0.00100 0.00200 -1.00000, 0.20000 0.01000, 0.40000\n"
    for k in range(60)
)
OPENSHOE = "".join("0.1,0.2,9.8,0.01,0.02,0.03\n" for _ in range(60))
GAITMAP = ",left_sensor,left_sensor,left_sensor,left_sensor,left_sensor,left_sensor,right_sensor,right_sensor,right_sensor,right_sensor,right_sensor,right_sensor\n,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n" + "".join(
    f"{k},0,0,9.81,0.1,0.2,0.3,0,0,9.81,0.1,0.2,0.3\n" for k in range(60)
)
TEMPLATES = {
    "sensorconnect-csv": (SC, ".csv"),
    "xio-ngimu-csv": (NGIMU, ".csv"),
    "xsens-mtw-txt": (XSENS, ".txt"),
    "yei-3space-txt": (YEI, ".txt"),
    "openshoe-txt": (OPENSHOE, ".txt"),
    "gaitmap-csv": (GAITMAP, ".csv"),
    "generic-csv": ("t,ax,ay,az,gx,gy,gz\n" + "".join(f"{k * 0.01},0,0,-9.81,0,0,0\n" for k in range(60)), ".csv"),
}
ALPHABET = b"0123456789.,-+eE \t\n\r:/naifNAIF;x\x00\xff"


def _try(path, fmt):
    try:
        load_recording(path, format=fmt)
    except DataError:
        pass


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    fmt=st.sampled_from(sorted(TEMPLATES)),
    edits=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 8), st.binary(max_size=6)), max_size=6),
    cut=st.integers(0, 10_000),
)
def test_mutated_files_only_raise_data_error(tmp_path, fmt, edits, cut):
    text, suffix = TEMPLATES[fmt]
    data = bytearray(text.encode())
    for pos, length, repl in edits:
        pos %= len(data) + 1
        data[pos:pos + length] = repl
    if cut % 3 == 0:
        data = data[: cut % (len(data) + 1)]
    p = tmp_path / f"fuzz{suffix}"
    p.write_bytes(bytes(data))
    _try(p, fmt)
    _try(p, None)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.lists(st.sampled_from(list(ALPHABET)), max_size=400).map(bytes), fmt=st.sampled_from(sorted(TEMPLATES)))
def test_random_bytes_only_raise_data_error(tmp_path, data, fmt):
    p = tmp_path / f"rand{TEMPLATES[fmt][1]}"
    p.write_bytes(data)
    _try(p, fmt)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=30))
def test_fast_parser_equals_python_float(values):
    text = "\n".join(",".join(repr(v) for v in values[i:i + 3]) for i in range(0, len(values) - len(values) % 3, 3))
    if not text:
        return
    got = parse_numeric(text.encode(), 3)
    want = np.array([float(x) for x in text.replace("\n", ",").split(",")]).reshape(-1, 3)
    np.testing.assert_allclose(got, want, rtol=6.7e-16, atol=0)  # ≤ 3 ulp off the fast path


@given(st.lists(st.decimals(min_value=-1000, max_value=1000, places=9, allow_nan=False, allow_infinity=False),
                min_size=2, max_size=20))
def test_fast_parser_is_exact_for_sensor_like_decimals(values):
    text = "\n".join(str(v) for v in values) + "\n"
    got = parse_numeric(text.encode(), 1)[:, 0]
    want = np.array([float(str(v)) for v in values])
    np.testing.assert_array_equal(got, want)
