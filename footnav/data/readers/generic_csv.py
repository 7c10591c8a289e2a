"""Any delimited numeric table, with a column and unit mapping: ``generic-csv``.

Options (keyword arguments of :func:`~footnav.data.readers.load_recording`, or in
the format string ``generic-csv?columns=...&units=...`` from the command line):

``columns``
    ``"t=Time,ax=AccX,ay=AccY,az=AccZ,gx=GyrX,gy=GyrY,gz=GyrZ[,mx=..,my=..,mz=..]"``
    (or a dict): which header column holds each quantity; ``#3`` means the third
    column. Without it, common names are recognised case-insensitively (``t``,
    ``time``, ``timestamp``; ``ax``, ``acc_x``, ``accel_x``, ``accx`` ...;
    ``gx``, ``gyr_x``, ``gyro_x`` ...; ``mx``, ``mag_x`` ...).
``units``
    ``"accel=g,gyro=deg/s,t=ms,mag=microtesla"`` (or a dict). Accelerometer
    ``m/s^2`` (default), ``g`` (× 9.80665), ``mg``; gyro ``rad/s`` (default),
    ``deg/s``; time ``s`` (default), ``ms``, ``us``, ``ns``; magnetometer one of
    :data:`~footnav.data.model.MAG_UNITS` (default gauss).
``rate_hz``
    sample rate when there is no time column (time = row / rate).
``delimiter``
    ``,`` ``;`` or tab; guessed from the header by default.
``skip_lines``
    free-text lines before the header (default 0).
``negate_accel``
    ``true`` if the file holds gravity rather than specific force (the
    accelerometer is then negated).
``duplicates``
    ``error`` (default) or ``merge``: rows sharing a timestamp are merged into
    their mean (reported in the warnings).

The accelerometer must end up as specific force in m/s²; validation stops with a
unit hint if the magnitude at rest says otherwise.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from footnav.data.model import MAG_UNITS, ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import G0, finish, rate_option
from footnav.data.readers._fastcsv import head
from footnav.data.readers._table import read_table
from footnav.data.validation import merge_duplicate_times
from footnav.errors import DataError

FORMAT = "generic-csv"
QUANTITIES = ("t", "ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")
_ALIASES = {
    "t": ("t", "time", "timestamp", "time_s", "time (s)", "t_s"),
    "ax": ("ax", "acc_x", "accel_x", "accx", "acceleration_x", "accelerometer_x"),
    "ay": ("ay", "acc_y", "accel_y", "accy", "acceleration_y", "accelerometer_y"),
    "az": ("az", "acc_z", "accel_z", "accz", "acceleration_z", "accelerometer_z"),
    "gx": ("gx", "gyr_x", "gyro_x", "gyrx", "gyroscope_x", "wx"),
    "gy": ("gy", "gyr_y", "gyro_y", "gyry", "gyroscope_y", "wy"),
    "gz": ("gz", "gyr_z", "gyro_z", "gyrz", "gyroscope_z", "wz"),
    "mx": ("mx", "mag_x", "magx", "magnetometer_x"),
    "my": ("my", "mag_y", "magy", "magnetometer_y"),
    "mz": ("mz", "mag_z", "magz", "magnetometer_z"),
}
ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "g": G0, "mg": G0 / 1000.0}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "dps": math.pi / 180.0}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}


def parse_mapping(value, what: str, path=None) -> dict[str, str]:
    """``"a=b,c=d"`` or a dict → dict of str."""
    if value is None:
        return {}
    if isinstance(value, dict):
        return {str(k).strip(): str(v).strip() for k, v in value.items()}
    out = {}
    for item in str(value).split(","):
        if not item.strip():
            continue
        key, sep, val = item.partition("=")
        if not sep or not key.strip() or not val.strip():
            raise DataError(f"{what} expects key=value pairs separated by commas, got {item!r}", path=path)
        out[key.strip()] = val.strip()
    return out


def _guess_delimiter(line: str) -> str:
    counts = {d: line.count(d) for d in (",", ";", "\t")}
    return max(counts, key=counts.get) if max(counts.values()) else ","


def _auto_columns(names: list[str]) -> dict[str, str]:
    low = {n.strip().lower(): n for n in names}
    out = {}
    for q, aliases in _ALIASES.items():
        for a in aliases:
            if a in low:
                out[q] = low[a]
                break
    return out


def sniff(path: Path) -> bool:
    if path.suffix.lower() not in (".csv", ".txt", ".tsv"):
        return False
    first = head(path, 4096).split(b"\n", 1)[0].decode("utf-8", "replace").strip()
    names = [c.strip() for c in first.split(_guess_delimiter(first))]
    cols = _auto_columns(names)
    return all(q in cols for q in ("ax", "ay", "az", "gx", "gy", "gz"))


def _truthy(v) -> bool:
    return str(v).strip().lower() in ("1", "true", "yes", "on")


def read(path: Path, **options) -> Recording:
    known = {"columns", "units", "rate_hz", "delimiter", "skip_lines", "negate_accel", "duplicates"}
    unknown = set(options) - known
    if unknown:
        raise DataError(f"unknown option(s) {sorted(unknown)} for {FORMAT}; known: {sorted(known)}", path=path)
    try:
        skip = int(options.get("skip_lines", 0) or 0)
    except (TypeError, ValueError):
        raise DataError(f"skip_lines must be an integer, got {options.get('skip_lines')!r}", path=path) from None
    if skip < 0:
        raise DataError("skip_lines must be >= 0", path=path)
    lines = head(path, 65536).split(b"\n")
    if len(lines) <= skip:
        raise DataError("file has no header line", path=path)
    header_line = lines[skip].decode("utf-8", "replace").strip()
    delim = options.get("delimiter") or _guess_delimiter(header_line)
    delim = {"tab": "\t", "\\t": "\t"}.get(delim, delim)
    if len(delim) != 1:
        raise DataError(f"delimiter must be one character, got {delim!r}", path=path)
    tab = read_table(path, n_header=1, delimiter=delim, skip_lines=skip)
    names = tab.header[-1]
    cols = parse_mapping(options.get("columns"), "columns", path) or _auto_columns(names)
    bad = set(cols) - set(QUANTITIES)
    if bad:
        raise DataError(f"columns: unknown quantity {sorted(bad)}; use {', '.join(QUANTITIES)}", path=path)
    for q in ("ax", "ay", "az", "gx", "gy", "gz"):
        if q not in cols:
            raise DataError(
                f"no column for {q!r}; pass columns=t=...,ax=...,...,gz=... (header: {names})",
                path=path, line=skip + 1,
            )
    given_mag = [q for q in ("mx", "my", "mz") if q in cols]
    if given_mag and len(given_mag) != 3:
        raise DataError(f"columns: the magnetometer needs mx, my and mz, got only {', '.join(given_mag)}", path=path)
    seen: dict[str, str] = {}
    for q, name in cols.items():
        if name in seen:
            raise DataError(f"columns: {seen[name]} and {q} both read column {name!r}; each quantity needs its own",
                            path=path)
        seen[name] = q
    if "t" in cols and options.get("rate_hz") not in (None, ""):
        raise DataError("rate_hz is for files without a time column, but columns maps t; give one of them",
                        path=path)

    def col(q):
        name = cols[q]
        m = re.fullmatch(r"#(\d+)", name)
        if m:
            j = int(m.group(1)) - 1
            if not 0 <= j < len(names):
                raise DataError(f"column {name} out of range (file has {len(names)})", path=path, line=skip + 1)
            return tab.values[:, j]
        return tab.values[:, tab.column(name)]

    units = parse_mapping(options.get("units"), "units", path)
    bad = set(units) - {"accel", "gyro", "t", "mag"}
    if bad:
        raise DataError(f"units: unknown quantity {sorted(bad)}; use accel, gyro, t, mag", path=path)
    au, gu, tu = units.get("accel", "m/s^2"), units.get("gyro", "rad/s"), units.get("t", "s")
    mu = units.get("mag", "gauss")
    for val, table, what in ((au, ACCEL_UNITS, "accel"), (gu, GYRO_UNITS, "gyro"), (tu, TIME_UNITS, "t")):
        if val not in table:
            raise DataError(f"unknown {what} unit {val!r}; use one of {sorted(table)}", path=path)
    if mu not in MAG_UNITS:
        raise DataError(f"unknown mag unit {mu!r}; use one of {MAG_UNITS}", path=path)
    accel = np.column_stack([col(q) for q in ("ax", "ay", "az")]) * ACCEL_UNITS[au]
    if _truthy(options.get("negate_accel", False)):
        accel = -accel
    gyro = np.column_stack([col(q) for q in ("gx", "gy", "gz")]) * GYRO_UNITS[gu]
    mag = np.column_stack([col(q) for q in ("mx", "my", "mz")]) if all(q in cols for q in ("mx", "my", "mz")) else None
    if "t" in cols:
        t = col("t") * TIME_UNITS[tu]
        t = t - t[0] if np.isfinite(t[0]) else t
        rate = None
    else:
        rate = rate_option(dict(options), None, path)
        if rate is None:
            raise DataError("no time column: pass columns=t=<name> or rate_hz=<Hz>", path=path)
        t = np.arange(len(accel)) / rate
    warnings = []
    dup = str(options.get("duplicates", "error")).strip().lower()
    if dup not in ("error", "merge"):
        raise DataError(f"duplicates must be 'error' or 'merge', got {dup!r}", path=path)
    if dup == "merge" and np.all(np.diff(t) >= 0):
        block = np.column_stack([gyro, accel] + ([mag] if mag is not None else []))
        t, block, removed, differing = merge_duplicate_times(t, block)
        gyro, accel = block[:, 0:3], block[:, 3:6]
        mag = block[:, 6:9] if mag is not None else None
        if removed:
            warnings.append(f"{removed} rows repeated an earlier timestamp and were merged "
                            f"({differing} with different values, averaged)")
    stream = ImuStream("imu0", t, gyro=gyro, accel=accel, mag=mag, mag_unit=mu, nominal_rate_hz=rate)
    meta = {"columns": cols, "units": {"accel": au, "gyro": gu, "t": tu, "mag": mu}}
    return finish(Recording((stream,), source=SourceInfo(str(path), FORMAT), metadata=meta), warnings)


register(Reader(FORMAT, "any CSV with a column/unit mapping (options columns=, units=, rate_hz=)", sniff, read))
