"""footnav's native file format: HDF5 via h5py.

Layout of a recording file (``format`` attribute ``"footnav-recording"``, version 1)::

    /                     attrs: format, version, metadata (JSON text),
                                 source_path, source_format, licence, attribution
    /streams/<name>/t      (N,)   float64, s
    /streams/<name>/gyro   (N, 3) float64, rad/s
    /streams/<name>/accel  (N, 3) float64, m/s² specific force
    /streams/<name>/mag    (N, 3) float64, optional, in attr mag_unit
                           attrs: order (int, stream position), mag_unit, placement,
                                  mounting (4,), lever_arm (3,), nominal_rate_hz,
                                  sampling (absent: "point")
    /truth                 optional group; attrs: closed_loop, path_length_m, frame
    /truth/position_t, /truth/position, /truth/footprint_indices,
    /truth/footprints, /truth/step_events, /truth/lap_times,
    /truth/position_valid   optional datasets
    /truth/zero_velocity/<label>            (N,) uint8 stance labels
    /truth/extras/<key>    optional numeric arrays (``GroundTruth.extras``, e.g. a
                           simulated array's per-unit true biases; ``/`` in a key is
                           stored as ``|``)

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
from footnav.outputs import atomic_output, check_writable

RECORDING_FORMAT = "footnav-recording"
TRAJECTORY_FORMAT = "footnav-trajectory"
VERSION = 1

_TRUTH_ARRAYS = ("position_t", "position", "footprint_indices", "footprints", "step_events", "position_valid",
                 "lap_times")


def _h5py():
    import h5py

    return h5py


def is_native(path: str | Path) -> bool:
    """True if ``path`` is an HDF5 file written by footnav."""
    return native_kind(path) in (RECORDING_FORMAT, TRAJECTORY_FORMAT)


def native_kind(path: str | Path) -> str | None:
    """The ``format`` attribute of an HDF5 file (``"footnav-recording"``,
    ``"footnav-trajectory"``, another writer's text); None for other or corrupt files."""
    h5py = _h5py()
    try:
        if not h5py.is_hdf5(str(path)):
            return None
        with h5py.File(path, "r") as f:
            return _text(f.attrs.get("format", ""))
    except Exception:  # noqa: BLE001 - a corrupt file is simply not recognised here
        return None


def is_hdf5(path: str | Path) -> bool:
    """True if ``path`` starts with the HDF5 signature (it may still be corrupt)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def write_recording(rec: Recording, path: str | Path, force: bool = False) -> Path:
    """Write ``rec`` atomically to ``path`` (refuses to overwrite unless ``force``).

    The destination is checked first; the file is made in memory and written by
    :func:`footnav.outputs.atomic_output`, so a failure (full disk, h5py error,
    signal) is one line and leaves no partial file."""

    def fill(f) -> None:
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
            g.attrs["sampling"] = s.sampling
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
            if tr.extras:
                ex = g.create_group("extras")
                for key, val in tr.extras.items():
                    ex.create_dataset(key.replace("/", "|"), data=val, compression="gzip")

    check_writable(path, force)  # before the work
    return _write_image(path, force, fill)


def _h5_image(fill) -> bytes:
    """The bytes of an HDF5 file made in memory by ``fill(file)``.

    h5py never touches the disk: a full disk or a signal then meets footnav's own
    write of these bytes (:func:`footnav.outputs.atomic_output`), which fails
    cleanly, instead of HDF5's cached writes, which fail while objects are freed
    and have crashed the interpreter (exit 139) with a partial file left behind."""
    import io

    h5py = _h5py()
    bio = io.BytesIO()
    with h5py.File(bio, "w") as f:
        fill(f)
    return bio.getvalue()


def _write_image(path: str | Path, force: bool, fill) -> Path:
    data = _h5_image(fill)
    with atomic_output(path, force, mode="wb", need_bytes=len(data)) as fh:
        fh.write(data)
    return Path(path)


def read_recording(path: str | Path, validate: bool = True) -> Recording:
    """Read a recording written by :func:`write_recording`.

    ``validate`` runs the checks every reader runs
    (:func:`footnav.data.validation.validate_recording`) with this file named in
    the errors, so a native file is trusted no more than the file it came from.
    The returned recording's ``source.path`` is this file (``source.format``
    ``"native"``); where it was converted from is kept in
    ``metadata["converted_from"]`` (``{"path", "format"}``). Any corruption
    (flipped bytes, attributes of the wrong type, a group where a dataset belongs)
    is one :class:`DataError` naming the file.
    """
    path = Path(path)
    rec = _guarded(path, _read_recording)
    if validate:
        from footnav.data.validation import validate_recording

        validate_recording(rec, path=path)
    return rec


def _guarded(path: Path, reader):
    """``reader(h5file, path)`` with every error a corrupt file can raise inside
    h5py/numpy turned into one DataError naming ``path``."""
    h5py = _h5py()
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise DataError("no such file", path=path) from None
    except PermissionError:
        raise DataError("cannot read file (permission denied)", path=path) from None
    except OSError as exc:
        raise DataError(f"not a readable HDF5 file ({_short(exc)})", path=path) from None
    try:
        with f:
            return reader(f, path)
    except DataError as exc:
        if exc.path is None:
            raise DataError(exc.message, path=path, line=exc.line, column=exc.column, sample=exc.sample) from None
        raise
    except (OSError, ValueError, TypeError, AttributeError, KeyError, IndexError, RuntimeError,
            UnicodeDecodeError, OverflowError) as exc:
        raise DataError(f"corrupt footnav HDF5 file ({type(exc).__name__}: {_short(exc)})", path=path) from None


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:160] + ("..." if len(text) > 160 else "")


def _group(f, key: str, path: Path):
    h5py = _h5py()
    obj = f.get(key)
    if not isinstance(obj, h5py.Group):
        raise DataError(f"/{key} is {'missing' if obj is None else 'not a group'}", path=path)
    return obj


def _attr_float(attrs, key: str, default: float, path: Path, where: str) -> float:
    value = attrs.get(key, default)
    try:
        return float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        raise DataError(f"attribute {key!r} of {where} is not a number ({value!r:.60})", path=path) from None


def _attr_vector(attrs, key: str, default, n: int, path: Path, where: str) -> np.ndarray:
    value = attrs.get(key, default)
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise DataError(f"attribute {key!r} of {where} is not numeric", path=path) from None
    if v.shape != (n,):
        raise DataError(f"attribute {key!r} of {where} has {v.size} values, expected {n}", path=path)
    return v


def _read_recording(f, path: Path) -> Recording:
    fmt = _text(f.attrs.get("format", ""))
    if fmt != RECORDING_FORMAT:
        raise DataError(f"HDF5 file is not a footnav recording (format attribute {fmt!r})", path=path)
    version = _attr_float(f.attrs, "version", -1, path, "the file")
    if version > VERSION:
        raise DataError(f"written by a newer footnav (version {version:g})", path=path)
    if "streams" not in f:
        raise DataError("recording has no /streams group or it is empty", path=path)
    streams_group = _group(f, "streams", path)
    if not len(streams_group):
        raise DataError("recording has no /streams group or it is empty", path=path)
    groups = sorted(((name, _group(streams_group, name, path)) for name in streams_group),
                    key=lambda kv: _attr_float(kv[1].attrs, "order", 0, path, f"stream {kv[0]!r}"))
    streams = []
    for name, g in groups:
        where = f"stream {name!r}"
        for key in ("t", "gyro", "accel"):
            if key not in g:
                raise DataError(f"stream {name!r} lacks dataset {key!r}", path=path)
        rate = _attr_float(g.attrs, "nominal_rate_hz", np.nan, path, where)
        if np.isinf(rate) or rate <= 0:  # NaN is how a stream without a nominal rate is stored
            raise DataError(f"attribute 'nominal_rate_hz' of {where} must be a positive rate in Hz or NaN "
                            f"(none), got {rate!r}", path=path)
        streams.append(
            ImuStream(
                name=name,
                t=_numeric(g["t"], path),
                gyro=_numeric(g["gyro"], path),
                accel=_numeric(g["accel"], path),
                mag=_numeric(g["mag"], path) if "mag" in g else None,
                mag_unit=_text(g.attrs.get("mag_unit", "gauss")),
                placement=_text(g.attrs.get("placement", "unknown")),
                mounting=_attr_vector(g.attrs, "mounting", [1.0, 0, 0, 0], 4, path, where),
                lever_arm=_attr_vector(g.attrs, "lever_arm", [0.0, 0, 0], 3, path, where),
                nominal_rate_hz=None if np.isnan(rate) else rate,
                sampling=_text(g.attrs.get("sampling", "point")),
            )
        )
    truth = None
    if "truth" in f:
        g = _group(f, "truth", path)
        pl = _attr_float(g.attrs, "path_length_m", np.nan, path, "/truth")
        arrays = {k: _numeric(g[k], path) for k in _TRUTH_ARRAYS if k in g}
        zv = {}
        if "zero_velocity" in g:
            zv = {k: _numeric(v, path).astype(bool) for k, v in _group(g, "zero_velocity", path).items()}
        extras = {}
        if "extras" in g:
            extras = {k.replace("|", "/"): _numeric(v, path) for k, v in _group(g, "extras", path).items()}
        truth = GroundTruth(
            **arrays,
            extras=extras,
            closed_loop=bool(np.asarray(g.attrs.get("closed_loop", False)).reshape(())),
            path_length_m=None if np.isnan(pl) else pl,
            zero_velocity=zv,
            frame=_text(g.attrs.get("frame", "")),
        )
    try:
        metadata = json.loads(_text(f.attrs.get("metadata", "{}")))
    except json.JSONDecodeError as exc:
        raise DataError(f"metadata attribute is not valid JSON ({exc})", path=path) from None
    if not isinstance(metadata, dict):
        raise DataError(f"metadata attribute is JSON {type(metadata).__name__}, expected an object", path=path)
    metadata.setdefault("converted_from", {"path": _text(f.attrs.get("source_path", "")),
                                           "format": _text(f.attrs.get("source_format", ""))})
    source = SourceInfo(
        path=str(path),
        format="native",
        licence=_text(f.attrs.get("licence", "")),
        attribution=_text(f.attrs.get("attribution", "")),
    )
    return Recording(streams=tuple(streams), truth=truth, source=source, metadata=metadata)


def write_trajectory(traj: Trajectory, path: str | Path, force: bool = False) -> Path:
    """Write a trajectory atomically as HDF5 (checks as :func:`write_recording`)."""

    def fill(f) -> None:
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

    check_writable(path, force)
    return _write_image(path, force, fill)


def read_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory written by :func:`write_trajectory` (corruption: one
    :class:`DataError` naming the file)."""
    return _guarded(Path(path), _read_trajectory)


