"""PNS interface: presets, settings validation, input errors, figures and the CLI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.cli import main
from footnav.data import native
from footnav.data.model import ImuStream, Recording
from footnav.detectors.angular_rate import AngularRateDetector
from footnav.errors import ConfigError, DataError, EstimationError, OutputExistsError
from footnav.estimators import make_estimator
from footnav.estimators.pns import PNS, PRESETS
from tests.estimators.test_pns_synthetic import synthetic_walk

# (threshold, N, samples to save, CF threshold, k_s, k_d, scale, metric) per table
TABLES = {
    "foot-gx1": (0.35, 5, 20, 0.35, 1.0, 0.00075, 1.0, "xyz"),
    "foot-yei-lap6": (0.35, 3, 15, 0.101, 1.0, 0.01175, 1.0, "xyz"),
    "foot-yei-s3-laps7-9": (0.35, 5, 20, 0.35, 1.0, 0.091, 1.0, "xyz"),
    "foot-yei-s4-laps7-9": (0.35, 5, 20, 0.35, 1.0, 0.01175, 1.0, "xyz"),
    "shin": (1.0, 5, 20, 1.0, 1.0, 0.005, 1.094, "xy"),
    "lower-back": (0.5, 5, 20, 0.5, 1.0, 0.8, 12.137, "xy"),
    "chest": (0.252, 5, 20, 0.253, 1.0, 0.8, 18.824, "xy"),
    "foot-array-1": (0.35, 5, 20, 0.35, 1.0, 0.026, 1.0, "xyz"),
    "foot-array-2": (0.35, 5, 20, 0.35, 1.0, 0.01, 1.0, "xyz"),
    "foot-array-3": (0.35, 5, 20, 0.35, 1.0, 0.02, 1.0, "xyz"),
    "foot-array-4": (0.35, 5, 20, 0.35, 1.0, 0.04, 1.0, "xyz"),
}


@pytest.fixture(scope="module")
def short_walk():
    rec, truth = synthetic_walk(length_m=20.0)
    return rec, truth


@pytest.mark.parametrize("name", sorted(TABLES))
def test_presets_reproduce_the_tables(name):
    thr, n, save, cf, ks, kd, scale, metric = TABLES[name]
    est = make_estimator("pns", preset=name)
    assert isinstance(est, PNS) and isinstance(est.detector, AngularRateDetector)
    assert (est.detector.threshold, est.detector.n_consecutive, est.detector.metric) == (thr, n, metric)
    assert (est.samples_to_save, est.cf_threshold, est.k_s, est.k_d, est.scale) == (save, cf, ks, kd, scale)


def test_every_preset_runs(short_walk):
    rec, _ = short_walk
    assert set(TABLES) <= set(PRESETS)
    for name in PRESETS:
        traj = PNS.from_preset(name).estimate(rec)
        assert np.all(np.isfinite(traj.position))


def test_default_is_the_gx1_table_and_params_roundtrip():
    est = PNS()
    assert est.get_params()["k_d"] == PRESETS["foot-gx1"]["k_d"]
    est.set_params(detector__threshold=0.5, k_d=0.01)
    assert est.detector.threshold == 0.5 and est.k_d == 0.01
    assert est.clone().get_params() == est.get_params()


@pytest.mark.parametrize("params", [
    {"blend": "average"}, {"rate_product": "middle"}, {"fqa_order": "zyx"}, {"cf_metric": "z"},
    {"k_d": -1.0}, {"k_s": "big"}, {"samples_to_save": -1}, {"samples_to_save": 2.5}, {"scale": 0.0}, {"scale": -1.0}, {"scale": 1e-300}, {"cf_threshold": -1.0}, {"gravity": 0.0},
    {"use_magnetometer": "yes"}, {"declination": "north"}, {"cf_n_consecutive": 0}, {"detector": 3},
])
def test_bad_settings_raise_config_error(params):
    with pytest.raises(ConfigError):
        PNS(**params)


def test_unknown_setting_and_preset():
    with pytest.raises(ConfigError, match="no setting"):
        PNS().set_params(gain=1.0)
    with pytest.raises(ConfigError, match="no preset"):
        PNS.from_preset("foot-gx2")


def test_non_finite_input_names_the_sample(short_walk):
    rec, _ = short_walk
    s = rec.primary
    accel = s.accel.copy()
    accel[123, 2] = np.nan
    bad = rec.with_streams([dataclasses.replace(s, accel=accel)])
    with pytest.raises(DataError, match="sample 123"):
        PNS().estimate(bad)


def test_repeated_timestamp_is_a_data_error(short_walk):
    rec, _ = short_walk
    s = rec.primary
    t = s.t.copy()
    t[50] = t[49]
    with pytest.raises(DataError, match="sample 50"):
        PNS().estimate(rec.with_streams([dataclasses.replace(s, t=t)]))


def test_no_stance_is_an_estimation_error():
    n = 500
    t = np.arange(n) / 100.0
    gyro = np.tile([0.0, 3.0, 0.0], (n, 1))
    rec = Recording((ImuStream("imu0", t, gyro, np.tile([0.0, 0.0, -9.81], (n, 1))),))
    with pytest.raises(EstimationError, match="no stance"):
        PNS().estimate(rec)


def test_static_recording_stays_put(static_recording):
    traj = PNS().estimate(static_recording)
    assert traj.stance.all()
    assert np.all(traj.position == 0.0)
    # level at rest with the magnetometer as heading reference: identity attitude
    assert np.allclose(np.abs(traj.attitude[:, 0]), 1.0, atol=2e-3)


def test_scale_and_path_length_fit(short_walk):
    rec, _ = short_walk
    base = PNS().estimate(rec)
    scaled = PNS(scale=2.0).estimate(rec)
    assert np.allclose(scaled.position, 2.0 * base.position)
    fitted = PNS(fit_path_length=True).estimate(rec)
    assert fitted.path_length() == pytest.approx(rec.truth.path_length_m, rel=1e-9)
    no_len = dataclasses.replace(rec, truth=None)
    with pytest.raises(ConfigError, match="path length"):
        PNS(fit_path_length=True).estimate(no_len)


def test_declination_rotates_the_heading(short_walk):
    rec, _ = short_walk
    a = PNS().estimate(rec)  # start heading 0 (the walk starts northwards)
    # the synthetic field points 8.5° east of north; with declination 0 the
    # reference is the field itself, so headings are magnetic: the track turns by
    # -atan2(0.03, 0.2) relative to the start-referenced one
    b = PNS(declination=0.0).estimate(rec)
    ang = lambda p: np.arctan2(p[-1, 1], p[-1, 0])
    field_az = np.arctan2(0.03, 0.2)
    assert np.degrees(abs(ang(a.position) - ang(b.position) - field_az)) < 0.5


def test_plots_are_written_and_not_overwritten(short_walk, tmp_path):
    rec, _ = short_walk
    est = PNS()
    traj = est.estimate(rec)
    paths = est.plots(rec, traj, tmp_path)
    assert [p.name for p in paths] == ["synthetic-walk_pns_steps.png", "synthetic-walk_pns_gait.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OutputExistsError):
        est.plots(rec, traj, tmp_path)
    assert len(est.plots(rec, traj, tmp_path, force=True)) == 2


def test_cli_run_with_preset_set_and_plot(short_walk, tmp_path, capsys):
    rec, _ = short_walk
    src = native.write_recording(rec, tmp_path / "walk.h5")
    out = tmp_path / "traj.csv"
    figs = tmp_path / "figs"
    code = main(["run", str(src), "--estimator", "pns", "--preset", "foot-yei-lap6", "--set", "k_d=0.01",
                 "--set", "detector.n_consecutive=4", "--out", str(out), "--plot", str(figs)])
    assert code == 0, capsys.readouterr().err
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows.shape == (rec.primary.n_samples, 12)
    direct = PNS.from_preset("foot-yei-lap6", k_d=0.01, detector__n_consecutive=4).estimate(rec)
    assert np.allclose(rows[:, 1:4], direct.position, atol=1e-6)
    assert sorted(p.name for p in figs.iterdir()) == ["walk_pns_gait.png", "walk_pns_steps.png"]  # named after the file read
    # a bad setting is one line on stderr, exit status 2
    code = main(["run", str(src), "--estimator", "pns", "--set", "blend=avg", "--out", str(tmp_path / "b.csv")])
    assert code == 2 and "blend" in capsys.readouterr().err


def test_a_recording_that_starts_in_motion_starts_at_its_first_stance_and_says_so(short_walk):
    """Before: the first stance's attitude was applied at a mid-swing first sample,
    with no word of it."""
    rec, _ = short_walk
    s = rec.primary
    swing = np.flatnonzero(np.linalg.norm(s.gyro, axis=1) > 3.0)[0]  # the first brisk swing sample
    cut = rec.with_streams([dataclasses.replace(s, t=s.t[swing:], gyro=s.gyro[swing:], accel=s.accel[swing:],
                                                mag=None if s.mag is None else s.mag[swing:])])
    cut = dataclasses.replace(cut, truth=None)
    est = PNS()
    traj = est.estimate(cut)
    a = int(np.flatnonzero(traj.stance)[0])
    assert a > 0 and np.all(traj.position[: a + 1] == 0.0) and np.all(traj.velocity[:a] == 0.0)
    assert np.all(traj.attitude[:a] == traj.attitude[a])
    assert any("starts in motion" in n and f"({traj.t[a] - traj.t[0]:.2f} s)" in n for n in est.notes())
    whole = PNS()
    whole.estimate(rec)
    assert not any("starts in motion" in n for n in whole.notes())
