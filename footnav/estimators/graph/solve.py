"""Batch solving: Levenberg-Marquardt and the marginals of the solution."""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from footnav.errors import EstimationError

#: relative error decrease at which Levenberg-Marquardt stops (the solution then
#: moves by far less than its uncertainty)
RELATIVE_ERROR_TOL = 1e-3

#: initial Levenberg-Marquardt damping. GTSAM's 1e-5 is too small for a walk
#: started from dead reckoning: the first iteration's trials at 1e-5 and 1e-4
#: meet an indeterminate system and are thrown away; from 1e-3 the solution is
#: the same and the waste is gone (benchmarks/bench_graph.py, docs/results/graph-smoother.md).
LAMBDA_INITIAL = 1e-3

#: when Levenberg-Marquardt accepts no step at all (every trial damping up to its
#: bound meets an indeterminate or worse system: the "solution" is the dead-reckoning
#: start), it is run again from the same start with the initial damping × this, up
#: to RETRIES times (a semi-real crawl array: 10.5 m ATE with 0 iterations at 1e-3,
#: 0.045 m from 1e-1; docs/results/semireal-arrays.md)
RETRY_LAMBDA_FACTOR = 100.0
RETRIES = 2

#: 1-σ of the weak regulariser added to every variable before the marginals
#: (rotation rad / position m, velocity m/s, bias): well-posed walks have
#: covariances far below these (position σ ≲ 1 m → < 1 % change), but a long walk's
#: information matrix is otherwise too poorly conditioned for GTSAM's Cholesky.
MARGINAL_REGULARISER_SIGMA = 10.0


@dataclass(frozen=True)
class LMSettings:
    """How Levenberg-Marquardt steps: ``lambda_initial`` (initial damping),
    ``ordering`` (GTSAM's fill-reducing ordering, ``"COLAMD"`` or ``"METIS"``) and
    ``solver`` (GTSAM's linear solver type)."""

    lambda_initial: float = LAMBDA_INITIAL
    ordering: str = "COLAMD"
    solver: str = "MULTIFRONTAL_CHOLESKY"


#: one batch: GTSAM's multifrontal Cholesky on the COLAMD ordering from 1e-3
BATCH_LM = LMSettings()

#: a window of a long walk (:mod:`~footnav.estimators.graph.windows`). GTSAM's
#: multifrontal Cholesky on the COLAMD ordering finds some windows' damped
#: systems indeterminate below a damping of about 1e-3; their steps then stay
#: damped at 1e-2, take 7-8 iterations and stop short of the optimum along the
#: free walk's flat heading-drift direction. Sequential Cholesky (or the METIS
#: ordering) factorises the same systems down to 1e-6, so a window starts
#: nearly undamped and converges in 3-4 iterations, at the optimum a tolerance
#: of 1e-6 reaches (benchmarks/bench_long_walks.py, docs/results/long-walks.md).
WINDOW_LM = LMSettings(lambda_initial=1e-5, solver="SEQUENTIAL_CHOLESKY")


def regularised_linearisation(graph, result, keys=None) -> gtsam.GaussianFactorGraph:
    """The graph linearised at ``result`` plus a zero-mean prior of σ
    :data:`MARGINAL_REGULARISER_SIGMA` on the tangent space of every variable (of
    ``keys``, default all of ``result``'s)."""
    lin = graph.linearize(result)
    model6 = gtsam.noiseModel.Isotropic.Sigma(6, MARGINAL_REGULARISER_SIGMA)
    model3 = gtsam.noiseModel.Isotropic.Sigma(3, MARGINAL_REGULARISER_SIGMA)
    I6, I3, z6, z3 = np.eye(6), np.eye(3), np.zeros(6), np.zeros(3)
    v = ord("v")
    for key in result.keys() if keys is None else keys:
        if key >> 56 == v:  # a gtsam.Symbol's character sits in the key's top byte
            lin.add(gtsam.JacobianFactor(key, I3, z3, model3))
        else:
            lin.add(gtsam.JacobianFactor(key, I6, z6, model6))
    return lin


