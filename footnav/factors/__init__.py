"""Custom GTSAM factors and measurement models for the graph smoother.

* :mod:`footnav.factors.yaw` — exact ZYX-yaw factor on a ``Pose3`` key
  (:func:`make_yaw_factor`, a Python ``CustomFactor``) and its built-in
  equivalent for large graphs (:func:`make_yaw_prior`), :func:`yaw_of_pose`.
* :mod:`footnav.factors.magnetometer` — per-stance tilt-compensated magnetic
  heading with disturbance gating (:func:`stance_headings`, :func:`stream_headings`).
"""

from footnav.factors.magnetometer import (
    HeadingMeasurements,
    MagneticGate,
    heading_offset,
    stance_headings,
    stream_headings,
    tilt_compensated_heading,
)
from footnav.factors.yaw import (
    make_yaw_factor,
    make_yaw_prior,
    robust_noise,
    wrap_angle,
    yaw_free_pose_prior_noise,
    yaw_jacobian,
    yaw_noise_model,
    yaw_of_pose,
)

__all__ = [
    "HeadingMeasurements",
    "MagneticGate",
    "heading_offset",
    "make_yaw_factor",
    "make_yaw_prior",
    "robust_noise",
    "stance_headings",
    "stream_headings",
    "tilt_compensated_heading",
    "wrap_angle",
    "yaw_free_pose_prior_noise",
    "yaw_jacobian",
    "yaw_noise_model",
    "yaw_of_pose",
]
