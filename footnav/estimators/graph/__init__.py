"""The GTSAM factor-graph smoother (:class:`GraphSmoother`, estimator ``"graph"``)
and the typed problem it builds and solves (:class:`GraphProblem`)."""

from footnav.estimators.graph.problem import GraphProblem
from footnav.estimators.graph.smoother import GraphSmoother

__all__ = ["GraphProblem", "GraphSmoother"]
