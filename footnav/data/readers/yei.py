"""YEI 3-Space data-logging text (``yei-3space-txt``), read streaming.

One file per start/stop of the logger. Each data line is a date/time stamp
followed by the nine values of YEI's "all corrected component sensor data"::

    14/12/26 10:23:45.123456, 0.001234,-0.00234, 0.012345 -0.01234 0.998765 -0.0123, 0.23456 -0.1234 0.45678
    └ date ┘ └ time (h:m:s) ┘ └ gyro x, y, z rad/s ┘ └ accel x, y, z g ┘            └ compass x, y, z Gauss ┘

* the stamp is ``DD/MM/YY HH:MM:SS.ffffff`` (hours at characters 10-11, minutes
  13-14, seconds 16-24, as the thesis importer cut them); only changes of the
  date matter (a new date = a day later: a log running past midnight);
* values are 8 characters wide, separated by commas in some columns and spaces in
  others — spaces/tabs with at most one comma separate two values (two commas
  mean a missing value: an error);
* lines starting with anything but a digit (a header, ``%`` comments) are skipped.

Units: gyro rad/s (kept), accelerometer g × 9.80665 → m/s² (specific force, z
down: level at rest ``(0, 0, -1)`` g), compass Gauss (kept). The rate is the
logger's "automatic" one (about 63 Hz, dropping to 45 or 25 Hz), so time comes
from the stamps and rate drops show in the warnings.

Streaming: the file is read in chunks of ``chunk_bytes`` (default 4 MiB) and each
chunk parsed by a numba kernel, so memory is the output arrays plus one chunk —
a 3-hour log never sits whole in memory as text. :func:`iter_chunks` yields the
parsed chunks for callers that do not even want the whole output.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numba
import numpy as np

from footnav.data.model import ImuStream, Recording, SourceInfo
from footnav.data.readers import Reader, register
from footnav.data.readers._common import G0, finish
from footnav.data.readers._fastcsv import _POW10, count_newlines, head, scan_number
from footnav.errors import DataError

FORMAT = "yei-3space-txt"
NVALUES = 9
DEFAULT_CHUNK = 4 << 20
COLUMNS = ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z", "mag_x", "mag_y", "mag_z"]

# kernel status
_OK, _BAD_STAMP, _BAD_NUMBER, _FEW, _MANY, _EMPTY = 0, 1, 2, 3, 4, 5


@numba.njit(cache=True, nogil=True)
def _int_field(buf, pos, n, width):
    v = 0
    for k in range(width):
        if pos + k >= n:
            return -1
        c = buf[pos + k]
        if c < 48 or c > 57:
            return -1
        v = v * 10 + (c - 48)
    return v


@numba.njit(cache=True, nogil=True)
def _parse_chunk(buf, datekey, tod, values, pow10):
    """Parse whole lines of ``buf``. Returns (rows, status, line_index, value_index)."""
    n = buf.shape[0]
    pos = 0
    row = 0
    line = 0
    while pos < n:
        c = buf[pos]
        if c == 10:
            pos += 1
            line += 1
            continue
        if c < 48 or c > 57:  # header / comment line
            while pos < n and buf[pos] != 10:
                pos += 1
            continue
        # DD/MM/YY HH:MM:SS.ffffff
        d = _int_field(buf, pos, n, 2)
        m = _int_field(buf, pos + 3, n, 2)
        y = _int_field(buf, pos + 6, n, 2)
        hh = _int_field(buf, pos + 9, n, 2)
        mi = _int_field(buf, pos + 12, n, 2)
        if d < 0 or m < 0 or y < 0 or hh < 0 or mi < 0 or hh > 23 or mi > 59:
            return row, _BAD_STAMP, line, 0
        if pos + 14 >= n or buf[pos + 2] not in (47, 45, 46) or buf[pos + 11] != 58 or buf[pos + 14] != 58:
            return row, _BAD_STAMP, line, 0
        sec, p2, ok = scan_number(buf, pos + 15, n, pow10)
        if not ok or sec < 0 or sec >= 61:
            return row, _BAD_STAMP, line, 0
        datekey[row] = y * 10000 + m * 100 + d
        tod[row] = hh * 3600.0 + mi * 60.0 + sec
        pos = p2
        k = 0
        while True:
            commas = 0
            while pos < n and (buf[pos] == 44 or buf[pos] == 32 or buf[pos] == 9 or buf[pos] == 13):
                commas += buf[pos] == 44
                pos += 1
            if pos >= n or buf[pos] == 10:
                if commas > 0 and k < values.shape[1]:
                    return row, _EMPTY, line, k
                break
            if commas > 1:
                return row, _EMPTY, line, k
            if k >= values.shape[1]:
                return row, _MANY, line, k
            v, pos, ok = scan_number(buf, pos, n, pow10)
            if not ok or (pos < n and buf[pos] not in (44, 32, 9, 13, 10)):
                return row, _BAD_NUMBER, line, k
            values[row, k] = v
            k += 1
        if k < values.shape[1]:
            return row, _FEW, line, k
        row += 1
    return row, _OK, line, 0


def sniff(path: Path) -> bool:
    data = head(path, 4096)
    for raw in data.split(b"\n")[:-1]:
        ln = raw.strip()
        if not ln or not ln[:1].isdigit():
            continue
        return len(ln) > 24 and ln[2:3] in b"/-." and ln[11:12] == b":" and ln[14:15] == b":"
    return False


def iter_chunks(path: str | Path, chunk_bytes: int = DEFAULT_CHUNK) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield (date_key, time_of_day_s, values (n, 9) in file units) per chunk."""
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise DataError(f"cannot read file ({exc.strerror})", path=path) from None
    lines_before = 0
    rest = b""
    with fh:
        while True:
            block = fh.read(chunk_bytes)
            data = rest + block
            if not block:
                rest = b""
                if not data.strip():
                    break
                cut = len(data)
            else:
                cut = data.rfind(b"\n") + 1
                if cut == 0:
                    rest = data
                    continue
            part, rest = data[:cut], data[cut:]
            buf = np.frombuffer(part, dtype=np.uint8)
            nlines = int(count_newlines(buf))
            nmax = nlines + 1
            datekey = np.empty(nmax, np.int64)
            tod = np.empty(nmax, np.float64)
            values = np.empty((nmax, NVALUES), np.float64)
            rows, status, line, k = _parse_chunk(buf, datekey, tod, values, _POW10)
            if status != _OK:
                lineno = lines_before + line + 1
                col = COLUMNS[k] if status != _BAD_STAMP and k < NVALUES else "timestamp"
                msg = {
                    _BAD_STAMP: "bad date/time stamp (expected DD/MM/YY HH:MM:SS.ffffff)",
                    _BAD_NUMBER: "not a number",
                    _FEW: f"line has {k} of the {NVALUES} values" + (" (file truncated?)" if not block else ""),
                    _MANY: f"line has more than the {NVALUES} values",
                    _EMPTY: "empty field (two commas with no value between)",
                }[status]
                raise DataError(msg, path=path, line=lineno, column=col)
            lines_before += nlines
            if rows:
                yield datekey[:rows].copy(), tod[:rows].copy(), values[:rows].copy()
            del buf, datekey, tod, values, part
            if not block:
                break


