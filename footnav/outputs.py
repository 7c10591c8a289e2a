"""Writing outputs safely: atomically, and never over an existing file unless asked.

Every file footnav writes goes through :func:`atomic_output`: the content is written
to a temporary file in the target's folder and moved into place with
:func:`os.replace`, so a reader never sees half a file and an interrupted run leaves
the old file (if any) intact.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from footnav.errors import FootnavError, OutputExistsError

TRAJECTORY_CSV_HEADER = "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance"


def check_writable(path: str | Path, force: bool = False) -> Path:
    """Raise :class:`OutputExistsError` if ``path`` exists and ``force`` is false."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(path)
    if not path.parent.exists():
        raise FootnavError(f"{path}: folder {path.parent} does not exist")
    return path


@contextlib.contextmanager
def atomic_output(path: str | Path, force: bool = False, mode: str = "w") -> Iterator:
    """Open a temporary file next to ``path``; on success move it onto ``path``.

    ``mode`` is ``"w"`` (text) or ``"wb"`` (binary). Yields the open file object.
    The existence check is repeated just before the move, so a file that appeared
    meanwhile is not overwritten either.
    """
    path = check_writable(path, force)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": ""} if "b" not in mode else {})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        _replace(tmp, path, force)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | Path, force: bool = False, suffix: str = "") -> Iterator[Path]:
    """Like :func:`atomic_output` but yields a temporary *path* for libraries that
    open files themselves (h5py, matplotlib)."""
    path = check_writable(path, force)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        _replace(tmp, path, force)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _replace(tmp: str, path: Path, force: bool) -> None:
    if not force and path.exists():
        raise OutputExistsError(path)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
    os.replace(tmp, path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_trajectory_csv(traj, path: str | Path, force: bool = False) -> Path:
    """Write a :class:`~footnav.data.model.Trajectory` as CSV, one row per sample.

    Columns: ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance`` (s, NED m, NED m/s, quaternion
    w-x-y-z body → NED, stance 0/1).
    """
    table = np.column_stack(
        [traj.t, traj.position, traj.velocity, traj.attitude, traj.stance.astype(float)]
    )
    fmt = ["%.6f"] + ["%.6f"] * 6 + ["%.9f"] * 4 + ["%d"]
    with atomic_output(path, force) as fh:
        np.savetxt(fh, table, delimiter=",", fmt=fmt, header=TRAJECTORY_CSV_HEADER, comments="")
    return Path(path)
