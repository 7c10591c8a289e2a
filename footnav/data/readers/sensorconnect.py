"""MicroStrain SensorConnect CSV exports (the llio-own walks).

Format name ``sensorconnect-csv``. One header line ``Time,<device>:<channel>,...``
where ``<device>`` is a prefix such as ``inertial-6253.76535`` (one stream per
device prefix; the stream is named ``imu0`` for a single device, else by its
prefix). Two channel layouts are read:

* *scaled* (exps 15, 31-38, 200 Hz): ``scaledAccelX..Z`` in g, ``scaledGyroX..Z``
  rad/s, ``scaledMagX..Z`` Gauss, device ``roll, pitch, yaw`` (rad, ignored);
* *compensated* (exps 42-44, 250 Hz): ``estCompensatedAccelX..Z``,
  ``estAngularRateX..Z`` rad/s, each with a ``:valid`` flag column, no
  magnetometer. The datasets README says g, but these files hold m/s² (the rest
  magnitude is 9.8), so the accelerometer unit is decided from the data for this
  layout: median magnitude near 1 → g, near 9.81 → m/s² (``metadata["accel_unit_in_file"]``).
  Samples flagged invalid are reported as a warning.

Conversion: g × 9.80665 → m/s². The sensor frame is MicroStrain's (x forward,
y right, z down); the values are specific force (checked: at rest the vertical
axis reads about -1 g), so no sign change.

Ground truth, when the side files exist next to ``SensorConnectData_NN.csv``:

* ``SensorConnectData_NN.mat``: ``GCP_meters`` (K×2) measured footprints on the
  floor-tile grid, ``GCP_stride_numbers`` (K) which stride each belongs to,
  ``tile_edge_length``. The grid axes are z-up (y to the left: checked by
  integrating the gyro, the footprints turn the opposite way to the foot), so y
  is negated to give the z-down truth frame.
* ``SensorConnectData_NN_strideIndex_timestamp_gcpX_gcpY.csv``: row ``r`` gives the
  time of stride ``r``. The footprint of stride ``r`` is the sample nearest that
  ``timestamp``: the ``strideIndex`` column counts 200 Hz samples even in the
  250 Hz files, so the time is the reliable key (at 200 Hz both agree). These
  indices fall at the end of a stance (checked against the gyro norm in the
  tests). The CSV's ``gcpX, gcpY`` are **not** truth (they were rotated into an
  estimated path's frame) and are ignored.
* When the first and last measured footprints coincide (exp 15) the walk is a
  closed loop. Exp 15 has no stride CSV: its stances are detected from the gyro
  (:func:`_stance_ends`) and, only if their count equals ``numberOfStrides + 1``
  (it does: 74), stride ``r`` is tied to the end of stance ``r`` like the CSV
  strides are; its 7 grid corners are also kept in ``metadata["gcp_meters"]`` /
  ``["gcp_stride_numbers"]``. ``path_length_m`` is the length of the footprint
  polyline.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, intervals
from footnav.data.readers import Reader, register
from footnav.data.readers._common import G0, finish, licence_beside, load_mat, mat_array, read_simple_csv
from footnav.data.readers._fastcsv import head, parse_numeric, read_bytes, split_header
from footnav.errors import DataError

FORMAT = "sensorconnect-csv"

_LAYOUTS = {
    "scaled": {
        "accel": ("scaledAccelX", "scaledAccelY", "scaledAccelZ"),
        "gyro": ("scaledGyroX", "scaledGyroY", "scaledGyroZ"),
        "mag": ("scaledMagX", "scaledMagY", "scaledMagZ"),
        "nominal": 200.0,
    },
    "compensated": {
        "accel": ("estCompensatedAccelX", "estCompensatedAccelY", "estCompensatedAccelZ"),
        "gyro": ("estAngularRateX", "estAngularRateY", "estAngularRateZ"),
        "mag": None,
        "nominal": 250.0,
    },
}


def sniff(path: Path) -> bool:
    if path.suffix.lower() != ".csv":
        return False
    first = head(path, 4096).split(b"\n", 1)[0]
    return first.startswith(b"Time,") and re.search(rb"[^,]+:(scaledAccel|estCompensatedAccel)X", first) is not None


def _columns(header: str, path: Path) -> tuple[list[str], dict[str, dict[str, int]]]:
    names = [c.strip() for c in header.split(",")]
    if not names or names[0] != "Time":
        raise DataError(f"first column must be 'Time', got {names[0]!r}: not a SensorConnect CSV", path=path, line=1)
    devices: dict[str, dict[str, int]] = {}
    for j, name in enumerate(names[1:], start=1):
        parts = name.split(":")
        if len(parts) < 2:
            raise DataError("column without a device prefix (expected '<device>:<channel>')", path=path, line=1, column=name)
        dev = parts[0]
        chan = parts[1] + (":valid" if parts[-1] == "valid" and len(parts) > 2 else "")
        devices.setdefault(dev, {})[chan] = j
    return names, devices


def read(path: Path, **options) -> Recording:
    truth_opt = str(options.pop("truth", True)).strip().lower() not in ("0", "false", "no", "off")
    if options:
        raise DataError(f"format {FORMAT} takes only the option 'truth', got {sorted(options)}", path=path)
    data = read_bytes(path)
    (header,), body = split_header(data, 1, path)
    names, devices = _columns(header, path)
    values = parse_numeric(body, len(names), path=path, first_line=2, columns=names)
    if len(values) < 2:
        raise DataError(f"only {len(values)} data row(s)", path=path)
    t = values[:, 0]
    streams, warnings, meta = [], [], {"sensor_model": "3dm-gx5-25"}
    for dev, chans in devices.items():
        layout = next((n for n, lay in _LAYOUTS.items() if all(c in chans for c in lay["accel"])), None)
        if layout is None:
            raise DataError(
                f"device {dev!r} has neither scaledAccelX..Z nor estCompensatedAccelX..Z columns",
                path=path, line=1,
            )
        lay = _LAYOUTS[layout]
        for c in lay["gyro"]:
            if c not in chans:
                raise DataError(f"column '{dev}:{c}' missing", path=path, line=1, column=f"{dev}:{c}")
        accel = values[:, [chans[c] for c in lay["accel"]]]
        gyro = values[:, [chans[c] for c in lay["gyro"]]]
        mag = None
        if lay["mag"] and all(c in chans for c in lay["mag"]):
            mag = values[:, [chans[c] for c in lay["mag"]]]
        unit = "g"
        if layout == "compensated":
            head_rows = accel[: min(len(accel), 20000)]
            med = float(np.median(np.linalg.norm(head_rows[np.all(np.isfinite(head_rows), axis=1)], axis=1)))
            unit = "m/s^2" if med > 4.0 else "g"
        if unit == "g":
            accel = accel * G0
        meta["accel_unit_in_file"] = unit
        valid_cols = [chans[c + ":valid"] for c in lay["accel"] + lay["gyro"] if c + ":valid" in chans]
        if valid_cols:
            invalid = np.flatnonzero(np.any(values[:, valid_cols] == 0, axis=1))
            if len(invalid):
                warnings.append(f"{len(invalid)} samples flagged invalid by the device (first: sample {int(invalid[0])})")
        streams.append(
            ImuStream(
                name="imu0" if len(devices) == 1 else dev,
                t=t, gyro=gyro, accel=accel, mag=mag, mag_unit="gauss",
                placement="foot", nominal_rate_hz=lay["nominal"],
            )
        )
        meta.setdefault("devices", []).append(dev)
        meta["layout"] = layout
    files = [str(path)]
    truth = _truth(path, t, streams[0].gyro, files, meta) if truth_opt else None
    source = SourceInfo(path=";".join(files), format=FORMAT, **_provenance(path))
    return finish(Recording(tuple(streams), truth=truth, source=source, metadata=meta), warnings)


def _provenance(path: Path) -> dict:
    """Licence from a LICENSE beside the file; llio-own attribution for its walks."""
    lic = licence_beside(path)
    if lic == "MIT" and path.name.startswith("SensorConnectData_"):
        return {"licence": lic, "attribution": "llio-own walks (MicroStrain 3DM-GX5-25 via SensorConnect), (c) 2024 Tā-Hā"}
    return {"licence": lic, "attribution": ""}


def _stance_ends(t: np.ndarray, gyro: np.ndarray, threshold: float = 1.0) -> np.ndarray:
    """Last sample of each stance: 30 ms moving mean of the gyro norm below
    ``threshold`` rad/s, gaps under 0.15 s bridged, stances shorter than 80 ms
    dropped. On the walks that have a stride CSV it finds the same number of
    strides whenever the walk is slow enough for stance to stay below 1 rad/s
    (its tests compare it with the stride CSVs)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    w = max(1, int(0.03 * fs))
    g = np.convolve(np.linalg.norm(gyro, axis=1), np.ones(w) / w, mode="same")
    runs = intervals(g < threshold)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] < 0.15 * fs:
            merged[-1][1] = int(b)
        else:
            merged.append([int(a), int(b)])
    return np.array([b - 1 for a, b in merged if b - a >= 0.08 * fs], dtype=np.int64)


