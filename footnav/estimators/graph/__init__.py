"""The GTSAM factor-graph smoother (:class:`GraphSmoother`, estimator ``"graph"``)."""

from footnav.estimators.graph.smoother import GraphSmoother

__all__ = ["GraphSmoother"]