def read(path: Path, **options) -> Recording:
    chunk = int(options.pop("chunk_bytes", DEFAULT_CHUNK))
    if options:
        raise DataError(f"format {FORMAT} takes only 'chunk_bytes', got {sorted(options)}", path=path)
    times, vals = [], []
    last_key, day, t0 = None, 0, None
    for key, tod, v in iter_chunks(path, chunk):
        change = np.concatenate([[last_key is not None and key[0] != last_key], key[1:] != key[:-1]])
        days = day + np.cumsum(change)
        day, last_key = int(days[-1]), int(key[-1])
        t = tod + 86400.0 * days
        if t0 is None:
            t0 = t[0]
        times.append(t - t0)
        vals.append(v)
    if not times:
        raise DataError("no data lines (expected 'DD/MM/YY HH:MM:SS.ffffff, 9 values')", path=path)
    t = np.concatenate(times)
    del times
    v = np.concatenate(vals)
    del vals
    stream = ImuStream("imu0", t, gyro=v[:, 0:3], accel=v[:, 3:6] * G0, mag=v[:, 6:9], mag_unit="gauss",
                       placement="foot", nominal_rate_hz=None)
    src = SourceInfo(str(path), FORMAT, attribution="YEI 3-Space data-logging sensor")
    return finish(Recording((stream,), source=src, metadata={"sensor_model": "yei-3space"}))


register(Reader(FORMAT, "YEI 3-Space data-logging text (date/time stamp + 9 values), streamed", sniff, read))
