"""Anchors as position updates of the EKF / EKF-RTS (footnav.estimators.ekf_anchors):
known answer on a simulated walk whose map is the truth turned and shifted, a wrong
anchor rejected, the numba and filterpy backends agreeing, relative constraints refused."""

from __future__ import annotations

import numpy as np
import pytest

from footnav.data.constraints import Anchor, Constraints, Revisit
from footnav.errors import ConfigError
from footnav.estimators import make_estimator

YAW, SHIFT = 0.7, np.array([30.0, -12.0])


@pytest.fixture(scope="module")
def walk():
    from footnav.data.simulate import simulate

    rec = simulate("corridor", seed=1)
    c, s = np.cos(YAW), np.sin(YAW)
    Rz = np.array([[c, -s], [s, c]])
    truth_map = rec.truth.position[:, :2] @ Rz.T + SHIFT  # the "map": truth turned and shifted
    zv = next(iter(rec.truth.zero_velocity.values()))
    t = rec.primary.t
    # one anchor per ~8 s at the middle sample of a true stance
    starts = np.flatnonzero(np.diff(zv.astype(int)) == 1) + 1
    ends = np.flatnonzero(np.diff(zv.astype(int)) == -1) + 1
    mids = [(a + b) // 2 for a, b in zip(starts, ends[ends > starts[0]])]
    picked, last = [], -np.inf
    for k in mids:
        if t[k] - last >= 8.0:
            picked.append(k)
            last = t[k]
    anchors = tuple(Anchor(float(t[k]), *truth_map[k], source=f"anchor {i}") for i, k in enumerate(picked))
    return rec, truth_map, np.array(picked), anchors, zv


def _stance_rmse(traj, truth_map, zv, skip=()):
    keep = zv.copy()
    keep[list(skip)] = False
    return float(np.sqrt(np.mean(np.sum((traj.position[keep, :2] - truth_map[keep]) ** 2, axis=1))))


@pytest.mark.parametrize("name", ["ekf-rts", "ekf"])
def test_anchors_put_the_walk_in_the_map_frame(walk, name):
    rec, truth_map, ks, anchors, zv = walk
    assert len(anchors) >= 5
    free = make_estimator(name).estimate(rec)
    est = make_estimator(name)
    traj = est.estimate(rec, constraints=Constraints(anchors=anchors))
    # without anchors the output is in the start frame, tens of metres from the map
    assert _stance_rmse(free, truth_map, zv) > 10.0
    # between the first and the last anchor (outside them the walk is extrapolated)
    outside = np.r_[np.arange(ks[0]), np.arange(ks[-1] + 1, len(zv))]
    inside = _stance_rmse(traj, truth_map, zv, outside)
    # at the anchors both sit on them (the filter is updated there)
    err = np.linalg.norm(traj.position[ks, :2] - truth_map[ks], axis=1)
    assert err.max() < 0.15
    if name == "ekf-rts":
        # the smoother carries each anchor backward: between them it stays on the map
        assert inside < 0.2 and _stance_rmse(traj, truth_map, zv) < 0.4
    else:
        # the filter only jumps at each anchor and drifts in between
        assert 0.4 < inside < 1.2
    assert any("map frame" in n for n in est.notes()) and est.rejected_constraints_ == []


def test_one_anchor_translates_only(walk):
    rec, truth_map, ks, anchors, zv = walk
    est = make_estimator("ekf-rts")
    traj = est.estimate(rec, constraints=Constraints(anchors=anchors[2:3]))
    assert np.linalg.norm(traj.position[ks[2], :2] - truth_map[ks[2]]) < 0.05
    assert any("one place: yaw kept" in n for n in est.notes())


def test_a_5m_wrong_anchor_is_rejected_and_noted(walk):
    rec, truth_map, ks, anchors, zv = walk
    good = make_estimator("ekf-rts").estimate(rec, constraints=Constraints(anchors=anchors))
    bad = list(anchors)
    m = len(bad) // 2
    bad[m] = Anchor(bad[m].t, bad[m].x + 5.0, bad[m].y, source="the wrong one")
    est = make_estimator("ekf-rts")
    worse = est.estimate(rec, constraints=Constraints(anchors=tuple(bad)))
    assert [r[0] for r in est.rejected_constraints_] == ["the wrong one"]
    assert any("rejected the wrong one" in n for n in est.notes())
    skip = [ks[m]]
    assert abs(_stance_rmse(worse, truth_map, zv, skip) - _stance_rmse(good, truth_map, zv, skip)) < 0.05
    # with the gate off it is taken and bends the walk
    est0 = make_estimator("ekf-rts", anchor_gate=0.0)
    taken = est0.estimate(rec, constraints=Constraints(anchors=tuple(bad)))
    assert np.linalg.norm(taken.position[ks[m], :2] - truth_map[ks[m]]) > 4.0


@pytest.mark.parametrize("name", ["ekf", "ekf-rts"])
def test_backends_agree_with_anchors(walk, name):
    rec, truth_map, ks, anchors, zv = walk
    bad = list(anchors)
    bad[2] = Anchor(bad[2].t, bad[2].x, bad[2].y + 5.0, source="wrong")  # the gate's decision must agree too
    cons = Constraints(anchors=tuple(bad))
    a_est, b_est = make_estimator(name), make_estimator(name, backend="filterpy")
    a, b = a_est.estimate(rec, constraints=cons), b_est.estimate(rec, constraints=cons)
    np.testing.assert_allclose(a.position, b.position, atol=1e-7)
    np.testing.assert_allclose(a.attitude, b.attitude, atol=1e-8)
    np.testing.assert_allclose(a.position_cov, b.position_cov, atol=1e-9)
    assert [r[0] for r in a_est.rejected_constraints_] == [r[0] for r in b_est.rejected_constraints_] == ["wrong"]
    assert a_est.rejected_constraints_[0][1] == pytest.approx(b_est.rejected_constraints_[0][1], rel=1e-9)


def test_relative_constraints_are_refused_in_one_line(walk):
    rec = walk[0]
    for cons in (Constraints(closed_loop=True), Constraints(revisits=(Revisit(1.0, 20.0),))):
        with pytest.raises(ConfigError, match="takes anchors only.*use the graph") as info:
            make_estimator("ekf-rts").estimate(rec, constraints=cons)
        assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="anchor_gate"):
        make_estimator("ekf", anchor_gate=-1.0)
