"""Zero-velocity detectors (see :mod:`footnav.detectors.base`).

Registry of CLI names → classes, imported lazily. Each class takes a ``threshold``
parameter (in its documented unit) so ``--detector NAME --threshold VALUE`` works.
"""

from __future__ import annotations

import importlib

from footnav.detectors.base import ZeroVelocityDetector, intervals
from footnav.errors import ConfigError

REGISTRY: dict[str, str] = {
    "shoe": "footnav.detectors.inertial:SHOE",
    "shoe-adaptive": "footnav.detectors.adaptive:AdaptiveSHOE",
    "ared": "footnav.detectors.inertial:ARED",
    "amvd": "footnav.detectors.inertial:AMVD",
    "mbgtd": "footnav.detectors.inertial:MBGTD",
    "angular-rate": "footnav.detectors.angular_rate:AngularRateDetector",
    "labels": "footnav.detectors.labels:LabelDetector",
}


def make_detector(name: str, **params) -> ZeroVelocityDetector:
    if name not in REGISTRY:
        raise ConfigError(f"unknown detector {name!r}; choose from {', '.join(REGISTRY)}")
    module, _, attr = REGISTRY[name].partition(":")
    cls = getattr(importlib.import_module(module), attr)
    det = cls()
    if params:
        det.set_params(**params)
    return det


__all__ = ["REGISTRY", "ZeroVelocityDetector", "intervals", "make_detector"]
