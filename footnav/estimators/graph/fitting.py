"""The smoother's solves: a whole walk in one batch (:func:`estimate_batch`), and
one problem (:func:`solve_problem`, also per window): ISAM2 (``mode="incremental"``)
or Levenberg-Marquardt with ZUPT rejection (:mod:`~footnav.estimators.graph.solve`),
then the constraint outlier test and a solve without the outliers.

Apart from :mod:`~footnav.estimators.graph.solve` because the outlier test
(:func:`~footnav.estimators.graph.constraints.reject_outliers`) itself uses
:func:`~footnav.estimators.graph.solve.solve_batch`: solve.py importing the
constraints would make an import cycle.
"""

from __future__ import annotations

import time

import numpy as np

from footnav.data.model import Trajectory
from footnav.estimators.graph import array
from footnav.estimators.graph.constraints import Snapped, reject_outliers
from footnav.estimators.graph.output import record_unreported, trajectory_from
from footnav.estimators.graph.prepare import Prepared
from footnav.estimators.graph.problem import GraphProblem, build_problem
from footnav.estimators.graph.solve import BATCH_LM, LMSettings, solve_with_rejection
from footnav.rotations import quat_to_matrix


def solve_problem(est, problem: GraphProblem, name: str, compute_covariance: bool | None = None, rebuild=None,
                  lm: LMSettings = BATCH_LM):
    """(result, marginals, problem) of one problem solved with the smoother ``est``'s
    settings (Levenberg-Marquardt stepping as ``lm``); sets its ``iterations_``, ``final_error_``, ``rejected_zupts_``,
    ``rejected_constraints_``, ``converged_``.
    When constraints are rejected, ``rebuild(snapped)`` makes the problem again
    without them (initial path and map fit included) and that is solved: a warm
    start from a solution bent by a wrong constraint can stay bent."""
    cov = est.compute_covariance if compute_covariance is None else compute_covariance
    est.converged_ = True
    est.rejected_constraints_ = []
    if est.mode == "incremental":
        from footnav.estimators.graph.incremental import solve_incremental

        result = solve_incremental(problem.graph, problem.values, problem.keyframes.n, len(problem.streams))
        est.iterations_, est.final_error_ = 0, float(problem.graph.error(result))
        est.rejected_zupts_ = np.zeros(0, dtype=np.int64)
        return result, None, problem
    sol = solve_with_rejection(problem, name, est.max_iterations, est.stance.rejection, cov, lm)
    result, marginals = sol.result, sol.marginals
    est.iterations_, est.final_error_, est.rejected_zupts_ = sol.iterations, sol.final_error, sol.rejected
    est.converged_ = sol.converged
    if problem.constraints is not None and est.constraint_reject and not est.constraint_huber:
        its, est.rejected_constraints_ = reject_outliers(problem, result, name, est.max_iterations,
                                                         problem.constraints.R_init, lm)
        est.iterations_ += its
        if est.rejected_constraints_:
            gone = {r[0] for r in est.rejected_constraints_}
            sn = problem.constraints.snapped
            kept = Snapped(anchors=[a for a in sn.anchors if a[3] not in gone],
                           revisits=[r for r in sn.revisits if r[3] not in gone])
            problem = rebuild(kept if kept.n else None)
            sol = solve_with_rejection(problem, name, est.max_iterations, est.stance.rejection, cov, lm)
            result, marginals = sol.result, sol.marginals
            est.iterations_ += sol.iterations
            est.final_error_, est.rejected_zupts_ = sol.final_error, sol.rejected
            est.converged_ = est.converged_ and sol.converged
    return result, marginals, problem


def keyframe_states(traj: Trajectory, index: np.ndarray):
    """``(R_nb, p_b, v_b)`` of trajectory ``traj`` (body attitude, the body reference
    point's position and velocity) at samples ``index``: a solved path as a start."""
    return quat_to_matrix(traj.attitude[index]), traj.position[index], traj.velocity[index]


def estimate_batch(est, recording, p: Prepared, start: Trajectory | None = None) -> Trajectory:
    """The whole walk in one batch with the smoother ``est``: build, solve
    (:func:`solve_problem`), read out; sets its ``problem_``, ``timing_`` and
    the results :func:`solve_problem` sets. ``start``: a solved trajectory of the
    same walk (on ``p``'s samples) to start Levenberg-Marquardt from instead of
    dead reckoning."""
    initial = None if start is None else keyframe_states(start, p.kfs.index)
    problem = build_problem(est, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, est.timing_, p.masks,
                            est.stance.trust_scale, snapped=p.snapped, calibration=p.calibration, initial=initial,
                            gap_codes=p.gap_codes)
    est.loosened_intervals_ = problem.loosened_intervals
    est.heading_factors_ = problem.heading_factors
    est.problem_ = problem
    est.map_fit_ = problem.constraints.fit if problem.constraints is not None else None
    t1 = time.perf_counter()

    def rebuild(snapped):
        return build_problem(est, p.streams, p.t, p.stance, p.kfs, p.g, p.noise, {}, p.masks,
                             est.stance.trust_scale, snapped=snapped, calibration=p.calibration, initial=initial,
                             gap_codes=p.gap_codes)

    result, marginals, problem = solve_problem(est, problem, recording.name, rebuild=rebuild)
    est.problem_ = problem
    est.timing_["solve"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    traj = trajectory_from(problem, result, marginals, recording.name, est.name, est.get_params(),
                           rejected=est.rejected_zupts_)
    record_unreported(est, p.stance, traj)
    if est.array_fusion_ is not None:
        traj = array.unit_extras(traj, est.array_fusion_)
    est.timing_["output"] = time.perf_counter() - t2
    return traj


__all__ = ["estimate_batch", "keyframe_states", "solve_problem"]