def _truth(path: Path, t: np.ndarray, gyro: np.ndarray, files: list[str], meta: dict) -> GroundTruth | None:
    mat_path = path.with_suffix(".mat")
    if not mat_path.exists():
        return None
    files.append(str(mat_path))
    m = load_mat(mat_path)
    gcp = mat_array(m, "GCP_meters", mat_path, (None, 2))
    if not np.all(np.isfinite(gcp)):
        k = int(np.flatnonzero(~np.all(np.isfinite(gcp), axis=1))[0])
        raise DataError(f"GCP_meters row {k + 1} is not finite ({gcp[k].tolist()})", path=mat_path)
    raw = np.asarray(mat_array(m, "GCP_stride_numbers", mat_path), float).ravel()
    if not np.all(np.isfinite(raw)) or np.any(raw != np.round(raw)):
        raise DataError("GCP_stride_numbers must be whole stride numbers", path=mat_path)
    strides = raw.astype(np.int64)
    if len(strides) > 1 and np.any(np.diff(strides) <= 0):
        k = int(np.flatnonzero(np.diff(strides) <= 0)[0]) + 1
        raise DataError(f"GCP_stride_numbers entry {k + 1} ({strides[k]}) does not follow entry {k} ({strides[k - 1]}): "
                        "the footprints' strides must increase", path=mat_path)
    if len(strides) != len(gcp):
        raise DataError(f"GCP_stride_numbers has {len(strides)} entries, GCP_meters {len(gcp)}", path=mat_path)
    gcp = gcp * np.array([1.0, -1.0])  # tile grid is z-up (y left) → z-down
    if "tile_edge_length" in m:
        meta["tile_edge_length_m"] = float(mat_array(m, "tile_edge_length", mat_path).ravel()[0])
    if "GCP_exist_and_correct" in m and not mat_array(m, "GCP_exist_and_correct", mat_path).ravel()[0]:
        meta.setdefault("warnings", []).append("the .mat marks its footprints as not correct (GCP_exist_and_correct=0)")
    closed = bool(len(gcp) > 2 and np.linalg.norm(gcp[-1] - gcp[0]) < 1e-6)
    length = float(np.sum(np.linalg.norm(np.diff(gcp, axis=0), axis=1)))
    side = path.with_name(path.stem + "_strideIndex_timestamp_gcpX_gcpY.csv")
    fp_idx = fp = None
    if side.exists():
        files.append(str(side))
        names, vals = read_simple_csv(side, ["strideIndex", "timestamp"])
        st = vals[:, names.index("timestamp")]
        if len(st) > 1 and np.any(np.diff(st) <= 0):
            r = int(np.flatnonzero(np.diff(st) <= 0)[0]) + 1
            raise DataError(f"stride timestamp {st[r]:g} s of data row {r + 1} does not follow row {r}'s {st[r - 1]:g} s "
                            "(repeated or out of order)", path=side, column="timestamp")
        if strides.min() < 0 or strides.max() >= len(st):
            raise DataError(
                f"GCP_stride_numbers reach stride {int(strides.max())} but the stride CSV has {len(st)} rows",
                path=side,
            )
        ts = st[strides]
        outside = np.flatnonzero((ts < t[0] - 0.05) | (ts > t[-1] + 0.05))
        if len(outside):
            r = int(strides[outside[0]]) + 1
            raise DataError(f"stride timestamp {st[r - 1]:g} s of data row {r} falls outside the recording "
                            f"({t[0]:g}-{t[-1]:g} s)", path=side, column="timestamp")
        i = np.clip(np.searchsorted(t, ts), 1, len(t) - 1)
        fp_idx = np.where(np.abs(t[i - 1] - ts) <= np.abs(t[i] - ts), i - 1, i).astype(np.int64)
        fp = gcp
    else:
        meta["gcp_meters"] = gcp.tolist()
        meta["gcp_stride_numbers"] = strides.tolist()
        n_strides = int(mat_array(m, "numberOfStrides", mat_path).ravel()[0]) if "numberOfStrides" in m else None
        ends = _stance_ends(t, gyro)
        if n_strides is not None and len(ends) == n_strides + 1 and strides.max() <= n_strides:
            fp_idx, fp = ends[strides], gcp
            meta["footprint_indices_from"] = "stance detection (count matched numberOfStrides + 1)"
        else:
            meta.setdefault("warnings", []).append(
                f"no stride CSV and {len(ends)} detected stances do not match numberOfStrides+1="
                f"{None if n_strides is None else n_strides + 1}: footprints not tied to samples"
            )
    return GroundTruth(
        footprint_indices=fp_idx, footprints=fp, closed_loop=closed, path_length_m=length, frame="tile-grid (z-down)"
    )


register(Reader(FORMAT, "MicroStrain SensorConnect CSV (scaled or compensated channels)", sniff, read))