def _read_trajectory(f, path: Path) -> Trajectory:
    if _text(f.attrs.get("format", "")) != TRAJECTORY_FORMAT:
        raise DataError("HDF5 file is not a footnav trajectory", path=path)
    for key in ("t", "position", "velocity", "attitude", "stance"):
        if key not in f:
            raise DataError(f"trajectory lacks dataset {key!r}", path=path)
    try:
        settings = json.loads(_text(f.attrs.get("settings", "{}")))
    except json.JSONDecodeError as exc:
        raise DataError(f"settings attribute is not valid JSON ({exc})", path=path) from None
    extras = {}
    if "extras" in f:
        extras = {k.replace("|", "/"): _numeric(v, path) for k, v in _group(f, "extras", path).items()}
    return Trajectory(
        t=_numeric(f["t"], path),
        position=_numeric(f["position"], path),
        velocity=_numeric(f["velocity"], path),
        attitude=_numeric(f["attitude"], path),
        stance=_numeric(f["stance"], path).astype(bool),
        position_cov=_numeric(f["position_cov"], path) if "position_cov" in f else None,
        estimator=_text(f.attrs.get("estimator", "")),
        settings=settings if isinstance(settings, dict) else {},
        extras=extras,
    )


def _numeric(dset, path: Path) -> np.ndarray:
    h5py = _h5py()
    if not isinstance(dset, h5py.Dataset):
        raise DataError(f"{getattr(dset, 'name', '?')} is a group, expected a numeric dataset", path=path)
    if dset.dtype.kind not in "biuf":
        raise DataError(f"dataset {dset.name} is not numeric", path=path)
    return dset[()]


def _text(value) -> str:
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)
