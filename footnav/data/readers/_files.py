"""Why an input file cannot be read, in words (no heavy imports: the CLI asks
before any reader module is loaded)."""

from __future__ import annotations

from pathlib import Path


def input_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be opened for reading, in words (``None`` if it can):
    missing, a broken or looping symbolic link, a folder, permission denied."""
    import errno
    import os

    path = Path(path)
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "symbolic link loop (the link points back to itself)"
        if exc.errno == errno.ENOENT:
            if path.is_symlink():
                return f"broken symbolic link (points to {os.readlink(path)}, which does not exist)"
            return "no such file"
        if exc.errno in (errno.EACCES, errno.EPERM):
            return "cannot read file (permission denied)"
        return f"cannot read file ({exc.strerror})"
    if path.is_dir():
        return "is a folder, not a recording file"
    if not path.is_file():  # reading a pipe blocks and a device never ends
        return "is not a regular file (a pipe or a device); give a file"
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EPERM):
            return "cannot read file (permission denied)"
        return f"cannot read file ({exc.strerror})"
    return None
