"""Writing outputs safely: checked first, written atomically, never over an existing
file unless asked, and no debris on failure.

Every file footnav writes goes through :func:`atomic_output` (text or bytes) or
:func:`atomic_path` (for libraries that open the file themselves: h5py,
matplotlib):

1. the destination is checked before any work (:func:`check_writable`,
   :func:`check_folder`): its folder exists, is a folder and is writable; the path
   is not a folder; an existing file is replaced only with ``force``;
2. the content goes to a hidden temporary file in the destination's folder and is
   moved into place with :func:`os.replace`, so a reader never sees half a file;
3. any failure — an OS error (full disk, permission, read-only file system, ...),
   an exception from h5py, Ctrl-C, or SIGTERM/SIGHUP arriving during the write —
   removes the temporary file; OS errors become one :class:`OutputError` line.

``need_bytes`` makes the writer check the free space first: HDF5 writers pass an
upper bound of their size, because h5py hitting a full disk can leave a file it
cannot close (and has crashed the interpreter on exit).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from footnav.errors import OutputError, OutputExistsError

TRAJECTORY_CSV_HEADER = "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance"

#: temporary files being written right now (removed by the signal handler)
_PENDING: set[str] = set()
_PENDING_LOCK = threading.Lock()
_CLEANUP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _check_parent(path: Path) -> None:
    parent = _parent(path)
    if not parent.exists():
        raise OutputError(f"{path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: folder {parent} is not writable")


def check_writable(path: str | Path, force: bool = False) -> Path:
    """Check that a file can be written at ``path``, before any work is done.

    :class:`OutputError` if ``path`` is a folder or its folder is missing or not
    writable; :class:`OutputExistsError` if it exists and ``force`` is false.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name (--force does not replace folders)")
    if (path.exists() or path.is_symlink()) and not force:
        raise OutputExistsError(path)
    _check_parent(path)
    return path


