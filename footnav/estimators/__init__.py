"""Estimators: a recording in, a trajectory out (see :mod:`footnav.estimators.base`).

The registry maps a CLI name to the implementing class, imported lazily so that
``footnav info`` does not pay for gtsam or numba.
"""

from __future__ import annotations

import importlib

from footnav.errors import ConfigError
from footnav.estimators.base import Estimator

REGISTRY: dict[str, str] = {
    "pns": "footnav.estimators.pns:PNS",
    "ekf": "footnav.estimators.ekf:ZuptEKF",
    "ekf-rts": "footnav.estimators.ekf:ZuptEKFRTS",
    "graph": "footnav.estimators.graph:GraphSmoother",
}


def estimator_class(name: str) -> type[Estimator]:
    """The class registered under ``name``."""
    if name not in REGISTRY:
        raise ConfigError(f"unknown estimator {name!r}; choose from {', '.join(REGISTRY)}")
    module, _, attr = REGISTRY[name].partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("footnav"):
            raise ConfigError(f"estimator {name!r} is not available in this build") from None
        raise
    return getattr(mod, attr)


def make_estimator(name: str, preset: str | None = None, **settings) -> Estimator:
    """Instantiate a registered estimator, optionally from a preset."""
    cls = estimator_class(name)
    if preset:
        return cls.from_preset(preset, **settings)
    est = cls()
    if settings:
        est.set_params(**settings)
    return est


__all__ = ["Estimator", "REGISTRY", "estimator_class", "make_estimator"]
