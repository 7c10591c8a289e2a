"""Locating the shared real-recording folder (``../shared/datasets``).

The folder is not part of the package; tests and benchmarks use it when present and
skip with a clear reason when not. Resolution order: the ``FOOTNAV_DATASETS``
environment variable, then ``shared/datasets`` in the current folder or any parent of
it or of this source tree.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "FOOTNAV_DATASETS"


def shared_datasets_dir() -> Path | None:
    """The shared datasets folder, or ``None`` when it cannot be found."""
    env = os.environ.get(ENV_VAR)
    if env:
        p = Path(env)
        return p if p.is_dir() else None
    starts = [Path.cwd().resolve(), Path(__file__).resolve().parent]
    for start in starts:
        for base in (start, *start.parents):
            cand = base / "shared" / "datasets"
            if cand.is_dir():
                return cand
    return None


def dataset_dir(name: str) -> Path | None:
    """``<shared datasets>/<name>`` if it exists, else ``None``."""
    root = shared_datasets_dir()
    if root is None:
        return None
    p = root / name
    return p if p.is_dir() else None


def llio_walks() -> list[Path]:
    """llio-own's recordings, ``SensorConnectData_<n>.csv``, sorted by name, without
    the ``*_strideIndex_*`` footprint files beside them; ``[]`` without the folder."""
    root = dataset_dir("llio-own")
    if root is None:
        return []
    return sorted(p for p in root.glob("SensorConnectData_*.csv") if "strideIndex" not in p.name)
