"""gaitmap example CSVs (NilsPod IMUs on both feet, MaD-Lab Erlangen): ``gaitmap-csv``.

Layouts read:

* two header rows (``sensor``/``axis`` or empty first cells) naming, per column,
  the sensor (``left_sensor``, ``right_sensor``) and the axis (``acc_x`` ...
  ``gyr_z``); the first column is a sample number (``imu_sample.csv``) or the
  time in s (the stair files). → two streams ``left`` and ``right``.
* one header row ``,index,acc_x,...,gyr_z`` for a single foot
  (``imu_sample_ms_left.csv``): the ``index`` column is the sample number in the
  original recording; the foot comes from the file name.

Units: accelerometer m/s² (specific force; the aligned files are z-up: at rest
``acc_z`` ≈ +9.8), gyro deg/s → rad/s. Rate 204.8 Hz (``rate_hz`` option); time is
``sample / 204.8`` s from the first sample when the file carries sample numbers.

Truth for ``imu_sample.csv`` / ``imu_sample_not_rotated.csv`` (same recording):

* ``mocap_sample.csv``: optical markers ``L_TOE, L_FCC, L_FM5`` (and ``R_*``),
  mm, 100 Hz, z-up, time 0 at the first IMU sample. The position truth of the
  primary (left) stream is the mean of the three left markers, converted to m and
  to the z-down frame by a half turn about x: ``(x, -y, -z) / 1000``;
* ``stride_borders_sample.csv`` (``..._ic_stride.csv`` for ``imu_sample_ic_stride``):
  per stride ``start, end`` sample indices → ``step_events`` of the left stream;
  the right foot's go to ``metadata["step_events_right"]``;
* ``stride_events_sample.csv``: ``ic, tc, min_vel, pre_ic`` per stride →
  ``metadata["stride_events"]``.

The other files of the folder (``mocap_sample``, ``stride_*``, ``orientation_sample``,
``position_sample``) are side files or algorithm outputs, not recordings; reading
one directly is an error that says so.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import finish, rate_option
from footnav.data.readers._fastcsv import head
from footnav.data.readers._table import read_table
from footnav.errors import DataError

FORMAT = "gaitmap-csv"
RATE_HZ = 204.8
MOCAP_RATE_HZ = 100.0
AXES = ("acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z")
SIDE_FILES = ("mocap_sample", "stride_borders_sample", "stride_events_sample", "orientation_sample", "position_sample")


def sniff(path: Path) -> bool:
    if path.suffix.lower() != ".csv":
        return False
    lines = head(path, 4096).split(b"\n")
    if len(lines) < 2:
        return False
    if path.stem.startswith(SIDE_FILES):
        return True  # recognised, so that reading it says what it is
    two_rows = b"_sensor" in lines[0] and b"acc_x" in lines[1]
    one_row = lines[0].startswith(b",index,acc_x")
    return two_rows or one_row


def _side_file_error(path: Path) -> None:
    for s in SIDE_FILES:
        if path.stem.startswith(s):
            kind = "algorithm output" if s in ("orientation_sample", "position_sample") else "truth side file"
            raise DataError(
                f"this is a gaitmap {kind}, not an IMU recording; read imu_sample*.csv "
                "(its mocap and stride files are attached automatically)",
                path=path,
            )


def read(path: Path, **options) -> Recording:
    rate = rate_option(options, RATE_HZ, path, FORMAT)
    _side_file_error(path)
    first = head(path, 4096).split(b"\n", 1)[0]
    if first.startswith(b",index,"):
        return _read_single(path, rate)
    tab = read_table(path, n_header=2)
    sensors, axes = tab.header
    if len(sensors) != len(axes):
        raise DataError(f"the two header rows have {len(sensors)} and {len(axes)} columns", path=path, line=1)
    col0 = tab.values[:, 0]
    is_index = np.all(col0 == np.round(col0)) and (len(col0) < 3 or col0[1] - col0[0] == 1)
    t = (col0 - col0[0]) / rate if is_index else col0
    streams = []
    for side in ("left", "right"):
        cols = []
        for ax in AXES:
            js = [j for j in range(1, len(axes)) if sensors[j] == f"{side}_sensor" and axes[j] == ax]
            if len(js) != 1:
                raise DataError(f"need exactly one column {side}_sensor/{ax}, found {len(js)}",
                                path=path, line=2, column=f"{side}_sensor:{ax}")
            cols.append(js[0])
        v = tab.values[:, cols]
        streams.append(ImuStream(side, t, gyro=v[:, 3:6] * (math.pi / 180), accel=v[:, 0:3],
                                 placement=f"{side}_foot", nominal_rate_hz=rate))
    meta = {"sensor_model": "nilspod"}
    files = [str(path)]
    truth = _truth(path, len(t), rate, files, meta)
    return finish(Recording(tuple(streams), truth=truth, source=_source(files), metadata=meta))


def _source(files: list[str]) -> SourceInfo:
    return SourceInfo(";".join(files), FORMAT, licence="MIT",
                      attribution="gaitmap example data, MaD-Lab Erlangen (FAU)")


def _read_single(path: Path, rate: float) -> Recording:
    tab = read_table(path, n_header=1)
    idx = tab.get(["index"])[:, 0]
    v = tab.get(list(AXES))
    side = "left" if re.search(r"left", path.stem) else "right" if re.search(r"right", path.stem) else None
    s = ImuStream(side or "imu0", (idx - idx[0]) / rate, gyro=v[:, 3:6] * (math.pi / 180), accel=v[:, 0:3],
                  placement=f"{side}_foot" if side else "foot", nominal_rate_hz=rate)
    return finish(Recording((s,), source=_source([str(path)]),
                            metadata={"sensor_model": "nilspod", "first_sample_index": int(idx[0])}))


def _read_text_table(path: Path) -> list[dict]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"cannot read stride table ({exc})", path=path) from None


def _int(row: dict, key: str, path: Path, line: int) -> int:
    try:
        return int(float(row[key]))
    except (KeyError, TypeError, ValueError):
        raise DataError(f"expected a sample index, got {row.get(key)!r}", path=path, line=line, column=key) from None


def _truth(path: Path, n: int, rate: float, files: list[str], meta: dict) -> GroundTruth | None:
    suffix = "_ic_stride" if path.stem.endswith("_ic_stride") else ""
    borders = path.with_name(f"stride_borders_sample{suffix}.csv")
    step_events = None
    if borders.exists() and path.stem in ("imu_sample", "imu_sample_not_rotated", "imu_sample_ic_stride"):
        files.append(str(borders))
        rows = _read_text_table(borders)
        ev = {"left": [], "right": []}
        for k, r in enumerate(rows):
            foot = (r.get("foot") or "").strip()
            if foot not in ev:
                raise DataError(f"foot must be left or right, got {foot!r}", path=borders, line=k + 2, column="foot")
            ev[foot].append((_int(r, "start", borders, k + 2), _int(r, "end", borders, k + 2)))
        step_events = np.array(ev["left"], dtype=np.int64).reshape(-1, 2)
        meta["step_events_right"] = ev["right"]
        events = path.with_name("stride_events_sample.csv")
        if not suffix and events.exists():
            files.append(str(events))
            evs = {"left": [], "right": []}
            for k, r in enumerate(_read_text_table(events)):
                foot = (r.get("foot") or "").strip()
                if foot in evs:
                    evs[foot].append({key: _int(r, key, events, k + 2)
                                      for key in ("start", "end", "ic", "tc", "min_vel", "pre_ic")})
            meta["stride_events"] = evs
    position_t = position = None
    mocap = path.with_name("mocap_sample.csv")
    if mocap.exists() and path.stem in ("imu_sample", "imu_sample_not_rotated"):
        files.append(str(mocap))
        tab = read_table(mocap, n_header=2)
        markers, axes = tab.header
        if len(markers) != len(axes):
            raise DataError(f"the two header rows have {len(markers)} and {len(axes)} columns", path=mocap, line=1)
        xyz = []
        for mk in ("L_TOE", "L_FCC", "L_FM5"):
            cols = [j for j in range(len(markers)) if markers[j] == mk]
            if len(cols) != 3 or [axes[j] for j in cols] != ["x", "y", "z"]:
                raise DataError(f"marker {mk} needs x, y, z columns", path=mocap, line=1, column=mk)
            xyz.append(tab.values[:, cols])
        pos = np.mean(xyz, axis=0) * np.array([1.0, -1.0, -1.0]) / 1000.0
        t = (tab.values[:, 0] - tab.values[0, 0]) / MOCAP_RATE_HZ
        ok = np.all(np.isfinite(pos), axis=1)
        position_t, position = t[ok], pos[ok]
        meta["mocap_marker_mean"] = ["L_TOE", "L_FCC", "L_FM5"]
    if position is None and step_events is None:
        return None
    return GroundTruth(position_t=position_t, position=position, step_events=step_events,
                       frame="mocap (z-down)" if position is not None else "")


register(Reader(FORMAT, "gaitmap example CSV (NilsPod on both feet, m/s², deg/s, 204.8 Hz)", sniff, read))
