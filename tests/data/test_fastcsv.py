"""The numba CSV parser agrees with Python's float and names the right line and
column when it fails."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.readers._fastcsv import parse_numeric
from footnav.errors import DataError


def _text(n=5000, seed=0):
    v = np.random.default_rng(seed).normal(0, 3, (n, 4))
    return v, "\n".join(",".join(f"{x:.9g}" for x in r) for r in v) + "\n"


def test_values_equal_python_float():
    v, text = _text()
    got = parse_numeric(text.encode(), 4)
    want = np.array([[float(x) for x in ln.split(",")] for ln in text.splitlines()])
    np.testing.assert_array_equal(got, want)
    # blank lines and CRLF endings are tolerated
    crlf = text.replace("\n", "\r\n").replace("\r\n", "\r\n\r\n", 7)
    np.testing.assert_array_equal(parse_numeric(crlf.encode(), 4), want)


def test_error_names_line_and_column():
    v, text = _text()
    lines = text.splitlines()
    lines[3999] = lines[3999].replace(",", ",x", 1)
    with pytest.raises(DataError) as e:
        parse_numeric(("\n".join(lines) + "\n").encode(), 4, columns=list("abcd"), first_line=2)
    assert e.value.line == 4001 and e.value.column == "b"
    lines = text.splitlines()
    lines[-1] = lines[-1][:5]
    with pytest.raises(DataError, match="truncated") as e:
        parse_numeric("\n".join(lines).encode(), 4)
    assert e.value.line == 5000


def test_special_values_and_long_mantissas():
    text = b"nan,-inf,Infinity,+1.5\n5.695000000000000000e+03,2.848001120000000146e+01,-0.0,1e-320\n"
    got = parse_numeric(text, 4)
    assert np.isnan(got[0, 0]) and got[0, 1] == -np.inf and got[0, 2] == np.inf and got[0, 3] == 1.5
    assert got[1, 0] == 5695.0 and got[1, 1] == pytest.approx(28.4800112, rel=1e-16)
    assert got[1, 3] == pytest.approx(1e-320, rel=1e-3)
    with pytest.raises(DataError, match="empty field"):
        parse_numeric(b"1,,2,3\n", 4)
