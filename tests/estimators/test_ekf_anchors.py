"""Anchors as position updates of the EKF / EKF-RTS (footnav.estimators.ekf_anchors):
known answer on a simulated walk whose map is the truth turned and shifted, a wrong
anchor rejected, the numba and filterpy backends agreeing; revisits, the closed loop
and laps by stochastic cloning (known answers, a wrong one rejected, backends
agreeing, and without them the output bit-identical to the kernel before cloning)."""

from __future__ import annotations

from pathlib import Path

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


def test_anchor_gate_is_checked():
    with pytest.raises(ConfigError, match="anchor_gate"):
        make_estimator("ekf", anchor_gate=-1.0)


# ---------------------------------------------------------------- revisits (cloning)

BEFORE = Path(__file__).parent / "data" / "ekf_before_clones.npz"


@pytest.mark.parametrize("name", ["ekf", "ekf-rts"])
def test_without_revisits_the_output_is_bit_identical_to_before_cloning(walk, name):
    """``data/ekf_before_clones.npz``: every 25th sample of this walk's output,
    free and with its anchors, written by the kernel before cloning existed
    (commit 42059bd, x86-64, numba). The 15-state arithmetic must be untouched."""
    rec, _, _, anchors, _ = walk
    ref = np.load(BEFORE)
    for lab, cons in (("free", None), ("anchors", Constraints(anchors=anchors))):
        tr = make_estimator(name).estimate(rec, constraints=cons)
        for key in ("position", "position_cov", "attitude"):
            np.testing.assert_array_equal(getattr(tr, key)[::25], ref[f"{name}/{lab}/{key}"], err_msg=f"{lab} {key}")


def test_an_untied_clone_leaves_the_navigation_states_bit_identical(walk):
    """The widened kernel with a clone that is never tied nor measured (its block
    stays uncorrelated) repeats the 15-state arithmetic exactly: every extra term
    is a product with an exact zero."""
    from footnav.estimators import ekf_anchors

    rec = walk[0]
    est = make_estimator("ekf-rts")
    inp = est._inputs(rec)
    n = inp["zv"].shape[0]
    plain = est._run(inp, True)
    inert = ekf_anchors.RevisitPlan.none(n)
    inert.n_clones = 1
    inp["P0"] = ekf_anchors.widen_covariance(inp["P0"], 1)
    wide = est._run(inp, True, revisits=inert)
    for a, b in zip(plain[:7], wide[:7]):  # states, position covariance, bias variances
        np.testing.assert_array_equal(a, b)


def _end_error(traj) -> float:
    return float(np.linalg.norm(traj.position[-1, :2] - traj.position[0, :2]))


@pytest.mark.parametrize("name", ["ekf-rts", "ekf"])
def test_a_closed_loop_closes_the_simulated_loop(walk, name):
    rec = walk[0]
    assert rec.truth.closed_loop
    free = make_estimator(name).estimate(rec)
    est = make_estimator(name)
    closed = est.estimate(rec, constraints=Constraints(closed_loop=True))
    assert _end_error(free) > 0.3  # the free walk does not return to its start ...
    assert _end_error(closed) < 0.05  # ... the closed loop does (σ 0.05 m)
    assert est.rejected_constraints_ == []
    assert any("cloned position" in n for n in est.notes())


@pytest.fixture(scope="module")
def two_laps():
    from footnav.data.simulate import simulate

    return simulate("track", laps=2, rate_hz=100.0, timing=None, synchronous=True, sensor="3dm-gx5-25", seed=0)


def test_lap_constraints_lower_the_error_at_every_lap_boundary(two_laps):
    """Known answer: the walker passes the start at each true lap time; with the
    laps the smoothed positions there coincide with the first boundary's (and the
    truth's), without them they drift by metres."""
    from footnav.data.constraints import Laps

    rec = two_laps
    lt = np.asarray(rec.truth.lap_times)
    k = np.searchsorted(rec.primary.t, lt)
    free = make_estimator("ekf-rts").estimate(rec)
    est = make_estimator("ekf-rts")
    laps = est.estimate(rec, constraints=Constraints(laps=Laps(tuple(lt))))
    miss = lambda tr: np.linalg.norm(tr.position[k[1:], :2] - tr.position[k[0], :2], axis=1)
    assert miss(free).min() > 1.0
    assert miss(laps).max() < 0.25  # snapped to the nearest stance: a few cm of foot motion plus σ 0.05 m
    assert est.rejected_constraints_ == [] and est.revisit_status_.tolist() == [1, 1]


def test_a_wrong_revisit_is_rejected_and_noted(walk):
    rec, truth_map, ks, _, zv = walk
    t = rec.primary.t
    # two stances 10 m or more apart in the truth, given as a revisit
    d = np.linalg.norm(truth_map[ks] - truth_map[ks[0]], axis=1)
    far = ks[np.flatnonzero(d > 10.0)[0]]
    est = make_estimator("ekf-rts")
    traj = est.estimate(rec, constraints=Constraints(revisits=(Revisit(float(t[ks[0]]), float(t[far]), source="r.csv line 2"),),
                                                      closed_loop=True))
    assert [r[0] for r in est.rejected_constraints_] == ["r.csv line 2"]
    assert any("rejected r.csv line 2" in n for n in est.notes())
    assert _end_error(traj) < 0.05  # the right closed loop is still applied


@pytest.mark.parametrize("name", ["ekf", "ekf-rts"])
def test_backends_agree_with_revisits(walk, name):
    """Three clones and an anchor: a wrong revisit (two stances 11.5 m apart, to
    be gated), the closed loop (first stance to last) and a revisit from 0.5 s in
    the initial rest to the end, measured at the same last stance as the closed
    loop (applied one after the other): numba and filterpy agree, decisions too."""
    rec, truth_map, ks, anchors, zv = walk
    t = rec.primary.t
    assert np.linalg.norm(truth_map[ks[3]] - truth_map[ks[2]]) > 10.0
    revs = (Revisit(float(t[ks[2]]), float(t[ks[3]]), source="wrong"), Revisit(0.5, float(t[-1])))
    cons = Constraints(anchors=anchors[:3], revisits=revs, closed_loop=True)
    a_est, b_est = make_estimator(name), make_estimator(name, backend="filterpy")
    a, b = a_est.estimate(rec, constraints=cons), b_est.estimate(rec, constraints=cons)
    np.testing.assert_allclose(a.position, b.position, atol=1e-7)
    np.testing.assert_allclose(a.attitude, b.attitude, atol=1e-8)
    np.testing.assert_allclose(a.position_cov, b.position_cov, atol=1e-9)
    np.testing.assert_array_equal(a_est.revisit_status_, b_est.revisit_status_)
    assert a_est.revisit_status_.tolist() == [2, 1, 1]  # the wrong one gated, both ending at the last stance applied


def test_revisits_of_too_many_places_are_refused_in_one_line(walk):
    from footnav.estimators.ekf_anchors import MAX_CLONES

    rec, _, ks, _, _ = walk
    t = rec.primary.t
    revs = tuple(Revisit(float(t[ks[i]]), float(t[ks[i + 1]] + 0.0), source=f"r.csv line {i + 2}")
                 for i in range(MAX_CLONES + 1))
    with pytest.raises(ConfigError, match=f"at most {MAX_CLONES} revisited places") as info:
        make_estimator("ekf-rts").estimate(rec, constraints=Constraints(revisits=revs))
    assert "\n" not in str(info.value) and f"line {MAX_CLONES + 2}" in str(info.value)
