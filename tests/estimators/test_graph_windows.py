"""Windowed smoothing (footnav.estimators.graph.windows)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from footnav.data.constraints import Constraints, Laps
from footnav.estimators.graph import windows as wn
from footnav.estimators.graph.constraints import Snapped
from footnav.estimators.graph.keyframes import select_keyframes


def _layout(seconds=600.0, rate=20.0):
    t = np.arange(0, seconds, 1 / rate)
    stance = (t % 1.0) < 0.4  # a 0.4 s stance every second
    kfs = select_keyframes(t, stance, 0.1, 0.2)
    return t, stance, kfs


def test_plan_windows_cuts_at_stances_with_overlap_and_drops_tiny_windows():
    t, stance, kfs = _layout()
    kt = t[kfs.index]
    plan = wn.plan_windows(kt, kfs.in_stance, [5.0, 200.2, 400.0, 590.0], overlap_s=20.0)
    # 5 s and 590 s are within 30 s of the ends: dropped
    assert len(plan) == 3
    assert plan[0].a == 0 and plan[0].keep == 0 and plan[-1].b == kfs.n - 1
    for prev, w in zip(plan, plan[1:]):
        assert kfs.in_stance[w.keep] and kfs.in_stance[w.a]
        assert prev.b == w.keep  # contiguous kept stretches
        assert prev.keep < w.a < w.keep <= prev.b  # starts inside the previous window
        assert kt[w.keep] - kt[w.a] == pytest.approx(20.0, abs=1.0)
    assert abs(kt[plan[1].keep] - 200.2) < 0.6


def test_a_lookahead_solves_on_to_the_next_windows_end_and_keeps_the_same_stretches():
    t, stance, kfs = _layout()
    kt = t[kfs.index]
    cuts = [150.0, 300.0, 450.0]
    plain = wn.plan_windows(kt, kfs.in_stance, cuts, overlap_s=20.0)
    ahead = wn.plan_windows(kt, kfs.in_stance, cuts, overlap_s=20.0, lookahead=True)
    assert [(w.a, w.keep) for w in ahead] == [(w.a, w.keep) for w in plain]
    assert [w.b for w in ahead] == [w.b for w in plain[1:]] + [plain[-1].b]  # one window further, the last unchanged


def test_sub_keyframes_are_local_and_consistent():
    t, stance, kfs = _layout()
    w = wn.plan_windows(t[kfs.index], kfs.in_stance, [300.0], 20.0)[1]
    sub, s0 = wn.sub_keyframes(kfs, w)
    assert s0 == kfs.index[w.a] and sub.index[0] == 0
    inside = sub.in_stance
    st = sub.stances[sub.stance_id[inside]]
    assert np.all((st[:, 0] <= sub.index[inside]) & (sub.index[inside] < st[:, 1]))


def test_revisit_into_an_earlier_window_becomes_an_anchor_on_its_solution():
    sn = Snapped(revisits=[(3, 120, 0.05, "lap 1", 0.0), (110, 130, 0.05, "inside", 0.0)])
    w = wn.Window(100, 105, 200)
    out = wn.window_constraints(sn, w, {3: np.array([1.0, 2.0, 0.0])})
    assert [a[0] for a in out.anchors] == [20] and out.anchors[0][1] == pytest.approx([1, 2, 0])
    assert [(r[0], r[1]) for r in out.revisits] == [(10, 30)]


def test_border_moves_the_initial_path_onto_its_pose():
    pose = gtsam.Pose3(gtsam.Rot3.Yaw(1.0), np.array([5.0, -2.0, 0.1]))
    b = wn.Border(pose, np.zeros(3), [], np.eye(6), np.eye(3), [])
    R = np.tile(gtsam.Rot3.Yaw(0.2).matrix(), (3, 1, 1))
    p = np.array([[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [2.0, 3.0, 0.0]])
    R2, p2, _ = b.move_onto(R, p, np.zeros((3, 3)))
    assert p2[0] == pytest.approx([5.0, -2.0, 0.1])
    assert np.arctan2(R2[0][1, 0], R2[0][0, 0]) == pytest.approx(1.0)
    assert np.linalg.norm(p2[2] - p2[0]) == pytest.approx(np.linalg.norm(p[2] - p[0]))


@pytest.fixture(scope="module")
def one_lap():
    from footnav.data.simulate import simulate

    return simulate("track", laps=1, rate_hz=100.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=2)


def test_windowed_solve_matches_one_batch_and_covers_every_sample(one_lap):
    from footnav.estimators.graph import GraphSmoother
    from footnav.eval.metrics import evaluate

    whole = GraphSmoother(compute_covariance=False, window="off").estimate(one_lap)
    est = GraphSmoother(compute_covariance=False, window="fixed", window_s=100.0, progress=False)
    win = est.estimate(one_lap)
    assert len(est.windows_.windows) == 3 and all(est.windows_.converged)
    assert np.all(np.isfinite(win.position)) and win.position[0] == pytest.approx(np.zeros(3))
    a, b = evaluate(whole, one_lap)["ate_m"], evaluate(win, one_lap)["ate_m"]
    assert b < 1.3 * a + 0.2
    assert any("windows:" in n for n in est.notes())
    # a lap boundary at the start and one at the end: the loop closes lap by lap
    lt = one_lap.truth.lap_times
    est = GraphSmoother(compute_covariance=False, window="laps", progress=False)
    closed = est.estimate(one_lap, constraints=Constraints(laps=Laps(tuple(lt))))
    end = lambda tr: np.linalg.norm(tr.position[-1, :2] - tr.position[0, :2])  # noqa: E731
    assert end(closed) < 0.3 < end(whole)


def two_laps_batch_and_windows(seed: int):
    """A 2-lap walk (100 Hz, its true lap times) of ``seed`` solved in one batch
    (``window="off"``) and lap by lap: (recording, laps, batch smoother, batch ATE m,
    lap smoother, lap ATE m)."""
    from footnav.data.simulate import simulate
    from footnav.estimators.graph import GraphSmoother
    from footnav.eval.metrics import evaluate

    rec = simulate("track", laps=2, rate_hz=100.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=seed)
    laps = Constraints(laps=Laps(tuple(rec.truth.lap_times)))
    whole = GraphSmoother(compute_covariance=False, window="off", progress=False)
    a = evaluate(whole.estimate(rec, constraints=laps), rec)["ate_m"]
    est = GraphSmoother(compute_covariance=False, window="laps", progress=False)
    b = evaluate(est.estimate(rec, constraints=laps), rec)["ate_m"]
    return rec, laps, whole, a, est, b


def test_lap_by_lap_is_within_5_percent_of_one_batch_on_two_laps():
    """Issue 14's "windowed within 5 % of a whole-walk solve", on a walk short enough
    for the one batch to converge (2 laps, 100 Hz, its true lap times)."""
    _, _, whole, a, est, b = two_laps_batch_and_windows(seed=2)
    assert whole.converged_ and est.converged_ and len(est.windows_.windows) == 2
    assert abs(b / a - 1.0) <= 0.05


def test_one_batch_over_laps_starts_from_the_lap_windows_and_is_their_optimum():
    """window="off" over lap times starts its batch from the lap windows' solution and
    says so (2 laps, 100 Hz, the true lap times). On this seed a batch from dead
    reckoning stops in a poorer minimum (found by trying seeds 0-7: the one of eight
    where it does at 2 laps); from the windows it lands lower. Here the windows
    themselves are 10 % above the batch: the 5 % of issue 14 holds on seed 2 (above),
    not on every walk (docs/results/long-walks-seeds-laps.md counts the seeds)."""
    from footnav.estimators.graph import GraphSmoother
    from footnav.estimators.graph.fitting import estimate_batch
    from footnav.estimators.graph.prepare import prepare
    from footnav.eval.metrics import evaluate

    rec, laps, whole, a, est, b = two_laps_batch_and_windows(seed=6)
    assert whole.converged_ and whole.windows_ is None and len(whole.batch_start_.windows) == 2
    assert any("started from the windows' solution" in n for n in whole.notes())
    assert not any("started from" in n for n in est.notes())
    assert a <= 1.05 * b
    # the same batch from dead reckoning (window="off"'s start before)
    cold = GraphSmoother(compute_covariance=False, window="off", progress=False)
    c = evaluate(estimate_batch(cold, rec, prepare(cold, rec, laps)), rec)["ate_m"]
    assert whole.final_error_ < cold.final_error_ and a < 0.8 * c


def test_stitch_reports_a_stance_at_a_cut_when_either_window_kept_it():
    from footnav.data.model import Trajectory

    n = 40
    t = np.arange(n) * 0.01
    stance = np.zeros(n, bool)
    stance[5:9] = stance[18:24] = stance[30:34] = True

    def piece(s0, flags):
        m = len(flags)
        return Trajectory(t=t[s0:s0 + m], position=np.zeros((m, 3)), velocity=np.zeros((m, 3)),
                          attitude=np.tile([1.0, 0, 0, 0], (m, 1)), stance=flags, estimator="graph")

    first = stance[0:24].copy()
    first[5:9] = False  # the first window dropped the stance at 5..8 and kept the one at the cut
    second = stance[15:40].copy()
    second[18 - 15:24 - 15] = False  # the second window dropped the stance at the cut (keep = 20)
    out = wn.Stitcher(t)
    out.add(0, 0, 20, piece(0, first))
    out.add(15, 20, n, piece(15, second))
    traj = out.result(stance, "graph", {}, False)
    assert not traj.stance[5:9].any()
    assert traj.stance[18:24].all()  # whole, though the second window's share of it was dropped
    assert traj.stance[30:34].all() and traj.stance.sum() == 10


@pytest.fixture(scope="module")
def solved_short_walk(one_lap):
    """A minute of the lap as one solved problem, and a stance keyframe in its middle."""
    from footnav.estimators.graph import GraphSmoother
    from footnav.estimators.graph.solve import solve_batch

    rec = one_lap.with_streams([one_lap.primary.slice(0, 6000)])
    problem = GraphSmoother(compute_covariance=False, window="off").build(rec)
    result, _, _ = solve_batch(problem.graph, problem.values, "short", 50)
    st = np.flatnonzero(problem.keyframes.in_stance)
    kb = int(st[len(st) // 2])
    return problem, result, kb, int(problem.bias_of[kb])


def test_past_factors_end_at_the_border(solved_short_walk):
    from footnav.estimators.graph.builder import B, V, X

    problem, _, kb, bk = solved_short_walk
    past = wn.past_factors(problem.graph, kb, bk)
    assert 0 < past.size() < problem.graph.size()
    keys = set(past.keyVector())
    assert X(kb) in keys and V(kb) in keys and B(0, bk) in keys and X(0) in keys
    assert X(kb + 1) not in keys and B(0, bk + 1) not in keys
    # the ZUPT at the border itself is left to the next window (which has it too)
    zupt = problem.graph.at(problem.zupt_factor[kb])
    assert not any(past.at(i).equals(zupt, 1e-12) for i in range(past.size()) if past.at(i).keys() == zupt.keys())


def test_border_prior_is_the_joint_marginal_of_the_past(solved_short_walk):
    """The border prior's information equals gtsam.Marginals' joint marginal
    information of the past factors (regularised), rekeyed onto the next window."""
    from footnav.estimators.graph.builder import B, V, X
    from footnav.estimators.graph.solve import regularised_linearisation

    problem, result, kb, bk = solved_short_walk
    prior = wn.border_prior(problem.graph, result, kb, bk, 1, 1, "short")
    assert sorted(prior.keys()) == sorted([X(0), V(0), B(0, 1)])
    past = wn.past_factors(problem.graph, kb, bk)
    ref = gtsam.Marginals(regularised_linearisation(past, result, keys=past.keyVector()), result)
    J_ref = ref.jointMarginalInformation([X(kb), V(kb), B(0, bk)]).fullMatrix()
    point = gtsam.Values()
    point.insert(X(0), result.atPose3(X(kb)))
    point.insert(V(0), result.atVector(V(kb)))
    point.insert(B(0, 1), result.atConstantBias(B(0, bk)))
    H = prior.linearize(point)
    order = gtsam.Ordering()
    for k in (X(0), V(0), B(0, 1)):
        order.push_back(k)
    g = gtsam.GaussianFactorGraph()
    g.push_back(H)
    J = g.hessian(order)[0]
    assert np.max(np.abs(J - J_ref)) <= 1e-9 * np.max(np.abs(J_ref))
