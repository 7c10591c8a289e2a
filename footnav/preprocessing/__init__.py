"""Corrections applied to a stream before an estimator sees it (sensor range
clipping), each an :class:`~footnav.base.Algorithm` that estimators take as a
nested setting; :mod:`~footnav.preprocessing.gaps`, the rules by which the EKF and
the graph bridge a timestamp gap."""

from footnav.preprocessing.saturation import GyroDesaturation, as_desaturation, desaturate_recording

__all__ = ["GyroDesaturation", "as_desaturation", "desaturate_recording"]
