"""footnav's own HDF5 recordings (see :mod:`footnav.data.native`)."""

from __future__ import annotations

from pathlib import Path

from footnav.data import native
from footnav.data.readers import Reader, register


def _sniff(path: Path) -> bool:
    return path.suffix.lower() in (".h5", ".hdf5") and native.is_native(path)


register(Reader("native", "footnav HDF5 recording", _sniff, lambda path, **_: native.read_recording(path)))
