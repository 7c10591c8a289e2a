"""Readers: every supported file format → :class:`~footnav.data.model.Recording`.

:func:`load_recording` picks the reader by ``format`` or by auto-detection. Each
reader module registers a :class:`Reader` in :data:`READERS` with a ``sniff``
function (cheap: looks at the file name and first bytes/lines only) and a ``read``
function. All unit conversions happen in the readers; their docstrings say which.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from footnav.base import Registry
from footnav.data.model import Recording
from footnav.data.readers._files import input_problem
from footnav.errors import DataError


@dataclass(frozen=True)
class Reader:
    """A file format: its name, a cheap detector and the reader proper.

    ``sniff(path) -> bool`` must not read more than a few KiB; ``read(path, **opts)``
    returns a validated :class:`Recording` or raises :class:`DataError`.
    """

    name: str
    description: str
    sniff: Callable[[Path], bool]
    read: Callable[..., Recording]


#: format name → :class:`Reader` (the one registry mechanism, :class:`footnav.base.Registry`)
READERS: Registry = Registry("format")

# Reader modules, imported on first use; each calls register() at import time.
_MODULES = (
    "footnav.data.readers.native_reader",
    "footnav.data.readers.pyshoe",
    "footnav.data.readers.sensorconnect",
    "footnav.data.readers.xio",
    "footnav.data.readers.openshoe",
    "footnav.data.readers.gaitmap",
    "footnav.data.readers.xsens",
    "footnav.data.readers.yei",
    "footnav.data.readers.generic_csv",  # last: its sniff accepts any table with known names
)


def register(reader: Reader) -> Reader:
    READERS[reader.name] = reader
    return reader


def _load_modules() -> None:
    for mod in _MODULES:
        importlib.import_module(mod)


def available_formats() -> list[str]:
    _load_modules()
    return sorted(READERS)


def detect_format(path: str | Path) -> str:
    """The format name of ``path``; :class:`DataError` if no reader recognises it."""
    _load_modules()
    path = Path(path)
    problem = input_problem(path)
    if problem:
        raise DataError(problem, path=path)
    for reader in READERS.values():
        if reader.sniff(path):
            return reader.name
    raise DataError(
        f"unrecognised file format; pass --format, one of: {', '.join(sorted(READERS))}", path=path
    )


def split_format(format: str) -> tuple[str, dict[str, str]]:
    """``"generic-csv?columns=t=Time,ax=..&units=accel=g"`` → name and options.

    Lets every command pass reader options through ``--format``: options follow a
    ``?`` and are separated by ``&``; each is ``key=value`` (split at the first ``=``).
    """
    name, _, rest = format.partition("?")
    options = {}
    for item in filter(None, rest.split("&")):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise DataError(f"format option {item!r} must be key=value (in --format {format!r})")
        if key.strip() in options:
            raise DataError(f"format option {key.strip()!r} is given twice (in --format {format!r})")
        options[key.strip()] = value.strip()
    return name.strip(), options


def load_recording(path: str | Path, format: str | None = None, **options) -> Recording:
    """Read any supported recording file (format auto-detected unless given).

    ``format`` may carry reader options (see :func:`split_format`); keyword
    ``options`` are passed to the reader as well.
    """
    _load_modules()
    path = Path(path)
    if format is not None and "?" in format:
        format, extra = split_format(format)
        options = {**extra, **options}
    problem = input_problem(path)  # first: sniffing a pipe would block
    if problem:
        raise DataError(problem, path=path)
    if format is None:
        format = detect_format(path)
    if format not in READERS:
        raise DataError(f"unknown format {format!r}; known: {', '.join(sorted(READERS))}", path=path)
    return READERS[format].read(path, **options)


__all__ = ["READERS", "Reader", "available_formats", "detect_format", "load_recording", "register", "split_format"]
