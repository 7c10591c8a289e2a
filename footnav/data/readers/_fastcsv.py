"""Fast parsing of the numeric block of a delimited text file (numba).

:func:`parse_numeric` turns the bytes after a header into an ``(N, ncols)``
float64 array in one pass, or raises :class:`~footnav.errors.DataError` naming the
line and column of the first field it cannot read (a truncated last line, a
missing or extra column, a stray character).

Numbers are read with the exact "fast path" of decimal → binary conversion: a
mantissa of the first 19 significant digits times a power of ten.
When the mantissa is below 2**53 and the exponent within ±22 (every sensor file
we know) the result is correctly rounded, i.e. identical to :func:`float`; longer
mantissas or larger exponents cost one extra rounding (at most ~2 ulp).
``nan``/``inf`` (any case, optional sign) are accepted so that validation can
name the sample; an empty field is an error.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numba
import numpy as np

from footnav.data.readers._files import input_problem
from footnav.errors import DataError

_POW10 = np.array([float(f"1e{k}") for k in range(309)])  # correctly rounded powers of ten

# status codes returned by the kernel
_OK, _BAD_CHAR, _FEW_COLS, _MANY_COLS, _EMPTY_FIELD = 0, 1, 2, 3, 4


@numba.njit(cache=True, nogil=True)
def scan_number(buf, pos, n, pow10):
    """(value, new_pos, ok) of the decimal number at ``pos`` of ``buf`` (uint8,
    ``n`` bytes): ``[+-]digits[.digits][(e|E)[+-]digits]`` as a mantissa of its
    first 18 significant digits times a power of ten (``pow10`` = :data:`_POW10`). The scanner for readers whose lines are not plain delimited
    rows (YEI logs); :func:`parse_numeric` inlines the same steps in its kernels."""
    neg = False
    if pos < n and (buf[pos] == 45 or buf[pos] == 43):
        neg = buf[pos] == 45
        pos += 1
    mant = np.int64(0)
    ndig = 0
    digits = 0
    exp10 = 0
    while pos < n and 48 <= buf[pos] <= 57:
        digits += 1
        if ndig < 18:
            mant = mant * 10 + (buf[pos] - 48)
            if mant != 0:
                ndig += 1
        else:
            exp10 += 1
        pos += 1
    if pos < n and buf[pos] == 46:
        pos += 1
        while pos < n and 48 <= buf[pos] <= 57:
            digits += 1
            if ndig < 18:
                mant = mant * 10 + (buf[pos] - 48)
                if mant != 0:
                    ndig += 1
                exp10 -= 1
            pos += 1
    if digits == 0:
        return 0.0, pos, False
    if pos < n and (buf[pos] == 101 or buf[pos] == 69):
        pos += 1
        eneg = False
        if pos < n and (buf[pos] == 45 or buf[pos] == 43):
            eneg = buf[pos] == 45
            pos += 1
        e = 0
        ed = 0
        while pos < n and 48 <= buf[pos] <= 57:
            if e < 10000:
                e = e * 10 + (buf[pos] - 48)
            ed += 1
            pos += 1
        if ed == 0:
            return 0.0, pos, False
        exp10 += -e if eneg else e
    while mant != 0 and mant % 10 == 0 and exp10 < 0:
        mant //= 10
        exp10 += 1
    v = float(mant)
    k = exp10
    while k < -308:
        v /= 1e308
        k += 308
    if k > 308:
        v = np.inf if mant != 0 else 0.0
    elif k < 0:
        v /= pow10[-k]
    elif k > 0:
        v *= pow10[k]
    return (-v if neg else v), pos, True


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _parse_kernel(buf, pos, ncols, delim, alt_delim, out, pow10):
    """Parse rows from ``buf[pos:]`` into ``out`` (flat, row-major).

    Returns (n_rows, status, error_row, error_col, error_pos). ``alt_delim`` is a
    second accepted separator (pass ``delim`` again for none); spaces and tabs
    around fields are skipped when neither separator is one of them. Up to 19
    digits go into an unsigned 64-bit mantissa; trailing zeros of the fraction are
    stripped so ``5.695000000000000000e+03`` is exact.
    """
    n = buf.shape[0]
    row = 0
    maxrows = out.shape[0] // ncols
    while pos < n:
        c = buf[pos]
        if c == 10 or c == 13:
            pos += 1
            continue
        if row >= maxrows:
            return row, _MANY_COLS, row, 0, pos
        base = row * ncols
        col = 0
        while True:
            c = buf[pos] if pos < n else np.uint8(10)
            while (c == 32 or c == 9) and c != delim and c != alt_delim:
                pos += 1
                c = buf[pos] if pos < n else np.uint8(10)
            neg = c == 45
            if neg or c == 43:
                pos += 1
            mant = np.uint64(0)
            digits = 0
            sig = 0  # significant digits in mant (leading zeros do not count)
            exp10 = 0
            last = np.uint8(1)
            while pos < n:
                d = np.uint8(buf[pos] - np.uint8(48))
                if d > 9:
                    break
                if sig < 19:
                    mant = mant * np.uint64(10) + np.uint64(d)
                    sig += mant != 0
                else:
                    exp10 += 1
                digits += 1
                pos += 1
            if pos < n and buf[pos] == 46:
                pos += 1
                while pos < n:
                    d = np.uint8(buf[pos] - np.uint8(48))
                    if d > 9:
                        break
                    if sig < 19:
                        mant = mant * np.uint64(10) + np.uint64(d)
                        sig += mant != 0
                        exp10 -= 1
                        last = d
                    digits += 1
                    pos += 1
            special = False
            value = 0.0
            if digits == 0:
                p = pos
                if p + 2 < n and (buf[p] | 32) == 110 and (buf[p + 1] | 32) == 97 and (buf[p + 2] | 32) == 110:
                    value = np.nan
                    pos = p + 3
                    special = True
                elif p + 2 < n and (buf[p] | 32) == 105 and (buf[p + 1] | 32) == 110 and (buf[p + 2] | 32) == 102:
                    value = -np.inf if neg else np.inf
                    pos = p + 3
                    if pos + 4 < n and (buf[pos] | 32) == 105:  # "infinity"
                        pos += 5
                    special = True
                elif pos >= n or buf[pos] == delim or buf[pos] == alt_delim or buf[pos] == 10 or buf[pos] == 13:
                    return row, _EMPTY_FIELD, row, col, pos
                else:
                    return row, _BAD_CHAR, row, col, pos
            if not special and pos < n and (buf[pos] | 32) == 101:
                pos += 1
                eneg = False
                if pos < n and (buf[pos] == 45 or buf[pos] == 43):
                    eneg = buf[pos] == 45
                    pos += 1
                e = 0
                ed = 0
                while pos < n:
                    d = np.uint8(buf[pos] - np.uint8(48))
                    if d > 9:
                        break
                    if e < 10000:
                        e = e * 10 + d
                    ed += 1
                    pos += 1
                if ed == 0:
                    return row, _BAD_CHAR, row, col, pos
                exp10 += -e if eneg else e
            if special:
                pass
            else:
                if last == 0:
                    while mant != 0 and mant % np.uint64(10) == 0 and exp10 < 0:
                        mant //= np.uint64(10)
                        exp10 += 1
                value = float(mant)
            if special:
                pass
            elif exp10 < 0:
                k = -exp10
                while k > 308:
                    value /= 1e308
                    k -= 308
                value /= pow10[k]
            elif exp10 > 0:
                if exp10 > 308:
                    value = np.inf if mant != 0 else 0.0
                else:
                    value *= pow10[exp10]
            if neg and not special:
                value = -value
            c = buf[pos] if pos < n else np.uint8(10)
            while (c == 32 or c == 9) and c != delim and c != alt_delim:
                pos += 1
                c = buf[pos] if pos < n else np.uint8(10)
            if c != delim and c != alt_delim and c != 10 and c != 13:
                return row, _BAD_CHAR, row, col, pos  # a stray character inside this field
            if col < ncols:
                out[base + col] = value
            col += 1
            if c == delim or c == alt_delim:
                pos += 1
                if col >= ncols:
                    return row, _MANY_COLS, row, col, pos
                continue
            if c == 10 or c == 13:
                if col != ncols:
                    return row, _FEW_COLS if col < ncols else _MANY_COLS, row, col, pos
                if c == 13:
                    pos += 1
                if pos < n and buf[pos] == 10:
                    pos += 1
                break
        row += 1
    return row, _OK, -1, -1, pos


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _fast_rows(buf, end, ncols, delim, out, pow10):
    """The common case, fast: plain rows (``-?digits[.digits][e±digits]`` fields
    joined by exactly ``delim``, ``\\n`` or ``\\r\\n`` endings) of ``buf[:end]``, where
    ``buf[end - 1]`` is a newline, so no scan needs a bounds check (every one stops
    at the newline). Returns (rows, pos): it stops at the start of the first row
    that is not plain, and :func:`_parse_kernel` takes over from there."""
    pos = 0
    row = 0
    while pos < end:
        start = pos
        base = row * ncols
        ok = True
        for col in range(ncols):
            c = buf[pos]
            neg = c == 45
            if neg:
                pos += 1
            mant = np.uint64(0)
            digits = 0
            sig = 0  # significant digits in mant (leading zeros do not count)
            exp10 = 0
            while True:
                d = np.uint8(buf[pos] - np.uint8(48))
                if d > 9:
                    break
                if sig < 19:
                    mant = mant * np.uint64(10) + np.uint64(d)
                    sig += mant != 0
                else:
                    exp10 += 1
                digits += 1
                pos += 1
            last = np.uint8(1)
            if buf[pos] == 46:
                pos += 1
                while True:
                    d = np.uint8(buf[pos] - np.uint8(48))
                    if d > 9:
                        break
                    if sig < 19:
                        mant = mant * np.uint64(10) + np.uint64(d)
                        sig += mant != 0
                        exp10 -= 1
                        last = d
                    digits += 1
                    pos += 1
            if digits == 0:
                ok = False
                break
            if (buf[pos] | 32) == 101:
                pos += 1
                eneg = buf[pos] == 45
                if eneg or buf[pos] == 43:
                    pos += 1
                e = 0
                ed = 0
                while True:
                    d = np.uint8(buf[pos] - np.uint8(48))
                    if d > 9:
                        break
                    if e < 10000:
                        e = e * 10 + d
                    ed += 1
                    pos += 1
                if ed == 0:
                    ok = False
                    break
                exp10 += -e if eneg else e
            if last == 0:
                while mant != 0 and mant % np.uint64(10) == 0 and exp10 < 0:
                    mant //= np.uint64(10)
                    exp10 += 1
            v = float(mant)
            if exp10 < 0:
                if exp10 < -308:
                    ok = False
                    break
                v /= pow10[-exp10]
            elif exp10 > 0:
                if exp10 > 308:
                    ok = False
                    break
                v *= pow10[exp10]
            out[base + col] = -v if neg else v
            c = buf[pos]
            if col < ncols - 1:
                if c != delim:
                    ok = False
                    break
                pos += 1
            else:
                if c == 13:
                    pos += 1
                    c = buf[pos]
                if c != 10:
                    ok = False
                    break
                pos += 1
        if not ok:
            return row, start
        row += 1
    return row, pos


@numba.njit(cache=True, nogil=True)
def _last_newline_end(buf) -> int:
    """Index just past the last ``\\n`` (0 if none)."""
    i = buf.shape[0]
    while i > 0 and buf[i - 1] != 10:
        i -= 1
    return i


@numba.njit(cache=True, nogil=True)
def count_newlines(buf) -> int:
    """Number of ``\n`` bytes (without allocating a mask as ``buf == 10`` would)."""
    c = 0
    for i in range(buf.shape[0]):
        if buf[i] == 10:
            c += 1
    return c


@numba.njit(cache=True, nogil=True)
def _next_line_start(buf, i) -> int:
    """Index just past the first ``\\n`` at or after ``i`` (``len(buf)`` if none)."""
    n = buf.shape[0]
    while i < n and buf[i] != 10:
        i += 1
    return min(i + 1, n)


@numba.njit(cache=True, nogil=True)
def _parse_chunk(buf, lo, hi, ncols, delim, alt_delim, out, pow10):
    """Rows of ``buf[lo:hi]`` (a run of whole lines) into ``out``: the fast path,
    then :func:`_parse_kernel` from the first row that is not plain. Returns
    (n_rows, status)."""
    sub = buf[lo:hi]
    fast, pos = 0, 0
    if alt_delim == delim:
        fast, pos = _fast_rows(sub, _last_newline_end(sub), ncols, delim, out, pow10)
    nrows, status, erow, ecol, epos = _parse_kernel(sub, pos, ncols, delim, alt_delim, out[fast * ncols :], pow10)
    return nrows + fast, status


PARALLEL_MIN_BYTES = 8 << 20
PARALLEL_CHUNK_BYTES = 4 << 20
_POOL = None  # (pid, ThreadPoolExecutor)
_POOL_LOCK = threading.Lock()


def _workers() -> int:
    import os

    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, min(n, 8))


def _pool():
    """The reader's thread pool, made on first use and again in a forked child
    (whose copy of the parent's pool has no threads and would never run a job)."""
    global _POOL
    import os

    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid():
            from concurrent.futures import ThreadPoolExecutor

            _POOL = (os.getpid(), ThreadPoolExecutor(max_workers=_workers(), thread_name_prefix="footnav-csv"))
        return _POOL[1]


def _parse_parallel(buf, ncols: int, d: int, a: int, nchunks: int):
    """The numeric block parsed in ``nchunks`` newline-aligned chunks on the pool's threads
    (the numba kernels release the GIL), or ``None`` if any chunk is not clean
    (bad row, lone-CR line endings): the caller then runs the serial parser, which
    also produces the error message, so errors read exactly as without threads.

    Chunk ``i`` writes its rows from output row ``sum(newlines of chunks < i)``;
    each chunk but the last ends in ``\\n`` so it has at most as many rows as
    newlines, and blank lines leave gaps that are closed afterwards."""
    n = buf.shape[0]
    bounds = [0]
    for k in range(1, nchunks):
        b = int(_next_line_start(buf, max(bounds[-1], n * k // nchunks)))
        if b > bounds[-1] and b < n:
            bounds.append(b)
    bounds.append(n)
    chunks = list(zip(bounds[:-1], bounds[1:]))
    pool = _pool()
    counts = list(pool.map(lambda c: int(count_newlines(buf[c[0] : c[1]])), chunks))
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    out = np.empty((int(offsets[-1]) + 1) * ncols, dtype=np.float64)

    def work(i):
        lo, hi = chunks[i]
        dest = out[offsets[i] * ncols : (offsets[i] + counts[i] + 1) * ncols]
        return _parse_chunk(buf, lo, hi, ncols, d, a, dest, _POW10)

    results = list(pool.map(work, range(len(chunks))))
    last = len(chunks) - 1
    if any(st != _OK for _, st in results) or any(r > counts[i] for i, (r, _) in enumerate(results) if i < last):
        return None
    row = 0
    for i, (r, _) in enumerate(results):  # close gaps left by blank lines (rare)
        if row != offsets[i] and r:
            out[row * ncols : (row + r) * ncols] = out[offsets[i] * ncols : (offsets[i] + r) * ncols].copy()
        row += r
    return out[: row * ncols].reshape(row, ncols)


def parse_numeric(
    data: bytes,
    ncols: int,
    *,
    delimiter: str = ",",
    alt_delimiter: str | None = None,
    path: str | Path | None = None,
    first_line: int = 1,
    columns: list[str] | None = None,
    parallel: bool | None = None,
) -> np.ndarray:
    """Parse a block of numeric text rows into an ``(N, ncols)`` float64 array.

    ``first_line`` is the 1-based file line number of the first byte of ``data``
    (for error messages); ``columns`` their names (ditto). Blank lines are skipped.
    Raises :class:`DataError` naming the line and column of the first bad field.

    ``parallel`` (default: from :data:`PARALLEL_MIN_BYTES` = 8 MiB up) parses
    newline-aligned chunks on one thread per core; the result and any error are
    identical to the serial parse (``parallel=False``).
    """
    buf = np.frombuffer(data, dtype=np.uint8)
    if ncols < 1:
        raise DataError("no columns to read", path=path)
    d = ord(delimiter)
    a = ord(alt_delimiter) if alt_delimiter else d
    if parallel is None:
        parallel = buf.shape[0] >= PARALLEL_MIN_BYTES
    nworkers = _workers() if parallel else 1
    if nworkers > 1:  # more chunks than threads: a core busy elsewhere slows only its share
        nchunks = max(nworkers, min(64, buf.shape[0] // PARALLEL_CHUNK_BYTES))
        values = _parse_parallel(buf, ncols, d, a, nchunks)
        if values is not None:
            return values
    nlines = int(count_newlines(buf)) + 1
    out = np.empty(nlines * ncols, dtype=np.float64)
    fast, pos = 0, 0
    if a == d:
        fast, pos = _fast_rows(buf, _last_newline_end(buf), ncols, d, out, _POW10)
    nrows, status, erow, ecol, epos = _parse_kernel(buf, pos, ncols, d, a, out[fast * ncols :], _POW10)
    nrows += fast
    if status == _OK:
        return out[: nrows * ncols].reshape(nrows, ncols)
    if status != _OK:
        line = first_line + int(np.count_nonzero(buf[:epos] == 10))
        # a newline consumed as end of the offending row belongs to that row
        if epos > 0 and epos <= len(buf) and buf[epos - 1] == 10 and status in (_FEW_COLS, _MANY_COLS):
            line -= 1
        name = None
        if columns is not None and 0 <= ecol < len(columns):
            name = columns[ecol]
        elif ecol >= 0:
            name = f"#{ecol + 1}"
        last = epos >= len(buf) or not buf[epos:].tobytes().strip()
        if status == _FEW_COLS:
            what = f"row has {ecol} of {ncols} columns" + (" (file truncated?)" if last else "")
            raise DataError(what, path=path, line=line, column=columns[ecol] if columns and ecol < len(columns) else None)
        if status == _MANY_COLS:
            raise DataError(f"row has more than the {ncols} columns of the header", path=path, line=line)
        lo = epos
        while lo > 0 and buf[lo - 1] not in (10, ord(delimiter)):
            lo -= 1
        hi = epos
        while hi < len(buf) and buf[hi] not in (10, 13, d, a):
            hi += 1
        token = buf[lo:hi].tobytes().decode("utf-8", "replace")[:40]
        if status == _EMPTY_FIELD:
            raise DataError("empty field where a number was expected", path=path, line=line, column=name)
        raise DataError(f"not a number: {token!r}", path=path, line=line, column=name)
    return out[: nrows * ncols].reshape(nrows, ncols)


def split_header(data: bytes, n_header_lines: int, path: str | Path | None = None) -> tuple[list[str], memoryview]:
    """The first ``n_header_lines`` decoded lines and the remaining bytes."""
    pos = 0
    lines = []
    for _ in range(n_header_lines):
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise DataError(f"file ends inside its {n_header_lines}-line header", path=path, line=len(lines) + 1)
        try:
            lines.append(data[pos:nl].decode("utf-8-sig").rstrip("\r"))
        except UnicodeDecodeError:
            raise DataError("header is not text (binary file?)", path=path, line=len(lines) + 1) from None
        pos = nl + 1
    return lines, memoryview(data)[pos:]  # no copy of a big body


MMAP_MIN_BYTES = 1 << 20
_BOM = b"\xef\xbb\xbf"


def _normalise(data):
    """A leading UTF-8 byte-order mark dropped, and lone-CR line endings (classic
    Mac) turned into ``\n``: every reader then sees plain lines. Clean data is
    returned as is (no copy)."""
    if data[:3] == _BOM:
        data = bytes(data[3:])
    if data.find(b"\n", 0, 1 << 16) < 0 and data.find(b"\r", 0, 1 << 16) >= 0:
        data = bytes(data).replace(b"\r", b"\n")
    return data


def read_bytes(path: str | Path):
    """The file's bytes: ``bytes`` for small files, a read-only ``mmap`` (no copy;
    supports ``find``, slicing and the buffer protocol) from 1 MiB up. The map is
    closed when the last reference goes. A BOM or lone-CR line endings are
    normalised (:func:`_normalise`; a copy then)."""
    try:
        size = Path(path).stat().st_size
        if size >= MMAP_MIN_BYTES:
            import mmap

            with open(path, "rb") as fh:
                flags = mmap.MAP_SHARED | getattr(mmap, "MAP_POPULATE", 0)
                try:
                    return _normalise(mmap.mmap(fh.fileno(), 0, flags=flags, prot=mmap.PROT_READ))
                except (AttributeError, TypeError, ValueError, OSError):
                    return _normalise(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ))
        return _normalise(Path(path).read_bytes())
    except OSError:
        raise DataError(input_problem(path) or "cannot read file", path=path) from None


def head(path: str | Path, n: int = 4096) -> bytes:
    """First ``n`` bytes of a file (for sniffing; normalised as :func:`read_bytes`
    does); ``b""`` if unreadable."""
    try:
        with open(path, "rb") as fh:
            return _normalise(fh.read(n))
    except OSError:
        return b""
