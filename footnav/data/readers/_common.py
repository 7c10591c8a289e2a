"""Helpers shared by the reader modules: loading MATLAB files safely, reading
small side CSVs, and the final validation every reader runs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from footnav.data.model import Recording
from footnav.data.readers._fastcsv import parse_numeric, read_bytes, split_header
from footnav.data.validation import validate_recording
from footnav.errors import DataError

G0 = 9.80665


def load_mat(path: Path, variable_names: list[str] | None = None) -> dict:
    """A MATLAB v5 file's variables (``scipy.io.loadmat``; only ``variable_names``
    when given), errors as DataError."""
    import scipy.io

    try:
        return scipy.io.loadmat(str(path), variable_names=variable_names)
    except NotImplementedError:
        raise DataError("MATLAB v7.3 (HDF5) .mat files are not supported; save as v7", path=path) from None
    except Exception as exc:  # scipy raises ValueError, TypeError, OSError, ... for corrupt files
        raise DataError(f"not a readable MATLAB file ({type(exc).__name__}: {exc})", path=path) from None


def mat_array(m: dict, key: str, path: Path, shape: tuple | None = None) -> np.ndarray:
    """Numeric variable ``key`` of a loaded .mat; DataError if absent, non-numeric
    or (when ``shape`` is given, ``None`` = any) of the wrong shape."""
    if key not in m:
        raise DataError(f"variable {key!r} missing", path=path, column=key)
    v = np.asarray(m[key])
    if v.dtype.kind not in "biuf":
        raise DataError(f"variable {key!r} is not numeric ({v.dtype})", path=path, column=key)
    if shape is not None and (v.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, v.shape))):
        raise DataError(f"variable {key!r} has shape {v.shape}, expected {shape}", path=path, column=key)
    return v.astype(float)


def read_simple_csv(path: Path, expected: list[str] | None = None) -> tuple[list[str], np.ndarray]:
    """A comma-separated numeric file with one header line: (names, values)."""
    data = read_bytes(path)
    (header,), body = split_header(data, 1, path)
    names = [c.strip() for c in header.split(",")]
    if expected is not None:
        for name in expected:
            if name not in names:
                raise DataError(f"column {name!r} missing from header {names}", path=path, line=1, column=name)
    return names, parse_numeric(body, len(names), path=path, first_line=2, columns=names)


def rate_option(options: dict, default: float | None, path: Path, fmt: str | None = None,
                allowed: tuple[str, ...] = ("rate_hz",)) -> float | None:
    """The reader option ``rate_hz`` (popped from ``options``) as a plausible IMU
    rate in Hz, else ``default``: the one parser of numeric reader options, so
    ``rate_hz=abc``, ``nan``, ``0`` or ``1e9`` are one DataError, not a traceback or
    a silently absurd time base. With ``fmt``, other leftover options are refused."""
    from footnav.data.validation.timing import MAX_RATE_HZ, MIN_RATE_HZ

    raw = options.pop("rate_hz", None)
    if fmt is not None:
        extra = sorted(k for k in options if k not in allowed)
        if extra:
            raise DataError(f"format {fmt} takes only {', '.join(repr(a) for a in allowed)}, got {extra}", path=path)
    if raw is None:
        return default
    try:
        rate = float(raw)
    except (TypeError, ValueError):
        raise DataError(f"rate_hz must be a number, got {raw!r}", path=path) from None
    if not (np.isfinite(rate) and MIN_RATE_HZ <= rate <= MAX_RATE_HZ):
        raise DataError(f"rate_hz must be an IMU sample rate between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, got {raw!r}",
                        path=path)
    return rate


def finish(rec: Recording, warnings: list[str] | None = None, check_unit: bool = True) -> Recording:
    """Keep the reader's own warnings (about the file: merged duplicates, lost
    packets, ...) in ``metadata["warnings"]`` and run :func:`validate_recording`,
    which raises on hard problems. Its soft warnings (gaps, saturation) are
    recomputed by whoever asks (``footnav info``), so they stay true after
    resampling."""
    meta = dict(rec.metadata)
    meta["warnings"] = list(warnings or []) + [w for w in meta.get("warnings", []) if w not in (warnings or [])]
    rec = dataclasses.replace(rec, metadata=meta)
    validate_recording(rec, check_unit=check_unit)
    return rec


_LICENCES = (
    ("GNU AFFERO GENERAL PUBLIC LICENSE", "AGPL-3.0 (read only, never ship)"),
    ("MIT License", "MIT"),
    ("Creative Commons Attribution 4.0", "CC-BY-4.0"),
    ("BSD 2-Clause", "BSD-2-Clause"),
)


def licence_beside(path: Path) -> str:
    """The licence of a data file, from a ``LICENSE``/``LICENSE.md``/``LICENSE.txt``
    next to it (first lines only); ``""`` when there is none or it is not known."""
    for name in ("LICENSE", "LICENSE.md", "LICENSE.txt"):
        lic = path.parent / name
        if lic.is_file():
            try:
                text = lic.read_text(encoding="utf-8", errors="replace")[:400]
            except OSError:
                continue
            for marker, licence in _LICENCES:
                if marker.lower() in text.lower():
                    return licence
    return ""
