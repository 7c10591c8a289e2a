"""Error types. Every error a user can cause is a :class:`FootnavError`.

The CLI prints ``footnav: error: <message>`` for these and exits with status 2;
anything else is a bug in footnav and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class FootnavError(Exception):
    """Base of all errors footnav reports to a user as one line."""


class DataError(FootnavError):
    """Input data is malformed, inconsistent or not what its format claims.

    Parameters
    ----------
    message:
        What is wrong, in words a user understands.
    path:
        The file the problem is in, if any.
    line:
        1-based line number in a text file, if known.
    column:
        Column name, if known.
    sample:
        0-based sample index, if known.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        column: str | None = None,
        sample: int | None = None,
    ) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        self.sample = sample
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.path is not None:
            where.append(self.path)
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.column is not None:
            where.append(f"column {self.column!r}")
        if self.sample is not None:
            where.append(f"sample {self.sample}")
        prefix = ", ".join(where)
        return f"{prefix}: {self.message}" if prefix else self.message


class OutputExistsError(FootnavError):
    """An output file exists and overwriting it was not allowed."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        super().__init__(f"{self.path}: exists; pass --force to overwrite it")


class OutputError(FootnavError):
    """An output cannot be written: its folder is missing or not writable, the path
    is a folder, the disk is full, ... The message names the path and the cause."""


class EstimationError(FootnavError):
    """An estimator could not produce a trustworthy trajectory (for example no stance
    was detected, or a solve diverged). The message names the likely cause."""


class ConfigError(FootnavError):
    """An estimator or command setting is unknown or has an invalid value."""


class EstimatorUnavailable(ConfigError):
    """A registered estimator is not part of this build (its module is missing).
    Commands that run several estimators skip it with a note instead of failing."""
