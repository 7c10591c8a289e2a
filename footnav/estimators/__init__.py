"""Estimators: a recording in, a trajectory out (see :mod:`footnav.estimators.base`).

The registry (:data:`footnav.registry.ESTIMATORS`, re-exported as ``REGISTRY``)
maps a CLI name to the implementing class, imported lazily so that ``footnav
info`` does not pay for gtsam or numba; so are the public classes
(``from footnav.estimators import ZuptEKF`` imports only the EKF).
"""

from __future__ import annotations

from footnav.base import lazy_attributes
from footnav.estimators.base import Estimator
from footnav.registry import ESTIMATORS as REGISTRY

#: public class name → module, imported on first access (PEP 562)
_LAZY = {
    "PNS": "footnav.estimators.pns",
    "ZuptEKF": "footnav.estimators.ekf",
    "ZuptEKFRTS": "footnav.estimators.ekf",
    "GraphSmoother": "footnav.estimators.graph",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


def estimator_class(name: str) -> type[Estimator]:
    """The class registered under ``name`` (:class:`~footnav.errors.ConfigError` if
    unknown, :class:`~footnav.errors.EstimatorUnavailable` if not in this build)."""
    return REGISTRY.load(name)


def make_estimator(name: str, preset: str | None = None, **settings) -> Estimator:
    """Instantiate a registered estimator, optionally from a preset."""
    cls = estimator_class(name)
    if preset:
        return cls.from_preset(preset, **settings)
    est = cls()
    if settings:
        est.set_params(**settings)
    return est


__all__ = ["Estimator", "REGISTRY", "estimator_class", "make_estimator", *_LAZY]
