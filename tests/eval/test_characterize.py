"""``footnav characterize`` on synthetic static recordings with known noise.

The recording holds, per axis, white noise of a known density N plus flicker noise
of a known bias instability B (tests/eval/noise_synth.py derives its Allan floor
0.664·B in closed form), at the 3DM-GX5-25 datasheet values, so the datasheet
comparison must come out near 1 as well.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from footnav.cli import main
from footnav.data import native
from footnav.data.model import ImuStream, Recording, SourceInfo
from footnav.errors import ConfigError, DataError
from footnav.eval.characterize import CHANNELS, StaticCharacterization
from footnav.sensors import sensor_model
from tests.eval.noise_synth import flicker_noise, white_noise

FS = 100.0
N_SAMPLES = 2**19  # 87 min at 100 Hz
MODEL = sensor_model("3dm-gx5-25")


def _static_recording(seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.arange(N_SAMPLES) / FS
    gyro = white_noise(rng, N_SAMPLES, FS, MODEL.gyro_arw, shape=(3,)) + np.column_stack(
        [flicker_noise(rng, N_SAMPLES, FS, MODEL.gyro_bias_instability) for _ in range(3)]) + [1e-3, -2e-3, 5e-4]
    accel = white_noise(rng, N_SAMPLES, FS, MODEL.accel_vrw, shape=(3,)) + np.column_stack(
        [flicker_noise(rng, N_SAMPLES, FS, MODEL.accel_bias_instability) for _ in range(3)]) + [0.05, -0.02, -9.81]
    stream = ImuStream("imu0", t, gyro, accel, placement="unknown", nominal_rate_hz=FS)
    return Recording((stream,), source=SourceInfo(path="synthetic-static", format="test"))


@pytest.fixture(scope="module")
def static_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("static") / "static.h5"
    native.write_recording(_static_recording(), path)
    return path


def test_cli_recovers_white_noise_and_bias_instability_within_10_percent(static_file, tmp_path, capsys):
    out = tmp_path / "char"
    assert main(["characterize", str(static_file), "--out", str(out), "--datasheet", "3dm-gx5-25"]) == 0
    for name in ("summary.json", "psd.png", "histograms.png", "allan.png"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "allan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rate_hz"] == pytest.approx(FS)
    assert summary["n_samples"] == N_SAMPLES
    for ch in CHANNELS:
        entry = summary["channels"][ch]
        sensor = ch.split("_")[0]
        n_true = MODEL.gyro_arw if sensor == "gyro" else MODEL.accel_vrw
        b_true = MODEL.gyro_bias_instability if sensor == "gyro" else MODEL.accel_bias_instability
        assert entry["allan_si"]["white"] == pytest.approx(n_true, rel=0.10), ch
        assert entry["allan_si"]["bias_instability"] == pytest.approx(b_true, rel=0.10), ch
        # The PSD's flat part gives the same density (both settings).
        for settings in ("thesis", "default"):
            assert entry["psd_noise_density_si"][settings] == pytest.approx(n_true, rel=0.10), (ch, settings)
    gyro_x = summary["channels"]["gyro_x"]
    assert gyro_x["mean_si"] == pytest.approx(1e-3, abs=2e-4)
    assert summary["channels"]["accel_z"]["mean_si"] == pytest.approx(-9.81, abs=1e-3)
    # Datasheet units: 0.005 °/s/√Hz is 0.3 °/√h; 8 °/h.
    assert gyro_x["datasheet_units"]["white"]["value"] == pytest.approx(0.3, rel=0.1)
    assert gyro_x["datasheet_units"]["bias_instability"]["value"] == pytest.approx(8.0, rel=0.1)
    # Eq. 2.2 on the two-sided density is the ARW; on the one-sided one it is √2 high.
    eq22 = gyro_x["eq22_arw_deg_per_sqrt_h"]
    assert eq22["two_sided_psd"] == pytest.approx(0.3, rel=0.1)
    assert eq22["one_sided_psd"] / eq22["two_sided_psd"] == pytest.approx(np.sqrt(2))
    ds = summary["datasheet"]
    assert ds["model"] == "3dm-gx5-25"
    for sensor in ("gyro", "accel"):
        for term in ("white", "bias_instability"):
            assert ds[sensor][term]["ratio"] == pytest.approx([1, 1, 1], abs=0.10), (sensor, term)
    printed = capsys.readouterr().out
    assert "gyro_x" in printed and "wrote" in printed


def test_existing_outputs_need_force(static_file, tmp_path, capsys):
    out = tmp_path / "char"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    assert main(["characterize", str(static_file), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == "{}"


def test_moving_data_is_refused():
    rng = np.random.default_rng(1)
    n = 5000
    t = np.arange(n) / 100.0
    gyro = rng.normal(0, 0.001, (n, 3))
    gyro[2000:2400, 1] += 3.0  # a swing
    accel = np.tile([0, 0, -9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    rec = Recording((ImuStream("imu0", t, gyro, accel),), source=SourceInfo(path="walk.csv"))
    with pytest.raises(DataError, match="does not look static") as err:
        StaticCharacterization().run(rec)
    assert "walk.csv" in str(err.value) and "sample 2" in str(err.value)


def test_real_walk_is_refused_without_creating_outputs(tmp_path, capsys):
    from tests.conftest import require_dataset

    trial = require_dataset("pyshoe-vicon") / "2017-11-22-11-22-03.mat"
    out = tmp_path / "char"
    assert main(["characterize", str(trial), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("footnav: error: ") and "does not look static" in err and "2017-11-22-11-22-03" in err
    assert not out.exists()


def test_short_or_bad_input():
    rng = np.random.default_rng(2)
    t = np.arange(500) / 100.0
    rec = Recording((ImuStream("imu0", t, rng.normal(0, 1e-3, (500, 3)), np.tile([0, 0, -9.81], (500, 1))),))
    with pytest.raises(DataError, match="at least 1000"):
        StaticCharacterization().run(rec)
    with pytest.raises(ConfigError, match="unknown sensor model"):
        StaticCharacterization(datasheet="no-such-imu")


def test_a_constant_channel_is_named_not_blamed_on_the_record_length():
    """Before: 'too few usable cluster times to fit noise terms (record longer data)'."""
    rng = np.random.default_rng(3)
    t = np.arange(20000) / 100.0
    gyro = rng.normal(0, 1e-3, (20000, 3))
    gyro[:, 1] = 0.0
    accel = rng.normal(0, 1e-2, (20000, 3)) + [0, 0, -9.81]
    rec = Recording((ImuStream("imu0", t, gyro, accel),))
    with pytest.raises(DataError, match=r"channel\(s\) gyro_y hold one value over the whole record"):
        StaticCharacterization().run(rec)


def test_cross_check_with_the_simulator_static_scenario():
    """The simulator (footnav.data.simulate) builds bias instability differently (a
    sum of Gauss-Markov processes, not FFT-shaped 1/f noise): characterising its
    static scenario must give back the 3DM-GX5-25 densities and floors it was told."""
    from footnav.data.simulate import simulate
    from footnav.data.simulate.sensors import UnitErrors

    rec = simulate("static", sensor="3dm-gx5-25", timing=None, rate_hz=50.0, duration_s=1800.0,
                   errors=UnitErrors(quantize=False), seed=1)
    char = StaticCharacterization(datasheet="3dm-gx5-25").run(rec)
    ds = char.summary_["datasheet"]
    for sensor in ("gyro", "accel"):
        assert ds[sensor]["white"]["ratio"] == pytest.approx([1, 1, 1], abs=0.05), sensor
        # 30 min of data: each axis's floor scatters ±20 %; the median of three less.
        assert np.median(ds[sensor]["bias_instability"]["ratio"]) == pytest.approx(1.0, abs=0.15), sensor
