"""The plug-in registries of footnav (core layer; the mechanism is
:class:`footnav.base.Registry`).

Entries are lazy ``"module:attr"`` references, so these tables can live at the
bottom of the layers: a module may *name* a plug-in of a higher layer (the
distributed virtual IMU names its attitude estimator) and resolve it at call time
without importing that layer. Each package re-exports its table
(``footnav.estimators.REGISTRY is ESTIMATORS``). Readers and sensor models register
objects in :data:`footnav.data.readers.READERS` and
:data:`footnav.sensors.SENSOR_MODELS`, which are Registries too.
"""

from __future__ import annotations

from footnav.base import Registry
from footnav.errors import EstimatorUnavailable

ESTIMATORS = Registry("estimator", {
    "pns": "footnav.estimators.pns:PNS",
    "ekf": "footnav.estimators.ekf:ZuptEKF",
    "ekf-rts": "footnav.estimators.ekf:ZuptEKFRTS",
    "graph": "footnav.estimators.graph:GraphSmoother",
}, unavailable=EstimatorUnavailable)

DETECTORS = Registry("detector", {
    "shoe": "footnav.detectors.inertial:SHOE",
    "shoe-adaptive": "footnav.detectors.adaptive:AdaptiveSHOE",
    "ared": "footnav.detectors.inertial:ARED",
    "amvd": "footnav.detectors.inertial:AMVD",
    "mbgtd": "footnav.detectors.inertial:MBGTD",
    "angular-rate": "footnav.detectors.angular_rate:AngularRateDetector",
    "labels": "footnav.detectors.labels:LabelDetector",
})

FUSIONS = Registry("fusion", {
    "average": "footnav.arrays.fusion:AverageFusion",
    "weighted": "footnav.arrays.fusion:WeightedFusion",
    "robust": "footnav.arrays.fusion:RobustFusion",
    "distributed": "footnav.arrays.distributed:DistributedIMU",
})

__all__ = ["DETECTORS", "ESTIMATORS", "FUSIONS", "Registry"]