def solve_batch(graph, values, name: str, max_iterations: int, lm: LMSettings = BATCH_LM):
    """Levenberg-Marquardt from ``values`` (steps as ``lm``); returns (result,
    iterations, final error). gtsam failures become :class:`EstimationError`."""
    try:
        for k in range(RETRIES + 1):
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(int(max_iterations))
            params.setRelativeErrorTol(RELATIVE_ERROR_TOL)
            params.setAbsoluteErrorTol(1e-6)
            params.setlambdaInitial(lm.lambda_initial * RETRY_LAMBDA_FACTOR**k)
            params.setOrderingType(lm.ordering)
            params.setLinearSolverType(lm.solver)
            opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
            result = opt.optimize()
            if opt.iterations() > 0 or graph.error(result) < graph.error(values):
                break
    except RuntimeError as exc:
        raise EstimationError(
            f"graph: the solve for {name!r} failed ({type(exc).__name__}: {str(exc)[:160]}); "
            "likely too few or too short stances to constrain velocity and biases"
        ) from None
    err = graph.error(result)
    if not np.isfinite(err):
        raise EstimationError(f"graph: the solve for {name!r} diverged (non-finite error)")
    return result, int(opt.iterations()), float(err)


def batch_marginals(graph, result, name: str) -> gtsam.Marginals:
    """Marginals of ``result`` on the regularised linearisation."""
    try:
        return gtsam.Marginals(regularised_linearisation(graph, result), result)
    except RuntimeError as exc:
        raise EstimationError(
            f"graph: covariance of {name!r} is indeterminate ({type(exc).__name__}); "
            "some state is unconstrained, e.g. no stance in part of the walk"
        ) from None


@dataclass
class Solution:
    """A solved problem: ``result`` (gtsam.Values), ``marginals`` (or None),
    Levenberg-Marquardt ``iterations`` in all rounds, ``final_error`` (½ Σ whitened
    residual²) and ``rejected`` (sorted keyframe positions whose ZUPT was dropped)."""

    result: gtsam.Values
    marginals: gtsam.Marginals | None
    iterations: int
    final_error: float
    rejected: np.ndarray
    converged: bool = True  # no round stopped at the iteration limit


def solve_with_rejection(problem, name: str, max_iterations: int, rejection=None,
                         compute_covariance: bool = True, lm: LMSettings = BATCH_LM) -> Solution:
    """Solve; with ``rejection`` (an object with ``rounds`` and
    ``select(normalised_speed, active, stance_id, stances) -> drop``, e.g.
    :class:`~footnav.detectors.stance_pipeline.StanceRejection`) drop the ZUPTs it
    selects from the solved speed over σ (stance flags on a moving foot: the IMU
    factors contradict them) and solve again from the previous solution, up to
    ``rounds`` times (each solve stepping as ``lm``). Then the marginals of the final solution."""
    graph = problem.graph
    kfs = problem.keyframes
    result, iterations, final_error = solve_batch(graph, problem.values, name, max_iterations, lm)
    converged = iterations < max_iterations
    sig = problem.stance_model.zupt_sigma
    active = dict(problem.zupt_factor)
    rejected: list[int] = []
    for _ in range(rejection.rounds if rejection is not None else 0):
        speed = np.linalg.norm(gtsam.utilities.extractVectors(result, "v"), axis=1)  # rows: v0 … v(K-1)
        z = {k: speed[k] / sig[k] for k in active}
        drop = rejection.select(z, active, kfs.stance_id, kfs.stances)
        if not drop:
            break
        if len(drop) == len(active):
            raise EstimationError(f"graph: every zero-velocity keyframe of {name!r} contradicts the IMU")
        for k in drop:
            graph.remove(active.pop(k))
        rejected += drop
        result, its, final_error = solve_batch(graph, result, name, max_iterations, lm)
        iterations += its
        converged = converged and its < max_iterations
    marginals = batch_marginals(graph, result, name) if compute_covariance else None
    return Solution(result, marginals, iterations, final_error, np.array(sorted(rejected), dtype=np.int64), converged)
