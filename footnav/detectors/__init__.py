"""Zero-velocity detectors (see :mod:`footnav.detectors.base`).

Registry of CLI names → classes (:data:`footnav.registry.DETECTORS`, re-exported as
``REGISTRY``), imported lazily, as are the public classes (``from
footnav.detectors import SHOE``). Each class takes a ``threshold`` parameter (in
its documented unit) so ``--detector NAME --threshold VALUE`` works.
"""

from __future__ import annotations

from footnav.base import lazy_attributes
from footnav.detectors.base import ZeroVelocityDetector, intervals
from footnav.registry import DETECTORS as REGISTRY

#: public class name → module, imported on first access (PEP 562): the
#: angular-rate detector pulls in numba
_LAZY = {
    "SHOE": "footnav.detectors.inertial",
    "ARED": "footnav.detectors.inertial",
    "AMVD": "footnav.detectors.inertial",
    "MBGTD": "footnav.detectors.inertial",
    "AdaptiveSHOE": "footnav.detectors.adaptive",
    "AngularRateDetector": "footnav.detectors.angular_rate",
    "LabelDetector": "footnav.detectors.labels",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


def make_detector(name: str, **params) -> ZeroVelocityDetector:
    """A registered detector with ``params`` set."""
    return REGISTRY.create(name, **params)


__all__ = ["REGISTRY", "ZeroVelocityDetector", "intervals", "make_detector", *_LAZY]
