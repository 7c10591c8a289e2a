"""The pipeline layer: the run spec, the one settings syntax and value parser, the
one runner (footnav/pipeline.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from footnav.base import parse_bool
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.pipeline import RunSpec, parse_specs, parse_value, prepare, run_one, split_setting
from tests.eval.fakes import FakeEKF, walking_recording


@pytest.mark.parametrize("text, value", [
    ("true", True), ("False", False), ("YES", True), ("no", False), ("On", True), ("off", False),
    ("1", True), ("0", False), (" false ", False),
])
def test_booleans_accept_the_usual_words_in_any_case(text, value):
    assert parse_value("estimate_biases", text, current=True) is value
    assert parse_value("estimate_biases", text, annotation="bool") is value


@pytest.mark.parametrize("text", ["maybe", "2", "", "Falsey", "null"])
def test_a_boolean_setting_rejects_anything_else_in_one_line(text):
    with pytest.raises(ConfigError) as exc:
        parse_value("estimate_biases", text, current=False)
    assert str(exc.value) == (f"setting 'estimate_biases' is a boolean (true/false, yes/no, on/off, 1/0), "
                              f"got {text.strip()!r}")


def test_a_setting_that_is_a_bool_or_a_word_takes_both():
    """``mag_heading: bool | str`` (false, true or "stance"): not held to the bool words."""
    from footnav.estimators import ZuptEKF
    from footnav.pipeline import coerce_settings

    assert parse_value("mag_heading", "stance", current=False, annotation="bool | str") == "stance"
    assert parse_value("mag_heading", "true", current=False, annotation="bool | str") is True
    assert coerce_settings(ZuptEKF(), {"mag_heading": "stance", "estimate_biases": "on"}) == {
        "mag_heading": "stance", "estimate_biases": True}


def test_other_values_numbers_null_json_and_plain_text():
    assert parse_value("k", "0.01") == 0.01 and parse_value("k", "3e5") == 3e5 and parse_value("k", "7") == 7
    assert parse_value("k", "null") is None and parse_value("k", "None") is None
    assert parse_value("k", "TRUE") is True and parse_value("k", "false") is False  # an optional nested setting
    assert parse_value("k", "[1, 2.5]") == [1, 2.5] and parse_value("k", '{"band": 0.2}') == {"band": 0.2}
    assert parse_value("k", "__import__('os')") == "__import__('os')"  # never evaluated
    assert parse_value("k", "timestamps") == "timestamps"
    with pytest.raises(ConfigError, match="'k': 'NaN' is not a finite number"):
        parse_value("k", "NaN")


def test_parse_bool_from_python_values():
    assert parse_bool(np.bool_(True), "x") is True and parse_bool(0, "x") is False
    with pytest.raises(ConfigError, match="'x' is a boolean"):
        parse_bool(2, "x")


def test_split_setting_targets_and_nested_keys():
    assert split_setting("detector.threshold=3e5") == (None, "detector__threshold", "3e5")
    assert split_setting("ekf:zupt_sigma=0.02") == ("ekf", "zupt_sigma", "0.02")
    assert split_setting("a=b=c") == (None, "a", "b=c")
    for bad in ("novalue", "=1", ":k=1"):
        with pytest.raises(ConfigError, match=r"--set expects \[ESTIMATOR:\]KEY=VALUE"):
            split_setting(bad)


def test_a_false_boolean_switches_the_setting_off():
    """issue 18.4: ``--set estimate_biases=False`` used to give the same output as true."""
    on = RunSpec("ekf", settings={"estimate_biases": "true"}).build()
    off = RunSpec("ekf", settings={"estimate_biases": "False"}).build()
    assert on.estimate_biases is True and off.estimate_biases is False
    with pytest.raises(ConfigError, match="'estimate_biases' is a boolean .* got 'maybe'"):
        RunSpec("ekf", settings={"estimate_biases": "maybe"}).build()
    # the Python API too: a bool field given text is parsed, not bool()-ed
    assert FakeEKF().clone().set_params().drift == 0.01
    from footnav.estimators import make_estimator

    assert make_estimator("ekf", estimate_biases="off").estimate_biases is False


def test_graph_use_magnetometer_false_is_false():
    pytest.importorskip("gtsam")
    assert RunSpec("graph", settings={"use_magnetometer": "False"}).build().use_magnetometer is False


def test_specs_target_one_estimator_or_every_one_that_has_the_setting():
    pns, ekf = parse_specs(["pns", "ekf"], ["ekf:zupt_sigma=0.02", "detector.threshold=0.5"])
    assert ekf.settings == {"zupt_sigma": "0.02", "detector__threshold": "0.5"}
    assert pns.settings == {"detector__threshold": "0.5"}
    with pytest.raises(ConfigError, match="no estimator of pns, ekf has a setting 'no_such'"):
        parse_specs(["pns", "ekf"], ["no_such=1"])
    with pytest.raises(ConfigError, match="'graph' is not one of the estimators \\(pns, ekf\\)"):
        parse_specs(["pns", "ekf"], ["graph:k=1"])
    notes = []
    parse_specs(["pns", "ekf"], ["zupt_sigma=0.02", "ekf:gate_protect=0.2"], notes=notes)
    assert notes == ["--set zupt_sigma=0.02 applies to ekf only: pns has no setting 'zupt_sigma'"]
    (single,) = parse_specs(["ekf"], ["no_such=1"])  # one estimator: its build names the setting
    with pytest.raises(ConfigError, match="has no setting 'no_such'"):
        single.build()


def test_detector_threshold_and_preset_reach_the_estimator():
    (spec,) = parse_specs(["ekf"], detector="ared", threshold=0.2)
    est = spec.build()
    assert type(est.detector).__name__ == "ARED" and est.detector.threshold == 0.2
    (spec,) = parse_specs(["ekf"], threshold=4e5)
    assert spec.build().detector.threshold == 4e5
    from footnav.estimators import estimator_class

    preset = sorted(estimator_class("ekf").presets)[0]
    (spec,) = parse_specs(["ekf"], presets=preset)
    assert spec.build().get_params() == estimator_class("ekf").from_preset(preset).get_params()
    with pytest.raises(ConfigError, match="--preset nope: no estimator of ekf, pns has that preset"):
        parse_specs(["ekf", "pns"], presets=["nope"])


def test_constraints_field_defaults_to_none():
    assert RunSpec("ekf").constraints is None
    assert RunSpec("ekf").to_dict() == {"estimator": "ekf", "preset": None, "settings": {}, "detector": None,
                                        "threshold": None, "fusion": None, "constraints": None}


def _array(rec, n=2):
    s = rec.primary
    return rec.with_streams([dataclasses.replace(s, name=f"imu{k}") for k in range(n)])


def test_prepare_fuses_an_array_for_a_single_imu_estimator_with_a_note():
    rec = _array(walking_recording(seconds=4.0))
    spec = RunSpec(FakeEKF())
    fused, notes = prepare(rec, spec)
    assert len(fused.streams) == 1 and fused.primary.name == "fused"
    assert notes == [f"{rec.name} has 2 IMU streams: ekf ran on their 'average' fusion (pass fusion=/--fusion to choose)"]
    with pytest.raises(DataError, match="recording has 2 IMU streams; estimator 'ekf' uses one: pass --fusion"):
        prepare(rec, spec, default_fusion=None)
    same, notes = prepare(rec.with_streams([rec.primary]), spec)
    assert len(same.streams) == 1 and notes == []


@dataclasses.dataclass
class _NaNEstimator(FakeEKF):
    def estimate(self, rec):
        traj = super().estimate(rec)
        pos = traj.position.copy()
        pos[7:] = np.nan
        return dataclasses.replace(traj, position=pos)


def test_run_one_returns_trajectory_timing_settings_and_refuses_nan_paths():
    rec = walking_recording(seconds=4.0)
    run = run_one(RunSpec(FakeEKF(), settings={"drift": "0.02"}), rec)
    assert run.settings["drift"] == 0.02 and run.trajectory.n_samples == rec.primary.n_samples
    assert run.runtime_s >= 0 and run.notes == [] and run.input is rec
    with pytest.raises(EstimationError, match="^non-finite position from sample 7$"):
        run_one(RunSpec(_NaNEstimator()), rec)


def test_a_setting_that_takes_a_word_or_a_number_keeps_both():
    """zupt_gate is a chi-square threshold or "pipeline": the numeric check of --set
    values must leave the word alone (its annotation says float | str)."""
    assert RunSpec("ekf", settings={"zupt_gate": "pipeline"}).build().zupt_gate == "pipeline"
    assert RunSpec("ekf", settings={"zupt_gate": "16.3"}).build().zupt_gate == 16.3
    with pytest.raises(ConfigError, match="zupt_gate must be a chi-square threshold"):
        RunSpec("ekf", settings={"zupt_gate": "sometimes"}).build()
