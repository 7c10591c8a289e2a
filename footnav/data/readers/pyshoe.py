"""pyshoe-vicon ``.mat`` trials (University of Toronto foot-mounted INS dataset).

Format name ``pyshoe-mat``. A MATLAB v5 file per trial:

* ``imu`` N×6: accelerometer (m/s², already specific force with the sensor z axis
  down: level at rest it reads about ``(0, 0, -9.81)``) then gyro (rad/s) — used
  as is, no conversion;
* ``ts`` 1×N: timestamps, s (about 200 Hz);
* ``gt`` N×3: VICON foot position, m, with z up (checked at the data: the foot is
  lower during the labelled stances than in swing). Its x, y are used as published
  and only z is negated: ``(x, y, -z)``. The authors' own evaluation compares these
  x, y directly with a z-down INS estimate, and footnav's estimates (whose IMU axes
  are a proper right-handed set: integrating the gyro predicts the accelerometer's
  tilt within about 1°) fit them only this way; a half turn about x,
  ``(x, -y, -z)``, mirrors the path and leaves metre-level errors. So the published
  axes are effectively a left-handed z-up set, and ``(x, y, -z)`` is the
  right-handed z-down truth frame footnav expects;
* ``zv_<det>_opt`` 1×N: the authors' zero-velocity labels for the SHOE, ARED,
  AMVD, MBGTD and VICON detectors at their optimal thresholds ``G_<det>_opt`` →
  ``truth.zero_velocity["<det>_opt"]`` and ``metadata["G_<det>_opt"]``;
* ``trial_error`` 1×5: the authors' RMSE (m) per detector in the order [shoe,
  ared, amvd, mbgtd, vicon] → ``metadata["trial_error"]``; ``best_detector``,
  ``best_error`` kept likewise.

The optional side file ``<trial>_strideIndex_timestamp_gcpX_gcpY.csv`` lists the
sample index of each stride; its ``gcpX, gcpY`` are the VICON positions at those
samples (rotated to start along x), so the footprints attached are taken from the
converted ``gt`` at those indices.

Sensor: MicroStrain 3DM-GX3-25 (``metadata["sensor_model"]``). Placement
``right_foot``: the gaitmap-datasets description of the PyShoe recordings states a
single IMU on top of the right shoe (the .mat files themselves do not say).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import finish, load_mat, mat_array, read_simple_csv
from footnav.errors import DataError

DETECTORS = ("shoe", "ared", "amvd", "mbgtd", "vicon")
FORMAT = "pyshoe-mat"
NOMINAL_RATE_HZ = 200.0


def sniff(path: Path) -> bool:
    if path.suffix.lower() != ".mat":
        return False
    try:
        import scipy.io

        names = {n for n, _, _ in scipy.io.whosmat(str(path))}
    except Exception:
        return False
    return {"imu", "ts"} <= names


def stride_csv_for(path: Path) -> Path:
    return path.with_name(path.stem + "_strideIndex_timestamp_gcpX_gcpY.csv")


def read(path: Path, **options) -> Recording:
    if options:
        raise DataError(f"format {FORMAT} takes no options, got {sorted(options)}", path=path)
    m = load_mat(path)
    imu = mat_array(m, "imu", path, (None, 6))
    ts = mat_array(m, "ts", path).ravel()
    n = len(imu)
    if len(ts) != n:
        raise DataError(f"'ts' has {len(ts)} samples but 'imu' has {n}", path=path, column="ts")
    stream = ImuStream(
        name="imu0",
        t=ts,
        accel=imu[:, 0:3],
        gyro=imu[:, 3:6],
        placement="right_foot",
        nominal_rate_hz=NOMINAL_RATE_HZ,
    )
    meta: dict = {"sensor_model": "3dm-gx3-25"}
    zv = {}
    for det in DETECTORS:
        key = f"zv_{det}_opt"
        if key in m:
            lab = mat_array(m, key, path).ravel()
            if len(lab) != n:
                raise DataError(f"{key!r} has {len(lab)} samples, 'imu' has {n}", path=path, column=key)
            zv[f"{det}_opt"] = lab != 0
        gkey = f"G_{det}_opt"
        if gkey in m:
            meta[gkey] = float(mat_array(m, gkey, path).ravel()[0])
    if "trial_error" in m:
        te = _trial_errors(m, path)
        meta["trial_error"] = [float(x) for x in te]
        meta["trial_error_order"] = list(DETECTORS)
    if "best_detector" in m:
        meta["best_detector"] = str(np.ravel(m["best_detector"])[0]).strip()
    if "best_error" in m:
        meta["best_error"] = float(mat_array(m, "best_error", path).ravel()[0])

    position = None
    if "gt" in m:
        gt = mat_array(m, "gt", path, (n, 3))
        position = gt * np.array([1.0, 1.0, -1.0])  # published axes: left-handed z-up → right-handed z-down
    fp_idx = fp = None
    side = stride_csv_for(path)
    files = [str(path)]
    if side.exists():
        files.append(str(side))
        names, vals = read_simple_csv(side, ["strideIndex", "timestamp"])
        idx = vals[:, names.index("strideIndex")]
        if not np.all(np.isfinite(idx)) or np.any(idx < 0) or np.any(idx >= n) or np.any(idx != np.round(idx)):
            raise DataError(f"strideIndex values must be sample indices in 0..{n - 1}", path=side, column="strideIndex")
        fp_idx = idx.astype(np.int64)
        meta["stride_indices"] = fp_idx.tolist()
        if position is not None:
            fp = position[fp_idx]
        else:
            fp_idx = None
    truth = None
    if position is not None or zv:
        truth = GroundTruth(
            position_t=ts if position is not None else None,
            position=position,
            footprint_indices=fp_idx,
            footprints=fp,
            zero_velocity=zv,
            frame="vicon (z-down)" if position is not None else "",
        )
    source = SourceInfo(
        path=";".join(files),
        format=FORMAT,
        licence="none stated by the authors (redistributed in an MIT-licensed repository)",
        attribution="Wagstaff, Peretroukhin, Kelly: University of Toronto foot-mounted INS dataset (pyshoe)",
    )
    return finish(Recording((stream,), truth=truth, source=source, metadata=meta))


def published_best_error(path) -> float:
    """The authors' best-detector error of one trial, m: the smallest of its
    ``trial_error`` (their RMSE per detector, each at the trial's optimal threshold),
    read without loading the rest of the file."""
    path = Path(path)
    return float(_trial_errors(load_mat(path, ["trial_error"]), path).min())


def _trial_errors(m: dict, path: Path) -> np.ndarray:
    """(5,) the loaded file's ``trial_error``, one per detector of :data:`DETECTORS`."""
    te = mat_array(m, "trial_error", path).ravel()
    if len(te) != len(DETECTORS):
        raise DataError(f"'trial_error' has {len(te)} values, expected {len(DETECTORS)}", path=path, column="trial_error")
    return te


register(Reader(FORMAT, "pyshoe-vicon MATLAB trial (imu, ts, gt, zv_*_opt)", sniff, read))
