"""x-io Technologies CSV exports: NGIMU (``xio-ngimu-csv``) and x-IMU
(``ximu-csv``).

**NGIMU** (``Time (s),Gyroscope X (deg/s),...,Accelerometer X (g),...``, optional
``Magnetometer X (uT)`` columns): timestamps in s from the device clock, about
400 Hz but irregular (intervals of 2.5 ms with occasional 5-12.5 ms gaps) and with
**duplicated timestamps** (the logger repeats whole rows). Duplicate policy: all
rows sharing one timestamp are merged into one sample, the mean of their values
(identical repeats are thus simply dropped); the number merged, and how many of
them differed, is reported in the warnings. A decreasing timestamp is an error.

**x-IMU** (``Packet number,Gyroscope X (deg/s),...,Accelerometer X (g),...,
Magnetometer X (G),...``): no timestamps. Each row is one sample of the 256 Hz
inertial/magnetic stream (a cadence check confirms it: strides come every
~1.25 s with rows at 1/256 s, but every ~1.9 s if the packet counter were the
clock). The packet counter also counts the device's other packet types, so it
advances by 1 or 2 per row in no fixed pattern (1.5 on average; rounding
``packet / 1.5`` to sample slots gives 0- and 2-slot steps in ~30 % of rows, so
it cannot place samples); a jump above 2 means lost packets and is reported.
Time is therefore ``row / 256`` s (option ``rate_hz``). A first row that repeats the next one exactly
is a logger artefact and dropped.

Truth: the x-io Gait-Tracking example walk ``short_walk.csv`` is published as a
closed loop (the foot ends where it started, ~25 m; the publisher reports an
82 mm end error), so a file of that name gets ``GroundTruth(closed_loop=True)``.

Conversions: gyro deg/s → rad/s, accelerometer g × 9.80665 → m/s², magnetometer
Gauss (x-IMU) or µT (NGIMU) kept in its unit. Sensor frame as printed on the
devices, z up: at rest and level the accelerometer reads about +1 g on z, which is
specific force (so no sign change).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import G0, finish, licence_beside, rate_option
from footnav.data.readers._fastcsv import head
from footnav.data.readers._table import read_table
from footnav.data.validation import merge_duplicate_times
from footnav.errors import DataError

DEG = math.pi / 180.0
GYRO = ("Gyroscope X (deg/s)", "Gyroscope Y (deg/s)", "Gyroscope Z (deg/s)")
ACCEL = ("Accelerometer X (g)", "Accelerometer Y (g)", "Accelerometer Z (g)")
XIMU_MAG = ("Magnetometer X (G)", "Magnetometer Y (G)", "Magnetometer Z (G)")
NGIMU_MAG = ("Magnetometer X (uT)", "Magnetometer Y (uT)", "Magnetometer Z (uT)")
XIMU_RATE_HZ = 256.0
NGIMU_RATE_HZ = 400.0


def _first_line(path: Path) -> bytes:
    return head(path, 2048).split(b"\n", 1)[0].strip()


def sniff_ngimu(path: Path) -> bool:
    return path.suffix.lower() == ".csv" and _first_line(path).startswith(b"Time (s),Gyroscope X (deg/s)")


PUBLISHED_CLOSED_LOOP = "short_walk.csv"


def sniff_ximu(path: Path) -> bool:
    return path.suffix.lower() == ".csv" and _first_line(path).startswith(b"Packet number,Gyroscope X (deg/s)")


def read_ngimu(path: Path, **options) -> Recording:
    if options:
        raise DataError(f"format xio-ngimu-csv takes no options, got {sorted(options)}", path=path)
    tab = read_table(path)
    t = tab.get(["Time (s)"])[:, 0]
    mag_cols = list(NGIMU_MAG) if all(c in tab.header[-1] for c in NGIMU_MAG) else []
    data = tab.get(list(GYRO) + list(ACCEL) + mag_cols)
    dt = np.diff(t)
    bad = np.flatnonzero(dt < 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise DataError(f"timestamp {t[i]!r} decreases (after {t[i - 1]!r})", path=path,
                        line=tab.first_data_line + i, sample=i)
    t, data, removed, differing = merge_duplicate_times(t, data)
    warnings = []
    if removed:
        warnings.append(
            f"{removed} rows repeated an earlier timestamp and were merged into it "
            f"({differing} of the repeats had different values and were averaged)"
        )
    stream = ImuStream(
        name="imu0", t=t, gyro=data[:, 0:3] * DEG, accel=data[:, 3:6] * G0,
        mag=data[:, 6:9] if mag_cols else None, mag_unit="microtesla",
        placement="foot", nominal_rate_hz=NGIMU_RATE_HZ,
    )
    src = SourceInfo(str(path), "xio-ngimu-csv", licence=licence_beside(path), attribution="x-io Technologies NGIMU")
    meta = {"sensor_model": "ngimu", "duplicate_rows_merged": removed}
    truth = GroundTruth(closed_loop=True) if path.name == PUBLISHED_CLOSED_LOOP else None
    return finish(Recording((stream,), truth=truth, source=src, metadata=meta), warnings)


def read_ximu(path: Path, **options) -> Recording:
    rate = rate_option(options, XIMU_RATE_HZ, path, "ximu-csv")
    tab = read_table(path)
    packets = tab.get(["Packet number"])[:, 0]
    mag_cols = list(XIMU_MAG) if all(c in tab.header[-1] for c in XIMU_MAG) else []
    data = tab.get(list(GYRO) + list(ACCEL) + mag_cols)
    warnings = []
    if len(data) > 2 and np.array_equal(data[0], data[1]):
        data, packets = data[1:], packets[1:]
    step = np.diff(packets)
    if np.any(step <= 0) and not np.all((step > 0) | (step < -60000)):  # 16-bit counter wrap allowed
        i = int(np.flatnonzero(step <= 0)[0]) + 1
        raise DataError(f"packet number {packets[i]:g} does not increase (after {packets[i - 1]:g})",
                        path=path, sample=i)
    lost = int(np.count_nonzero(step > 2))
    if lost:
        warnings.append(f"{lost} packet-number jumps > 2 (lost packets?); time assumes one row per 1/{rate:g} s")
    t = np.arange(len(data)) / rate
    stream = ImuStream(
        name="imu0", t=t, gyro=data[:, 0:3] * DEG, accel=data[:, 3:6] * G0,
        mag=data[:, 6:9] if mag_cols else None, mag_unit="gauss",
        placement="foot", nominal_rate_hz=rate,
    )
    src = SourceInfo(str(path), "ximu-csv", licence=licence_beside(path), attribution="x-io Technologies x-IMU")
    meta = {"sensor_model": "x-imu", "packet_jumps": lost, "first_packet": float(packets[0])}
    return finish(Recording((stream,), source=src, metadata=meta), warnings)


register(Reader("xio-ngimu-csv", "x-io NGIMU CSV (Time (s), deg/s, g)", sniff_ngimu, read_ngimu))
register(Reader("ximu-csv", "x-io x-IMU CalInertialAndMag CSV (packet numbers, 256 Hz)", sniff_ximu, read_ximu))
