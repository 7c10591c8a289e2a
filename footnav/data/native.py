"""footnav's native file format: HDF5 via h5py.

Layout of a recording file (``format`` attribute ``"footnav-recording"``, version 1)::

    /                     attrs: format, version, metadata (JSON text),
                                 source_path, source_format, licence, attribution
    /streams/<name>/t      (N,)   float64, s
    /streams/<name>/gyro   (N, 3) float64, rad/s
    /streams/<name>/accel  (N, 3) float64, m/s² specific force
    /streams/<name>/mag    (N, 3) float64, optional, in attr mag_unit
                           attrs: order (int, stream position), mag_unit, placement,
                                  mounting (4,), lever_arm (3,), nominal_rate_hz
    /truth                 optional group; attrs: closed_loop, path_length_m, frame
    /truth/position_t, /truth/position, /truth/footprint_indices,
    /truth/footprints, /truth/step_events, /truth/lap_times   optional datasets
    /truth/zero_velocity/<label>            (N,) uint8 stance labels

A trajectory file (``format`` ``"footnav-trajectory"``) holds ``t, position,
velocity, attitude, stance, position_cov`` (optional) at the root, ``extras/<key>``
(``/`` in a key is stored as ``|``), and attrs ``estimator`` and ``settings`` (JSON).

Reading never unpickles (h5py datasets of numbers only; object/vlen datasets are
rejected) and checks shapes through the data model.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from footnav.data.model import GroundTruth, ImuStream, Recording, SourceInfo, Trajectory
from footnav.errors import DataError
from footnav.outputs import atomic_path

RECORDING_FORMAT = "footnav-recording"
TRAJECTORY_FORMAT = "footnav-trajectory"
VERSION = 1

_TRUTH_ARRAYS = ("position_t", "position", "footprint_indices", "footprints", "step_events", "lap_times")


def _h5py():
    import h5py

    return h5py


def is_native(path: str | Path) -> bool:
    """True if ``path`` is an HDF5 file written by footnav."""
    h5py = _h5py()
    try:
        if not h5py.is_hdf5(str(path)):
            return False
        with h5py.File(path, "r") as f:
            return f.attrs.get("format", "") in (RECORDING_FORMAT, TRAJECTORY_FORMAT)
    except OSError:
        return False


def write_recording(rec: Recording, path: str | Path, force: bool = False) -> Path:
    """Write ``rec`` atomically to ``path`` (refuses to overwrite unless ``force``)."""
    h5py = _h5py()
    with atomic_path(path, force, suffix=".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = RECORDING_FORMAT
            f.attrs["version"] = VERSION
            f.attrs["metadata"] = json.dumps(rec.metadata, default=_json_default)
            f.attrs["source_path"] = rec.source.path
            f.attrs["source_format"] = rec.source.format
            f.attrs["licence"] = rec.source.licence
            f.attrs["attribution"] = rec.source.attribution
            streams = f.create_group("streams")
            for order, s in enumerate(rec.streams):
                g = streams.create_group(s.name)
                g.attrs["order"] = order
                opts = dict(compression="gzip", compression_opts=6, shuffle=True)
                g.create_dataset("t", data=s.t, **opts)
                g.create_dataset("gyro", data=s.gyro, **opts)
                g.create_dataset("accel", data=s.accel, **opts)
                if s.mag is not None:
                    g.create_dataset("mag", data=s.mag, **opts)
                g.attrs["mag_unit"] = s.mag_unit
                g.attrs["placement"] = s.placement
                g.attrs["mounting"] = s.mounting
                g.attrs["lever_arm"] = s.lever_arm
                g.attrs["nominal_rate_hz"] = np.nan if s.nominal_rate_hz is None else s.nominal_rate_hz
            if rec.truth is not None:
                tr = rec.truth
                g = f.create_group("truth")
                g.attrs["closed_loop"] = bool(tr.closed_loop)
                g.attrs["path_length_m"] = np.nan if tr.path_length_m is None else tr.path_length_m
                g.attrs["frame"] = tr.frame
                for key in _TRUTH_ARRAYS:
                    val = getattr(tr, key)
                    if val is not None:
                        g.create_dataset(key, data=val, compression="gzip")
                zv = g.create_group("zero_velocity")
                for label, flags in tr.zero_velocity.items():
                    zv.create_dataset(label, data=flags.astype(np.uint8), compression="gzip")
    return Path(path)


def read_recording(path: str | Path) -> Recording:
    """Read a recording written by :func:`write_recording`."""
    h5py = _h5py()
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DataError(f"not a readable HDF5 file ({exc})", path=path) from None
    with f:
        fmt = f.attrs.get("format", "")
        if fmt != RECORDING_FORMAT:
            raise DataError(f"HDF5 file is not a footnav recording (format attribute {fmt!r})", path=path)
        if int(f.attrs.get("version", -1)) > VERSION:
            raise DataError(f"written by a newer footnav (version {f.attrs['version']})", path=path)
        if "streams" not in f or not len(f["streams"]):
            raise DataError("recording has no /streams group or it is empty", path=path)
        groups = sorted(f["streams"].items(), key=lambda kv: int(kv[1].attrs.get("order", 0)))
        streams = []
        for name, g in groups:
            for key in ("t", "gyro", "accel"):
                if key not in g:
                    raise DataError(f"stream {name!r} lacks dataset {key!r}", path=path)
            rate = float(g.attrs.get("nominal_rate_hz", np.nan))
            streams.append(
                ImuStream(
                    name=name,
                    t=_numeric(g["t"], path),
                    gyro=_numeric(g["gyro"], path),
                    accel=_numeric(g["accel"], path),
                    mag=_numeric(g["mag"], path) if "mag" in g else None,
                    mag_unit=_text(g.attrs.get("mag_unit", "gauss")),
                    placement=_text(g.attrs.get("placement", "unknown")),
                    mounting=np.asarray(g.attrs.get("mounting", [1.0, 0, 0, 0]), float),
                    lever_arm=np.asarray(g.attrs.get("lever_arm", [0.0, 0, 0]), float),
                    nominal_rate_hz=None if np.isnan(rate) else rate,
                )
            )
        truth = None
        if "truth" in f:
            g = f["truth"]
            pl = float(g.attrs.get("path_length_m", np.nan))
            arrays = {k: _numeric(g[k], path) for k in _TRUTH_ARRAYS if k in g}
            zv = {k: _numeric(v, path).astype(bool) for k, v in g["zero_velocity"].items()} if "zero_velocity" in g else {}
            truth = GroundTruth(
                **arrays,
                closed_loop=bool(g.attrs.get("closed_loop", False)),
                path_length_m=None if np.isnan(pl) else pl,
                zero_velocity=zv,
                frame=_text(g.attrs.get("frame", "")),
            )
        try:
            metadata = json.loads(_text(f.attrs.get("metadata", "{}")))
        except json.JSONDecodeError as exc:
            raise DataError(f"metadata attribute is not valid JSON ({exc})", path=path) from None
        source = SourceInfo(
            path=_text(f.attrs.get("source_path", str(path))),
            format=_text(f.attrs.get("source_format", "native")),
            licence=_text(f.attrs.get("licence", "")),
            attribution=_text(f.attrs.get("attribution", "")),
        )
    return Recording(streams=tuple(streams), truth=truth, source=source, metadata=metadata)


def write_trajectory(traj: Trajectory, path: str | Path, force: bool = False) -> Path:
    """Write a trajectory atomically as HDF5."""
    h5py = _h5py()
    with atomic_path(path, force, suffix=".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = TRAJECTORY_FORMAT
            f.attrs["version"] = VERSION
            f.attrs["estimator"] = traj.estimator
            f.attrs["settings"] = json.dumps(traj.settings, default=_json_default)
            for key in ("t", "position", "velocity", "attitude"):
                f.create_dataset(key, data=getattr(traj, key), compression="gzip")
            f.create_dataset("stance", data=traj.stance.astype(np.uint8), compression="gzip")
            if traj.position_cov is not None:
                f.create_dataset("position_cov", data=traj.position_cov, compression="gzip")
            ex = f.create_group("extras")
            for key, val in traj.extras.items():
                ex.create_dataset(key.replace("/", "|"), data=val)
    return Path(path)


def read_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory written by :func:`write_trajectory`."""
    h5py = _h5py()
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DataError(f"not a readable HDF5 file ({exc})", path=path) from None
    with f:
        if f.attrs.get("format", "") != TRAJECTORY_FORMAT:
            raise DataError("HDF5 file is not a footnav trajectory", path=path)
        for key in ("t", "position", "velocity", "attitude", "stance"):
            if key not in f:
                raise DataError(f"trajectory lacks dataset {key!r}", path=path)
        return Trajectory(
            t=_numeric(f["t"], path),
            position=_numeric(f["position"], path),
            velocity=_numeric(f["velocity"], path),
            attitude=_numeric(f["attitude"], path),
            stance=_numeric(f["stance"], path).astype(bool),
            position_cov=_numeric(f["position_cov"], path) if "position_cov" in f else None,
            estimator=_text(f.attrs.get("estimator", "")),
            settings=json.loads(_text(f.attrs.get("settings", "{}"))),
            extras={k.replace("|", "/"): _numeric(v, path) for k, v in f["extras"].items()} if "extras" in f else {},
        )


def _numeric(dset, path: Path) -> np.ndarray:
    if not hasattr(dset, "dtype") or dset.dtype.kind not in "biuf":
        raise DataError(f"dataset {getattr(dset, 'name', '?')} is not numeric", path=path)
    return dset[()]


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)
