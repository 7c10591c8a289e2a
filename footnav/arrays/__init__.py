"""Co-located IMU arrays: time alignment (:mod:`~footnav.arrays.align`), relative
calibration (:mod:`~footnav.arrays.calibration`) and fusion into one virtual IMU
(:mod:`~footnav.arrays.fusion`, registry :data:`footnav.registry.FUSIONS`). Public
names are imported on first access (PEP 562)."""

from __future__ import annotations

import importlib

_LAZY = {
    "AverageFusion": "footnav.arrays.fusion",
    "WeightedFusion": "footnav.arrays.fusion",
    "RobustFusion": "footnav.arrays.fusion",
    "Fusion": "footnav.arrays.fusion",
    "make_fusion": "footnav.arrays.fusion",
    "DistributedIMU": "footnav.arrays.distributed",
    "TimeAligner": "footnav.arrays.align",
    "align_recordings": "footnav.arrays.align",
    "RelativeCalibration": "footnav.arrays.calibration",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_LAZY)
