"""The threaded (chunked) numeric parser gives bit-identical values and the same
errors, line numbers included, as the serial one."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.readers._fastcsv import _parse_parallel, parse_numeric
from footnav.errors import DataError


def _lines(n=20000, seed=1):
    rng = np.random.default_rng(seed)
    v = np.column_stack([np.arange(n) / 200.0 + rng.normal(0, 2e-6, n), rng.normal(0, 3, (n, 5))])
    return [",".join(f"{x:.9g}" for x in r) for r in v]


def _outcome(body: bytes, parallel: bool, **kw):
    try:
        return parse_numeric(body, 6, parallel=parallel, first_line=2, columns=list("tabcde"), **kw), None
    except DataError as e:
        return None, (str(e), e.line, e.column)


def _same(body: bytes, **kw):
    ser, ser_err = _outcome(body, False, **kw)
    par, par_err = _outcome(body, True, **kw)
    assert par_err == ser_err
    if ser is not None:
        assert par.shape == ser.shape and par.tobytes() == ser.tobytes()
        buf = np.frombuffer(body, np.uint8)
        d = ord(kw.get("delimiter", ","))
        a = ord(kw.get("alt_delimiter") or kw.get("delimiter", ","))
        for k in (2, 3, 7):  # chunk counts beyond this machine's cores too
            got = _parse_parallel(buf, 6, d, a, k)
            assert got.tobytes() == ser.tobytes()
    return ser, ser_err


def test_parallel_values_bit_identical_to_serial_and_to_float():
    lines = _lines()
    body = ("\n".join(lines) + "\n").encode()
    got, err = _same(body)
    assert err is None
    want = np.array([[float(x) for x in ln.split(",")] for ln in lines])
    assert got.tobytes() == want.tobytes()
    _same(("\r\n".join(lines)).encode())  # CRLF, no final newline
    _same(("\n".join(lines)).replace(",", ";").encode(), delimiter=";")
    _same(("\n".join(lines)).replace(",", ";", 5000).encode(), alt_delimiter=";")


def test_parallel_irregular_rows_match_serial():
    lines = _lines()
    lines[3] = " " + lines[3].replace(",", " , ", 2)  # not plain: the kernel takes over
    lines[9000] = ""
    lines[9001] = "\r"
    lines[12000] = "NaN," + lines[12000].split(",", 1)[1]
    lines[15000] = "+" + lines[15000].replace(",", ",-inf,", 1).rsplit(",", 1)[0]
    got, err = _same(("\n".join(lines) + "\n\n\n").encode())
    assert err is None and got.shape == (19998, 6)
    assert np.isnan(got[11998, 0]) and got[14998, 1] == -np.inf


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace(",", ",x", 1), "not a number"),
        (lambda s: s.rsplit(",", 1)[0], "5 of 6 columns"),
        (lambda s: s + ",1", "more than the 6 columns"),
        (lambda s: s.replace(",", ",,", 1), "empty field"),
    ],
)
def test_parallel_error_far_into_file_names_same_line(edit, message):
    lines = _lines()
    lines[17321] = edit(lines[17321])
    lines[18000] = lines[18000].replace(",", ",y", 1)  # a later error must not win
    _, err = _same(("\n".join(lines) + "\n").encode())
    assert err is not None and message in err[0]
    assert err[1] == 17321 + 2  # first_line=2


def test_parallel_truncated_last_row_and_lone_cr_endings_match_serial():
    lines = _lines()
    _, err = _same(("\n".join(lines)[:-7]).encode())
    assert err is None or err[1] == 20001
    _same(("\r".join(lines) + "\r").encode())  # old-Mac endings: chunking falls back to serial


def test_parallel_mixed_cr_endings_inside_a_chunk_match_serial():
    lines = _lines()
    body = "\n".join(lines[:3000]) + "\r" + "\r".join(lines[3000:6000]) + "\n" + "\n".join(lines[6000:]) + "\n"
    _same(body.encode())  # chunk 1 has more rows than newlines: serial decides


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_parallel_parse_works_in_a_forked_child():
    import multiprocessing as mp

    body = ("\n".join(_lines(4000)) + "\n").encode()
    want = parse_numeric(body, 6, parallel=True)  # the parent's pool exists now
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(parse_numeric, (body, 6), {"parallel": True}).get(timeout=60)
    assert got.tobytes() == want.tobytes()