def check_folder(path: str | Path, files: Iterable[str] = (), force: bool = False) -> Path:
    """Check that ``path`` can be (or is) an output folder receiving ``files``.

    An existing ``path`` must be a writable folder, and each of ``files`` in it
    must be writable as by :func:`check_writable`; a missing one needs a writable
    parent (it is created later by the writer).
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{path}: exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{path}: folder is not writable")
        for name in files:
            check_writable(path / name, force)
    else:
        _check_parent(path)
    return path


def check_distinct(*paths: str | Path | None) -> None:
    """:class:`OutputError` if two outputs of one command are the same path (or one
    is a file inside the other, a folder output)."""
    given = [Path(p).resolve() for p in paths if p is not None]
    for i, a in enumerate(given):
        for b in given[i + 1 :]:
            if a == b or a in b.parents or b in a.parents:
                raise OutputError(f"outputs collide: {a} and {b}")


def check_free_space(path: str | Path, need_bytes: int) -> None:
    """:class:`OutputError` if the file system of ``path``'s folder has fewer than
    ``need_bytes`` free (plus 1 MiB of headroom)."""
    path = Path(path)
    try:
        free = shutil.disk_usage(_parent(path)).free
    except OSError:
        return
    if free < need_bytes + (1 << 20):
        raise OutputError(f"{path}: not enough disk space: needs up to {_mb(need_bytes)}, {_mb(free)} free")


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def os_error_message(path: str | Path, exc: BaseException) -> str:
    """One line for an OS error met while writing ``path``: the cause in words."""
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code is None:  # h5py puts the errno in its message text
        for c, marker in ((errno.ENOSPC, "No space left"), (errno.EDQUOT, "quota"), (errno.EACCES, "ermission denied"),
                          (errno.EROFS, "Read-only file system"), (errno.EIO, "Input/output error")):
            if marker in text:
                code = c
                break
    reason = {
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "disk quota exceeded",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
        errno.EROFS: "the file system is read-only",
        errno.EISDIR: "is a folder, expected a file",
        errno.ENOTDIR: "a part of the path is not a folder",
        errno.ENOENT: "its folder disappeared",
        errno.EIO: "input/output error (failing disk?)",
        errno.EFBIG: "file too large for the file system",
        errno.ENAMETOOLONG: "file name too long",
    }.get(code) or " ".join(text.split())[:160]
    return f"{path}: cannot write: {reason} (nothing was written)"


class _Terminated(SystemExit):
    """Raised in the main thread by SIGTERM/SIGHUP during a write, after the
    pending temporary files are gone."""


def _remove_pending() -> None:
    with _PENDING_LOCK:
        pending = list(_PENDING)
    for tmp in pending:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


#: the last SIGTERM/SIGHUP the handler saw (0: none), for :func:`exit_if_signalled`
_SIGNALLED = 0


def _on_signal(signum, frame):  # noqa: ARG001 - signal API
    global _SIGNALLED
    _SIGNALLED = signum
    _remove_pending()
    raise _Terminated(128 + signum)


def exit_if_signalled() -> None:
    """Raise ``SystemExit(128 + signal)`` if SIGTERM/SIGHUP arrived. A handler's
    exception raised while compiled code runs a Python callback (numba's) can be
    swallowed there; a long loop of short runs (tuning) calls this between runs so
    the signal still ends it."""
    if _SIGNALLED:
        raise _Terminated(128 + _SIGNALLED)


def exit_cleanly_on_signals() -> None:
    """Make SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` in the main thread
    (where their action is still the default), so ``finally`` blocks and the
    writers' cleanup run, as they do for Ctrl-C. The CLI calls this at start."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in _CLEANUP_SIGNALS:
        with contextlib.suppress(ValueError, OSError):
            if signal.getsignal(sig) in (signal.SIG_DFL, None):
                signal.signal(sig, _on_signal)


@contextlib.contextmanager
def _registered(tmp: str) -> Iterator[None]:
    """Track ``tmp`` so that SIGTERM/SIGHUP remove it (handlers are installed only
    in the main thread and only where the default action, dying, was set)."""
    installed = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _CLEANUP_SIGNALS:
            with contextlib.suppress(ValueError, OSError):
                if signal.getsignal(sig) in (signal.SIG_DFL, None):
                    installed[sig] = signal.signal(sig, _on_signal)
    with _PENDING_LOCK:
        _PENDING.add(tmp)
    try:
        yield
    finally:
        with _PENDING_LOCK:
            _PENDING.discard(tmp)
        for sig, old in installed.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, old)


def _mkstemp(path: Path, suffix: str) -> tuple[int, str]:
    try:
        return tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=_parent(path))
    except OSError as exc:
        raise OutputError(os_error_message(path, exc)) from None


@contextlib.contextmanager
def atomic_output(path: str | Path, force: bool = False, mode: str = "w", need_bytes: int | None = None) -> Iterator:
    """Open a temporary file next to ``path``; on success move it onto ``path``.

    ``mode`` is ``"w"`` (text) or ``"wb"`` (binary). Yields the open file object.
    The existence check is repeated just before the move, so a file that appeared
    meanwhile is not overwritten either. OS errors while writing become one
    :class:`OutputError` line; the temporary file never survives a failure.
    """
    path = check_writable(path, force)
    if need_bytes:
        check_free_space(path, need_bytes)
    fd, tmp = _mkstemp(path, ".tmp")
    try:
        with _registered(tmp):
            try:
                with os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": ""} if "b" not in mode else {})) as fh:
                    yield fh
                    fh.flush()
                    os.fsync(fh.fileno())
                _replace(tmp, path, force)
            except OSError as exc:
                raise OutputError(os_error_message(path, exc)) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)  # gone already after a successful replace


@contextlib.contextmanager
def atomic_path(path: str | Path, force: bool = False, suffix: str = "", need_bytes: int | None = None) -> Iterator[Path]:
    """Like :func:`atomic_output` but yields a temporary *path* for libraries that
    open files themselves (h5py, matplotlib). Their errors that carry an OS cause
    (h5py's ``OSError``/``RuntimeError`` "errno = 28") become :class:`OutputError`."""
    path = check_writable(path, force)
    if need_bytes:
        check_free_space(path, need_bytes)
    fd, tmp = _mkstemp(path, suffix or path.suffix)
    os.close(fd)
    try:
        with _registered(tmp):
            try:
                yield Path(tmp)
                _replace(tmp, path, force)
            except OSError as exc:
                raise OutputError(os_error_message(path, exc)) from None
            except RuntimeError as exc:
                if "errno" in str(exc) or "write failed" in str(exc):
                    raise OutputError(os_error_message(path, exc)) from None
                raise
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _replace(tmp: str, path: Path, force: bool) -> None:
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name (--force does not replace folders)")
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
    with atomic_output(path, force, need_bytes=table.shape[0] * 160) as fh:
        np.savetxt(fh, table, delimiter=",", fmt=fmt, header=TRAJECTORY_CSV_HEADER, comments="")
    return Path(path)


__all__ = [
    "TRAJECTORY_CSV_HEADER",
    "atomic_output",
    "atomic_path",
    "check_distinct",
    "check_folder",
    "check_free_space",
    "check_writable",
    "exit_cleanly_on_signals",
    "exit_if_signalled",
    "os_error_message",
    "write_trajectory_csv",
]
