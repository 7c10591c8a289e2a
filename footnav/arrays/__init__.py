"""Co-located IMU arrays: time alignment (:mod:`~footnav.arrays.align`), relative
calibration (:mod:`~footnav.arrays.calibration`) and fusion into one virtual IMU
(:mod:`~footnav.arrays.fusion`, registry :data:`footnav.registry.FUSIONS`). Public
names are imported on first access (PEP 562)."""

from __future__ import annotations

from footnav.base import lazy_attributes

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


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = list(_LAZY)
