"""Reading a delimited numeric table with named columns: the shared core of the
CSV-like readers (one or more header lines, then a numeric block)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from footnav.data.readers._fastcsv import parse_numeric, read_bytes, split_header
from footnav.errors import DataError


@dataclass(frozen=True)
class Table:
    """Header lines (split into cells), the numeric values and where they start."""

    path: Path
    header: list[list[str]]
    values: np.ndarray
    first_data_line: int

    def column(self, name: str, header_row: int = -1) -> int:
        """Index of the column named ``name`` in header row ``header_row``."""
        row = self.header[header_row]
        if name not in row:
            raise DataError(f"column {name!r} missing (header has {row})", path=self.path,
                            line=len(self.header) + header_row + 1 if header_row < 0 else header_row + 1, column=name)
        return row.index(name)

    def get(self, names: list[str] | tuple[str, ...], header_row: int = -1) -> np.ndarray:
        return self.values[:, [self.column(n, header_row) for n in names]]


def read_table(
    path: Path,
    n_header: int = 1,
    delimiter: str = ",",
    min_rows: int = 2,
    skip_lines: int = 0,
) -> Table:
    """Read ``path``: ``skip_lines`` free-text lines, ``n_header`` header lines split
    on ``delimiter``, then a numeric block of as many columns as the last header."""
    data = read_bytes(path)
    if b"\0" in data[:4096]:
        raise DataError("binary data where a text table was expected", path=path)
    lines, body = split_header(data, skip_lines + n_header, path)
    header = [[c.strip() for c in ln.split(delimiter)] for ln in lines[skip_lines:]]
    ncols = len(header[-1])
    names = header[-1]
    values = parse_numeric(body, ncols, delimiter=delimiter, path=path, first_line=len(lines) + 1, columns=names)
    if len(values) < min_rows:
        raise DataError(f"only {len(values)} data row(s); need at least {min_rows}", path=path)
    return Table(path, header, values, len(lines) + 1)
