"""Evaluation: metrics against truth, the estimator comparison and its report,
sensor characterisation, batch runs and tuning.

* :mod:`footnav.eval.alignment`: rotation about the vertical + translation (Umeyama;
  the pyshoe first-0.8 m alignment).
* :mod:`footnav.eval.metrics`: :func:`pyshoe_error`, :func:`ate_horizontal`,
  :func:`relative_error`, :func:`end_error`, :func:`footprint_rmse`,
  :func:`step_count_error`, :func:`heading_drift`, :func:`path_length` and
  :func:`evaluate` (all metrics a recording's truth allows, as a dict).
* :mod:`footnav.eval.compare`: run estimators on recordings (``footnav compare``).
* :mod:`footnav.eval.figures` / :mod:`footnav.eval.report`: matplotlib figures and
  the self-contained HTML report.

Only the light-weight metric functions are re-exported here; the figure and report
modules import matplotlib and are imported on use.
"""

from footnav.eval.alignment import YawTransform, align_first_distance, align_yaw_translation
from footnav.eval.metrics import (
    ate_horizontal,
    end_error,
    evaluate,
    footprint_rmse,
    heading_drift,
    path_length,
    pyshoe_error,
    relative_error,
    step_count_error,
)

__all__ = [
    "YawTransform", "align_first_distance", "align_yaw_translation", "ate_horizontal", "end_error",
    "evaluate", "footprint_rmse", "heading_drift", "path_length", "pyshoe_error", "relative_error",
    "step_count_error",
]
