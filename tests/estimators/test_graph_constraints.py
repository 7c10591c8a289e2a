"""Constraint factors of the graph (footnav.estimators.graph.constraints)."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from footnav.data.constraints import Anchor, Constraints, Laps, Revisit
from footnav.errors import DataError
from footnav.estimators.graph import constraints as gc
from footnav.estimators.graph.builder import X


def test_procrustes_recovers_a_known_yaw_and_shift():
    rng = np.random.default_rng(3)
    src = rng.normal(0, 10, (12, 2))
    yaw = 2.4
    c, s = np.cos(yaw), np.sin(yaw)
    dst = src @ np.array([[c, -s], [s, c]]).T + [5.0, -7.0]
    y, th = gc.fit_yaw_translation(src, dst)
    assert y == pytest.approx(yaw)
    assert th == pytest.approx([5.0, -7.0])


def _kf(n=40):
    t = np.arange(n) * 0.1 + 100.0
    in_stance = (np.arange(n) // 5) % 2 == 0  # keyframes 0-4, 10-14, ... in stance
    return t, in_stance


def test_snap_to_the_nearest_stance_keyframe_and_report_the_shift():
    t, st = _kf()
    c = Constraints(anchors=(Anchor(100.7, 1, 2),), revisits=(Revisit(100.05, 102.0),), closed_loop=True,
                    laps=Laps((100.0, 103.0)))
    sn = gc.snap(c, t, st)
    # 100.7 s lies in the swing 100.5-100.9: nearest stance keyframe is 100.4 (k=4) or 101.0 (k=10)
    assert sn.anchors[0][0] == 4 and sn.anchors[0][4] == pytest.approx(0.3)
    assert sn.revisits[0][:2] == (0, 20)  # 100.05 → k 0 (or 1); 102.0 → k 20
    assert sn.revisits[1][:2] == (0, 30)  # lap boundary 103.0 s revisits 100.0 s
    assert sn.revisits[2][:2] == (0, 34) and sn.revisits[2][3] == "closed loop"
    assert any("snapped" in n for n in gc.snap_note(sn))
    with pytest.raises(DataError, match="outside"):
        gc.snap(Constraints(anchors=(Anchor(99.0, 0, 0, source="a.csv line 2"),)), t, st)


def test_a_time_far_from_any_detected_stance_is_tied_to_the_keyframe_at_that_time():
    # stances at keyframes 0-4 and 20-24 (0.1 s apart), a missed stance in between:
    # the nearest detected stance is another footfall, so the keyframe at the time is used
    t = np.arange(25) * 0.1 + 100.0
    st = (np.arange(25) < 5) | (np.arange(25) >= 20)
    sn = gc.snap(Constraints(anchors=(Anchor(101.2, 1, 2, source="a.csv line 2"), Anchor(100.8, 0, 0)),
                             revisits=(Revisit(100.1, 101.3),)), t, st)
    assert sn.anchors[0][0] == 12 and sn.anchors[0][4] == pytest.approx(0.0, abs=1e-9)
    assert sn.anchors[1][0] == 4  # 0.4 s from the stance: still snapped to it
    assert sn.revisits[0][:2] == (1, 13)
    assert [lab for lab, _ in sn.off_stance] == ["a.csv line 2", "revisit 100.1/101.3 s"]
    assert sn.off_stance[0][1] == pytest.approx(0.8)
    assert any("a.csv line 2" in n and "missed" in n for n in gc.snap_note(sn))


def test_map_fit_frees_yaw_only_with_spread_anchors():
    t, st = _kf()
    p = np.zeros((40, 3))
    p[:, 0] = np.arange(40) * 0.5
    c = Constraints(anchors=(Anchor(100.0, 10, 10), Anchor(103.0, 10, 25)))
    fit = gc.map_fit(gc.snap(c, t, st), p)
    assert fit.free_yaw and fit.free_translation and fit.pin_height
    assert fit.yaw == pytest.approx(np.pi / 2)
    R, q, v = gc.apply_fit(fit, np.tile(np.eye(3), (40, 1, 1)), p, np.zeros((40, 3)))
    assert q[30, :2] == pytest.approx([10, 25]) and q[0, :2] == pytest.approx([10, 10])
    one = gc.map_fit(gc.snap(Constraints(anchors=(Anchor(101.0, 3, 4, z=-1.0),)), t, st), p)
    assert not one.free_yaw and one.free_translation and not one.pin_height
    assert one.translation == pytest.approx([3 - p[10, 0], 4, -1.0])


def _pose_graph(anchors_xy, prior_sigma=5.0, odo_sigma=0.3):
    """A chain of 11 poses 1 m apart along x, a weak odometry, optional anchors."""
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    n = 11
    for k in range(n):
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3(), np.array([k * 1.0, 0.0, 0.0])))
    graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(), gtsam.noiseModel.Diagonal.Sigmas(np.r_[1e-3, 1e-3, 1e-3, prior_sigma, prior_sigma, 1e-3])))
    for k in range(n - 1):
        graph.add(gtsam.BetweenFactorPose3(X(k), X(k + 1), gtsam.Pose3(gtsam.Rot3(), np.array([1.0, 0, 0])),
                                           gtsam.noiseModel.Diagonal.Sigmas(np.r_[1e-3, 1e-3, 1e-3, odo_sigma, odo_sigma, 1e-3])))
    return graph, values


def test_revisit_factor_is_the_position_difference_even_when_turned_round():
    # poses at the same place but facing opposite ways: error must be |Δp|, not V(ω)⁻¹Δp
    values = gtsam.Values()
    values.insert(X(0), gtsam.Pose3(gtsam.Rot3.Yaw(0.0), np.zeros(3)))
    values.insert(X(1), gtsam.Pose3(gtsam.Rot3.Yaw(3.0), np.array([0.6, 0.8, 0.0])))
    R = np.array([values.atPose3(X(k)).rotation().matrix() for k in (0, 1)])
    sn = gc.Snapped(revisits=[(0, 1, 0.1, "r", 0.0)])
    graph = gtsam.NonlinearFactorGraph()
    gc.add_factors(graph, sn, R, huber_k=0)
    e = graph.at(0).unwhitenedError(values)
    assert np.linalg.norm(e[3:]) == pytest.approx(1.0, rel=1e-9)
    assert gc.residuals(values, sn) == pytest.approx([10.0])


def test_snooping_flags_a_wrong_anchor_and_not_right_ones():
    truth_y = np.zeros(11)
    anchors = [(k, np.array([k * 1.0, truth_y[k], np.nan]), 0.05, f"a{k}", 0.0) for k in (0, 2, 4, 6, 8, 10)]
    anchors[3] = (6, np.array([6.0, 3.0, np.nan]), 0.05, "wrong", 0.0)  # 3 m off sideways
    sn = gc.Snapped(anchors=anchors)
    graph, values = _pose_graph(None)
    gc.add_factors(graph, sn, np.tile(np.eye(3), (11, 1, 1)), huber_k=0)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, gtsam.LevenbergMarquardtParams()).optimize()
    T = gc.snooping_statistics(result, gtsam.Marginals(graph, result), sn, range(sn.n))
    assert int(np.argmax(T)) == 3
    assert T[3] > 50 and np.all(np.delete(T, 3) < T[3] / 3)  # its neighbours carry some of it
    # leave-one-out identity: T of the wrong anchor equals its innovation against the solve without it
    g2, v2 = _pose_graph(None)
    gc.add_factors(g2, gc.Snapped(anchors=[a for i, a in enumerate(anchors) if i != 3]), np.tile(np.eye(3), (11, 1, 1)), 0)
    r2 = gtsam.LevenbergMarquardtOptimizer(g2, v2, gtsam.LevenbergMarquardtParams()).optimize()
    P = gtsam.Marginals(g2, r2).marginalCovariance(X(6))[3:5, 3:5]
    nu = np.array([6.0, 3.0]) - r2.atPose3(X(6)).translation()[:2]
    assert T[3] == pytest.approx(nu @ np.linalg.solve(P + 0.05**2 * np.eye(2), nu), rel=1e-3)


# ------------------------------------------------------------ on real walks
def _llio(n):
    from tests.conftest import require_dataset

    d = require_dataset("llio-own")
    from footnav.data import load_recording

    return load_recording(d / f"SensorConnectData_{n}.csv")


def _others_rmse(traj, rec, used):
    from footnav.eval.metrics import stance_positions_at

    e = stance_positions_at(traj, rec.truth.footprint_indices)[:, :2]
    fp = rec.truth.footprints
    return float(np.sqrt(np.mean(np.sum((e[~used] - fp[~used]) ** 2, axis=1))))


def test_closed_loop_lowers_the_footprint_error_of_llio_exp15():
    from footnav.estimators.graph import GraphSmoother
    from footnav.eval.metrics import footprint_rmse

    rec = _llio(15)
    free = footprint_rmse(GraphSmoother(compute_covariance=False).estimate(rec), rec.truth)
    est = GraphSmoother(compute_covariance=False)
    closed = footprint_rmse(est.estimate(rec, constraints=Constraints(closed_loop=True)), rec.truth)
    assert closed < 0.5 * free and closed < 0.45
    assert est.constraints_ == {"anchors": 0, "revisits": 0, "closed_loop": True, "laps": 0}


def test_anchors_put_llio_exp32_in_the_map_frame_and_a_wrong_one_is_rejected():
    from footnav.data.constraints import anchors_from_footprints
    from footnav.estimators.graph import GraphSmoother

    rec = _llio(32)
    anchors, used = anchors_from_footprints(rec, 10)
    est = GraphSmoother(compute_covariance=False)
    good = _others_rmse(est.estimate(rec, constraints=Constraints(anchors=anchors)), rec, used)
    assert good < 0.25  # no alignment: the output is in the tile grid's frame
    bad = list(anchors)
    m = len(bad) // 2
    bad[m] = Anchor(bad[m].t, bad[m].x + 5.0, bad[m].y, source="the wrong one")
    est = GraphSmoother(compute_covariance=False)
    worse = _others_rmse(est.estimate(rec, constraints=Constraints(anchors=tuple(bad))), rec, used)
    assert abs(worse - good) < 0.1
    assert [r[0] for r in est.rejected_constraints_] == ["the wrong one"]
    assert any("rejected the wrong one" in n for n in est.notes())


def test_llio_exp38_anchor_on_a_missed_stance_is_tied_to_its_time_and_a_wrong_one_changes_little():
    """Exp 38's footprint 20 lies in a stretch where the graph's detector sees no
    stance within 0.8 s; tied to that other footfall's stance it misfit by 0.9 m and
    the outlier test then dropped it. Tied to the keyframe at its time it is kept,
    and one extra anchor 5 m off (between two anchors) changes the others by < 0.1 m."""
    from footnav.data.constraints import anchors_from_footprints
    from footnav.estimators.graph import GraphSmoother

    rec = _llio(38)
    anchors, used = anchors_from_footprints(rec, 10)
    k = 25  # halfway between two anchors: the wrong one goes there, scored nowhere
    used = used.copy()
    used[k] = True
    est = GraphSmoother(compute_covariance=False)
    good = _others_rmse(est.estimate(rec, constraints=Constraints(anchors=anchors)), rec, used)
    assert [lab for lab, _ in est.snapped_.off_stance] == ["SensorConnectData_38 footprint 20"]
    assert est.rejected_constraints_ == [] and good < 0.3  # 0.48 m when it snapped to the other stance
    fp, t = rec.truth.footprints, rec.primary.t[rec.truth.footprint_indices]
    bad = tuple(sorted(anchors + (Anchor(float(t[k]), fp[k, 0] + 5.0, fp[k, 1], source="wrong"),), key=lambda a: a.t))
    est = GraphSmoother(compute_covariance=False)
    worse = _others_rmse(est.estimate(rec, constraints=Constraints(anchors=bad)), rec, used)
    assert [r[0] for r in est.rejected_constraints_] == ["wrong"] and abs(worse - good) < 0.1


def test_snap_knows_stances_apart_where_no_swing_keyframe_lies_between_them():
    """Two stances joined by a swing too short for a keyframe: every keyframe is a
    stance keyframe, and only the stance ids tell the stances apart."""
    kf_t = np.array([0.0, 0.05, 0.1, 0.15, 0.3, 0.35, 0.4, 0.45])
    in_stance = np.ones(8, bool)
    stance_id = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    loop = gc.snap(Constraints(closed_loop=True), kf_t, in_stance, "walk", stance_id=stance_id)
    assert [(k1, k2) for k1, k2, *_ in loop.revisits] == [(0, 7)]
    with pytest.raises(DataError, match="revisit 0/0.1 s: 0 s and 0.1 s snap to the same stance; a revisit needs two"):
        gc.snap(Constraints(revisits=(Revisit(0.0, 0.1),)), kf_t, in_stance, "walk", stance_id=stance_id)
    ok = gc.snap(Constraints(revisits=(Revisit(0.0, 0.4),)), kf_t, in_stance, "walk", stance_id=stance_id)
    assert [(k1, k2) for k1, k2, *_ in ok.revisits] == [(0, 6)]
    # per-sample flags: the runs of in_stance are the stances
    zv = np.array([1, 1, 1, 0, 1, 1, 1, 1], bool)
    assert len(gc.snap(Constraints(closed_loop=True), kf_t, zv, "walk").revisits) == 1
    with pytest.raises(DataError, match="--closed-loop needs a walk, but the recording holds a single stance"):
        gc.snap(Constraints(closed_loop=True), kf_t, np.ones(8, bool), "walk")
