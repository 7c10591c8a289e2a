"""footnav's own HDF5 recordings (see :mod:`footnav.data.native`)."""

from __future__ import annotations

from pathlib import Path

from footnav.data import native
from footnav.data.readers import Reader, register


def _sniff(path: Path) -> bool:
    """A ``.h5`` file with the HDF5 signature is ours to read: a corrupt or foreign
    one then gets the native reader's own error (bad header, not a footnav
    recording) instead of "unrecognised format"."""
    return path.suffix.lower() in (".h5", ".hdf5") and (native.is_hdf5(path) or native.is_native(path))


def _read(path: Path, **options):
    if options:
        raise native.DataError(f"the native format takes no reader options (got {', '.join(sorted(options))})",
                               path=path)
    return native.read_recording(path)  # validates like every other reader, naming this file


register(Reader("native", "footnav HDF5 recording", _sniff, _read))
