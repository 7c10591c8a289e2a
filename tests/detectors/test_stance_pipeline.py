"""The stance pipeline: its steps one by one (known answers), switched off, its
defaults (the graph's), its interface for a filter, and the cached SHOE statistic."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.data.model import intervals
from footnav.detectors.adaptive import AdaptiveSHOE
from footnav.detectors.inertial import SHOE
from footnav.detectors.labels import GivenStance, LabelDetector
from footnav.detectors.stance_pipeline import (
    DEFAULT_SHOE_THRESHOLD,
    StancePipeline,
    StanceRejection,
    fill_missed_stances,
    merge_short_swings,
    protect_stances,
    resolve_trust_limit,
    supported_stances,
    typical_swing,
)
from footnav.errors import ConfigError
from footnav.preprocessing import GyroDesaturation
from footnav.rotations import euler_to_quat
from footnav.sensors import sensor_model
from tests.estimators.graph_synthetic import array_recording


@pytest.fixture(scope="module")
def walk():
    rec, _ = array_recording([euler_to_quat(0.0, 0.0, 0.0)], [[0.0] * 3], [[0.0] * 3], seed=2, n_steps=8)
    return rec


# ------------------------------------------------------------- the steps


def test_fill_missed_stances_finds_a_busy_stance_in_a_double_swing():
    stat = np.full(1000, 1000.0)
    starts = np.arange(50, 1000, 100)
    for s in starts:
        stat[s : s + 40] = 1.0
    stat[starts[5] : starts[5] + 40] = 50.0  # a running stance: busy, above the threshold
    stance = stat < 10.0
    assert len(intervals(stance)) == len(starts) - 1
    filled = fill_missed_stances(stance, stat, 10.0, gap_ratio=1.5)
    assert len(intervals(filled)) == len(starts)
    assert np.all(filled[starts[5] : starts[5] + 40])
    # ordinary swings are left alone
    assert not np.any(filled & (stat >= 1000.0))
    assert np.array_equal(fill_missed_stances(stance, stat, 10.0, gap_ratio=0.0), stance)



def test_fill_missed_stances_leaves_a_slow_movement_alone():
    """A long swing whose statistic stays low throughout is slow motion (a crawl,
    a dragged foot), not a missed stance: re-detecting it would flag it all."""
    stat = np.full(1000, 1000.0)
    starts = np.arange(50, 1000, 100)
    for s in starts:
        stat[s : s + 40] = 1.0
    slow = slice(starts[4] + 40, starts[6])  # 160 samples between two stances
    stat[starts[5] : starts[5] + 40] = 1000.0  # no stance here ...
    stat[slow] = 50.0  # ... but the whole stretch moves slowly
    stance = stat < 10.0
    filled = fill_missed_stances(stance, stat, 10.0, gap_ratio=1.5)
    assert np.array_equal(filled, stance)
    # the same stretch with only a short dip is filled (the running case)
    stat[slow] = 1000.0
    stat[starts[5] : starts[5] + 40] = 50.0
    filled = fill_missed_stances(stat < 10.0, stat, 10.0, gap_ratio=1.5)
    assert np.all(filled[starts[5] : starts[5] + 40])
    # and with max_fraction=1 the slow stretch is filled as before
    stat[slow] = 50.0
    assert np.all(fill_missed_stances(stat < 10.0, stat, 10.0, gap_ratio=1.5, max_fraction=1.0)[slow])

def test_typical_swing_is_the_swing_a_typical_sample_is_in():
    # three 60-sample swings, then a slow stretch that chatters: eight 1-sample swings
    st = [[0, 40], [100, 140], [200, 240], [300, 340]]
    for k in range(8):
        st.append([341 + 2 * k, 342 + 2 * k])
    st = np.array(st)
    lengths = st[1:, 0] - st[:-1, 1]
    assert np.median(lengths) == 1  # the plain median sees the chatter
    assert typical_swing(st) == 60
    assert typical_swing(np.array([[0, 40]])) == 0.0


def test_protect_stances_keeps_a_real_stance_and_drops_a_false_one():
    # stances 0..4 with 60-sample swings; stance 2 a real one (40 samples),
    # and a variant where stance 2 is a 4-sample fragment inside a swing
    real = np.array([[0, 40], [100, 140], [200, 240], [300, 340], [400, 440]])
    stance_id = np.array([0, 0, 1, 1, 2, 2, 3, 3, 4, 4])
    active = list(range(10))
    z = {k: 10.0 for k in active}
    z[5] = 6.0  # the more consistent ZUPT of stance 2
    assert protect_stances([4, 5], active, z, stance_id, real, 2.0) == [4]  # 60 + 40 + 60 > 2 × 60
    assert protect_stances([4, 5], active, z, stance_id, real, 0.0) == [4, 5]  # disabled
    assert protect_stances([4], active, z, stance_id, real, 2.0) == [4]  # stance 2 keeps ZUPT 5 anyway
    assert protect_stances([0, 1], active, z, stance_id, real, 2.0) == [0, 1]  # the first stance: one swing only
    false = np.array([[0, 40], [100, 140], [168, 172], [200, 240], [300, 340], [400, 440]])
    sid = np.array([0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5])
    act = list(range(12))
    zz = {k: 10.0 for k in act}
    assert protect_stances([4, 5], act, zz, sid, false, 2.0) == [4, 5]  # dropping it leaves a 60-sample swing




def test_merge_short_swings_joins_chatter_and_keeps_steps():
    flags = np.zeros(100, bool)
    flags[0:20] = flags[23:40] = flags[70:90] = True  # a 3-sample gap (chatter), a 30-sample swing
    out = merge_short_swings(flags, 5)
    assert out[20:23].all() and not out[40:70].any()
    assert np.array_equal(intervals(out), [[0, 40], [70, 90]])
    assert np.array_equal(merge_short_swings(flags, 0), flags)
    # a leading or trailing swing is not between two stances and stays
    edge = np.zeros(10, bool)
    edge[3:8] = True
    assert np.array_equal(merge_short_swings(edge, 5), edge)




def test_rejection_selects_improbable_speeds_and_protects_a_real_stance():
    real = np.array([[0, 40], [100, 140], [200, 240], [300, 340], [400, 440]])
    stance_id = np.array([0, 0, 1, 1, 2, 2, 3, 3, 4, 4])
    active = list(range(10))
    z = {k: 1.0 for k in active}
    z[4], z[5], z[7] = 9.0, 6.0, 4.5
    rej = StanceRejection(sigma=4.0, keep_ratio=2.0)
    assert rej.select(z, active, stance_id, real) == [4, 7]  # stance 2 keeps its ZUPT 5
    assert StanceRejection(sigma=4.0, keep_ratio=0.0).select(z, active, stance_id, real) == [4, 5, 7]
    assert StanceRejection(sigma=10.0).select(z, active, stance_id, real) == []
    assert rej.chi2_gate() == 16.0  # |v|/σ > 4  <=>  vᵀ(σ²I)⁻¹v > 16
    for bad in ({"sigma": 0.0}, {"sigma": float("nan")}, {"rounds": 0}, {"rounds": 1.5}, {"keep_ratio": -1.0}):
        with pytest.raises(ConfigError, match="stance-rejection"):
            StanceRejection(**bad)


def test_trust_limit_comes_from_the_sensor_model_unless_given():
    class Rec:
        def __init__(self, model):
            self.metadata = {"sensor_model": model}

    assert resolve_trust_limit("auto", Rec("3dm-gx3-25")) == sensor_model("3dm-gx3-25").gyro_trust_limit == 9.0
    assert resolve_trust_limit("auto", Rec("3dm-gx5-25")) is None
    assert resolve_trust_limit("auto", Rec("no-such-unit")) is None  # generic-mems
    assert resolve_trust_limit("auto", Rec("3dm-gx5-25"), sensor="3dm-gx3-25") == 9.0
    assert resolve_trust_limit("auto", None, sensor=sensor_model("3dm-gx3-25")) == 9.0
    assert resolve_trust_limit(7.5, Rec("3dm-gx5-25")) == 7.5
    assert resolve_trust_limit(None, Rec("3dm-gx3-25")) is None
    for bad in ({"trust_limit": -1.0}, {"trust_limit": "high"}, {"trust_limit": True}, {"trust_scale": 0.5}):
        with pytest.raises(ConfigError, match="trust_"):
            StancePipeline(**bad)


def test_trust_mask_flags_each_axis_beyond_the_limit(walk):
    s = walk.primary
    gyro = np.zeros((s.n_samples, 3))
    gyro[10, 0], gyro[11, 1], gyro[12, 2], gyro[13] = 9.5, -9.01, 8.99, 20.0
    stream = dataclasses.replace(s, gyro=gyro)
    pipe = StancePipeline(detector=GivenStance.of(np.ones(s.n_samples, bool)), trust_limit=9.0).run(stream)
    want = np.zeros_like(gyro, bool)
    want[10, 0] = want[11, 1] = True
    want[13] = True
    assert np.array_equal(pipe.trust_mask_, want) and pipe.trust_limit_ == 9.0
    assert np.array_equal(pipe.trust_mask(-gyro), want)
    assert StancePipeline(detector=pipe.detector, trust_limit=None).run(stream).trust_mask_ is None
    # "auto" needs the recording's sensor: unprepared, no limit is assumed
    assert StancePipeline(detector=pipe.detector).run(stream).trust_mask_ is None


# ------------------------------------------------------- the pipeline as a whole


def test_defaults_are_the_graphs():
    p = StancePipeline()
    assert isinstance(p.detector, AdaptiveSHOE) and p.detector.threshold == DEFAULT_SHOE_THRESHOLD == 1e8
    assert (p.gap_fill, p.merge_swing, p.desaturation, p.trust_limit, p.trust_scale) == (3.5, 0.0, None, "auto", 50.0)
    assert (p.rejection.sigma, p.rejection.rounds, p.rejection.keep_ratio) == (4.0, 1, 2.0)


def test_settings_round_trip_and_bad_ones_fail_early():
    p = StancePipeline(desaturation=True, merge_swing=0.1)
    params = p.get_params()
    assert params["detector"]["name"] == "shoe-adaptive" and params["rejection"]["name"] == "stance-rejection"
    again = StancePipeline(**params)
    assert again.get_params() == params and isinstance(again.desaturation, GyroDesaturation)
    assert StancePipeline(rejection=None).rejection is None
    assert StancePipeline(rejection={"sigma": 3.0}).rejection.sigma == 3.0
    c = p.clone()
    assert c.get_params() == params and c.detector is not p.detector
    p.set_params(detector__threshold=1e7, rejection__keep_ratio=0.0)
    assert p.detector.threshold == 1e7 and p.rejection.keep_ratio == 0.0
    for bad in ({"gap_fill": -1.0}, {"gap_fill": True}, {"merge_swing": "long"}, {"detector": "shoe"},
                {"rejection": "yes"}, {"desaturation": {"bandwidth": 1}}):
        with pytest.raises(ConfigError):
            StancePipeline(**bad)


class _Busy(SHOE):
    """SHOE whose statistic is given (a stance the walking threshold misses)."""

    def statistic(self, stream):
        return self._stat


def test_run_is_detection_then_gap_fill_then_merging(walk):
    """An independent composition of the steps gives the same flags, and each
    step switched off drops out."""
    s = walk.primary
    stat = SHOE().statistic(s).copy()
    flags = stat < 3e5
    st = intervals(flags)
    assert len(st) >= 6
    a, b = st[len(st) // 2]
    stat[a:b] = 2e6  # a busy stance in the middle of the walk
    d = _Busy(threshold=3e5)
    d._stat = stat
    plain = StancePipeline(detector=d, gap_fill=0.0, trust_limit=None).run(s)
    assert np.array_equal(plain.stance_, stat < 3e5) and plain.filled_ == 0 and plain.statistic_ is None
    # the double swing is ~2.8 median swings here (0.6 s swings, 0.5 s stances)
    filled = StancePipeline(detector=d, gap_fill=2.0, trust_limit=None).run(s)
    want = fill_missed_stances(stat < 3e5, stat, 3e5, 2.0)
    assert filled.stance_[a:b].all() and np.array_equal(filled.stance_, want) and filled.filled_ == b - a
    assert filled.threshold_ == 3e5 and "gap fill" in filled.notes_[0]
    dt = float(np.median(np.diff(s.t)))
    merged = StancePipeline(detector=d, gap_fill=2.0, merge_swing=0.2, trust_limit=None).run(s)
    assert np.array_equal(merged.stance_, merge_short_swings(want, int(round(0.2 / dt))))
    # swings are 0.6 s: a 0.7 s merge joins every stance into one, a 0.5 s merge none
    d0 = _Busy(threshold=3e5)
    d0._stat = np.where(flags, 1.0, 1e9)  # the walk without the missed stance
    joined = StancePipeline(detector=d0, gap_fill=0.0, merge_swing=0.7, trust_limit=None).run(s)
    inner = intervals(flags)
    assert len(intervals(joined.stance_)) == 1 and joined.merged_ > 0 and "merging" in joined.notes_[-1]
    assert np.array_equal(intervals(joined.stance_), [[inner[0, 0], inner[-1, 1]]])
    kept = StancePipeline(detector=d0, gap_fill=0.0, merge_swing=0.5, trust_limit=None).run(s)
    assert kept.merged_ == 0 and np.array_equal(kept.stance_, flags)


def test_a_lowered_adaptive_threshold_skips_gap_fill(walk):
    """The adaptive SHOE lowers its threshold for gentle motion; gap fill then
    stays off (there is no run to find missed stances in)."""
    s = walk.primary
    g = s.accel.mean(0)
    slow = dataclasses.replace(s, gyro=s.gyro * 0.02, accel=(s.accel - g) * 0.02 + g)
    det = AdaptiveSHOE(threshold=1e8)
    assert det.applied_threshold(slow) < 1e8
    pipe = StancePipeline(detector=det, gap_fill=1.01, trust_limit=None).run(slow)
    assert pipe.statistic_ is None and pipe.filled_ == 0
    assert np.array_equal(pipe.stance_, det.detect(slow))


def test_prepare_binds_labels_and_the_sensor(walk):
    with pytest.raises(ConfigError, match="labels"):
        StancePipeline(detector=LabelDetector(label="truth")).run(walk.primary)  # not bound
    meta = dataclasses.replace(walk, metadata={**walk.metadata, "sensor_model": "3dm-gx3-25"})
    p = StancePipeline(detector=LabelDetector(label="truth")).prepare(meta)
    assert p.trust_limit_ == 9.0
    out = p.run(meta.primary)
    assert np.array_equal(out.stance_, walk.truth.zero_velocity["truth"])
    assert StancePipeline().prepare(meta, sensor="3dm-gx5-25").trust_limit_ is None


def test_desaturation_is_off_unless_asked(walk):
    assert StancePipeline().desaturate(walk) is walk
    assert StancePipeline(desaturation=True).desaturate(walk).primary.n_samples == walk.primary.n_samples


def test_adaptive_shoe_computes_its_statistic_once_per_stream(walk, monkeypatch):
    calls = []
    original = SHOE.statistic

    def counted(self, stream):
        calls.append(1)
        return original(self, stream)

    monkeypatch.setattr(SHOE, "statistic", counted)
    det = AdaptiveSHOE(threshold=1e8)
    StancePipeline(detector=det, gap_fill=3.5, trust_limit=None).run(walk.primary)
    assert len(calls) == 1  # detect, applied_threshold and gap fill share it
    det.detect(walk.primary)
    assert len(calls) == 1
    other = dataclasses.replace(walk.primary, gyro=walk.primary.gyro * 1.01)
    first = det.statistic(other)
    assert len(calls) == 2 and not first.flags.writeable
    det.set_params(window=7)  # new settings, new statistic
    det.statistic(other)
    assert len(calls) == 3
    assert "_statistic_cache" not in vars(det.clone())
    np.testing.assert_array_equal(det.statistic(other), original(det, other))


def test_supported_stances_drops_only_the_runs_without_an_applied_update():
    stance = np.zeros(30, bool)
    stance[2:6] = stance[10:12] = stance[20:28] = True
    applied = np.zeros(30, bool)
    applied[[3, 27]] = True  # one update in the first and in the last run
    applied[15] = True  # an update outside any stance keeps nothing alive
    out = supported_stances(stance, applied)
    assert out[2:6].all() and out[20:28].all() and not out[10:12].any() and out.sum() == 12
    assert not supported_stances(stance, np.zeros(30, bool)).any()
    assert np.array_equal(supported_stances(stance, stance), stance)
    assert not supported_stances(np.zeros(5, bool), np.ones(5, bool)).any()
