"""The malformed-input corpus: every file gives one line ``footnav: error: ...``
naming the file (and the place), exit status 2, no traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from footnav.cli import main

HERE = Path(__file__).resolve().parent / "malformed"
MANIFEST = json.loads((HERE / "MANIFEST.json").read_text())


def test_corpus_is_big_enough_and_complete():
    assert len(MANIFEST) >= 15
    for name in MANIFEST:
        assert (HERE / name).exists(), name


@pytest.mark.parametrize("name", sorted(MANIFEST))
def test_malformed_input_gives_one_line_error(name, capsys):
    entry = MANIFEST[name]
    path = HERE / name
    rc = main(["info", str(path), *entry["args"]])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("footnav: error: ")
    assert str(path) in lines[0]
    assert entry["expect"] in lines[0]
    assert "Traceback" not in err


def test_convert_of_malformed_input_fails_the_same_way(tmp_path, capsys):
    out = tmp_path / "x.h5"
    rc = main(["convert", str(HERE / "sc_nan_sample.csv"), "--out", str(out)])
    assert rc == 2 and not out.exists()
    assert "sample 57" in capsys.readouterr().err


def test_subprocess_exit_status_and_single_line():
    path = HERE / "sc_truncated.csv"
    proc = subprocess.run([sys.executable, "-m", "footnav", "info", str(path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("footnav: error: ")
    assert "line 401" in proc.stderr and "truncated" in proc.stderr


def test_folder_and_missing_file(tmp_path, capsys):
    assert main(["info", str(tmp_path)]) == 2
    assert "folder" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "nope.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["info", str(HERE / "empty.csv"), "--format", "no-such-format"]) == 2
    assert "unknown format" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# Generated hostile cases (issue 18): each gives its true cause in one line, or the
# documented behaviour. Inputs are written from a simulated walk, so the only thing
# wrong with each file is the defect it was made with.

import dataclasses
import re
import errno
import os
import signal

import numpy as np

from footnav.data import native
from footnav.data.model import Recording
from footnav.data.readers import load_recording
from footnav.data.validation import find_gaps, recording_gaps, truth_glitches, validate_recording
from footnav.errors import DataError

GENERIC_HEADER = "t,gx,gy,gz,ax,ay,az"


@pytest.fixture(scope="module")
def walk():
    """72 s simulated corridor walk, 100 Hz uniform, 1 IMU (SI units)."""
    from footnav.data.simulate import simulate

    return simulate("corridor", 1, seed=0, timing=None, rate_hz=100.0)


@pytest.fixture(scope="module")
def still():
    """20 s simulated IMU at rest, 100 Hz."""
    from footnav.data.simulate import simulate

    return simulate("static", 1, seed=0, timing=None, rate_hz=100.0, duration_s=20.0)


def _csv(path, rec, t_scale=1.0, gyro_scale=1.0, accel_scale=1.0, n=None, gyro=None):
    s = rec.primary
    n = n or s.n_samples
    g = (s.gyro if gyro is None else gyro)[:n] * gyro_scale
    table = np.column_stack([s.t[:n] * t_scale, g, s.accel[:n] * accel_scale])
    np.savetxt(path, table, delimiter=",", fmt="%.9g", header=GENERIC_HEADER, comments="")
    return path


def _err(capsys, argv) -> str:
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("footnav: error: ") and "Traceback" not in err, err
    return lines[0]


def test_sane_generated_walk_passes(tmp_path, walk, capsys):
    """The control: the generated file without a defect is accepted."""
    p = _csv(tmp_path / "ok.csv", walk)
    assert main(["info", str(p)]) == 0
    assert "warnings:  none" in capsys.readouterr().out


# --- issue item 2: implausible timing or units ------------------------------------------
def test_time_in_ms_read_as_s(tmp_path, walk, capsys):
    p = _csv(tmp_path / "ms.csv", walk, t_scale=1000.0)
    for cmd in (["info", str(p)], ["run", str(p), "--estimator", "pns", "--out", str(tmp_path / "x.csv")]):
        line = _err(capsys, cmd)
        assert f"{p}: stream 'imu0': median sample rate 0.1 Hz is implausibly low" in line
        assert "milliseconds read as seconds" in line
    assert not (tmp_path / "x.csv").exists()


def test_rad_s_declared_as_deg_s(tmp_path, walk, capsys):
    p = _csv(tmp_path / "rad.csv", walk)
    line = _err(capsys, ["info", str(p), "--format", "generic-csv?units=gyro=deg/s"])
    assert "the accelerometer shows motion" in line and "rad/s declared as deg/s" in line and str(p) in line


def test_dead_gyro(tmp_path, walk, capsys):
    p = _csv(tmp_path / "dead.csv", walk, gyro_scale=0.0)
    line = _err(capsys, ["info", str(p)])
    assert line.endswith("stream 'imu0': the gyro reads exactly 0 on every axis in all 7196 samples "
                         "(dead sensor, or a missing gyro column filled with zeros)")
    g = walk.primary.gyro.copy()
    g[:, 2] = 0.0
    p2 = _csv(tmp_path / "deadz.csv", walk, gyro=g)
    assert main(["info", str(p2)]) == 0  # one dead axis: a warning (ideal planar test walks have them)
    assert "  - stream 'imu0': gyro axis z reads exactly 0 in all 7196 samples" in capsys.readouterr().out


def test_deg_s_static_recording_names_the_unit(tmp_path, still, capsys):
    """Before: the PNS said 'raise its threshold'. The rest bias in deg/s is tens of
    "rad/s"; a gyro at rest reads near zero whatever the motion."""
    g = still.primary.gyro + np.array([0.01, -0.02, 0.015])  # a bias of about 1.5 deg/s
    p = _csv(tmp_path / "degs.csv", still, gyro=np.degrees(g))
    for cmd in (["info", str(p)], ["run", str(p), "--estimator", "pns", "--out", str(tmp_path / "x.csv")]):
        line = _err(capsys, cmd)
        assert "the accelerometer is still for" in line and "but the gyro says it tilts at" in line
        assert "this looks like deg/s, not rad/s" in line


def _as_native(tmp_path, rec, name, **stream_changes):
    s = dataclasses.replace(rec.primary, **stream_changes)
    return native.write_recording(dataclasses.replace(rec, streams=(s,)), tmp_path / name)


@pytest.mark.parametrize("defect,expect", [
    ("deg", "angular rate reaches"),
    ("g", "this looks like g, not m/s²"),
])
def test_native_files_are_validated_by_run_and_info(tmp_path, walk, capsys, defect, expect):
    """Issue item 5: an .h5 holding deg/s or g ran to an 8 km trajectory."""
    s = walk.primary
    change = {"gyro": np.degrees(s.gyro)} if defect == "deg" else {"accel": s.accel / 9.80665}
    p = _as_native(tmp_path, walk, f"{defect}.h5", **change)
    for cmd in (["info", str(p)], ["run", str(p), "--estimator", "pns", "--out", str(tmp_path / "x.csv")]):
        line = _err(capsys, cmd)
        assert line.startswith(f"footnav: error: {p}: stream 'imu0': ") and expect in line  # names the .h5
    with pytest.raises(DataError, match=expect):
        native.read_recording(p)  # the API too


# --- issue item 3: gaps -----------------------------------------------------------------
def _with_gap(rec, at: int, gap_s: float) -> Recording:
    s = rec.primary
    t = s.t.copy()
    t[at:] += gap_s
    tr = dataclasses.replace(rec.truth, position_t=t)
    return dataclasses.replace(rec, streams=(dataclasses.replace(s, t=t),), truth=tr)


def test_gaps_are_structured(walk):
    rec = _with_gap(walk, 3000, 2.0)
    gaps = recording_gaps(rec)
    assert [(g.sample, round(g.dt, 6)) for g in gaps] == [(3000, 2.01)]
    assert gaps[0].as_dict() == {"sample": 3000, "t": float(rec.primary.t[3000]), "dt": gaps[0].dt}
    assert find_gaps(walk.primary.t) == []
    assert recording_gaps(rec, min_dt=5.0) == []


@pytest.mark.parametrize("gap_s", [2.0, 1e6])
def test_pns_bridges_gaps_with_a_note(tmp_path, walk, capsys, gap_s):
    """A 1e6 s gap gave a trajectory ending 8e11 m away, silently. Now the PNS
    bridges it (the trajectory keeps the recording's timestamps) and says so."""
    from footnav.estimators import make_estimator

    rec = _with_gap(walk, 3000, gap_s)
    est = make_estimator("pns")
    traj = est.estimate(rec)
    ref = make_estimator("pns").estimate(walk)
    np.testing.assert_array_equal(traj.t, rec.primary.t)
    # bridging a gap = the walk without it: same path to within a sample's motion
    assert np.max(np.abs(traj.position - ref.position)) < 0.05
    assert len(est.notes()) == 1 and est.notes()[0].startswith("bridged 1 timestamp gap(s) longer than 0.25 s")
    p = native.write_recording(rec, tmp_path / "gap.h5")
    assert main(["run", str(p), "--estimator", "pns", "--out", str(tmp_path / "g.csv")]) == 0
    out, err = capsys.readouterr()
    assert "footnav: warning: " in err and "1 timestamp gap(s) longer than 0.25 s" in err
    assert "pns: bridged 1 timestamp gap(s)" in out


# --- issue item 6/7: outputs --------------------------------------------------------------
def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_on_h5_and_csv_outputs(tmp_path, walk, capsys, monkeypatch):
    """ENOSPC simulated by monkeypatching the file write (no root for a tmpfs): one
    line, exit 2, no hidden temporary file. HDF5 is built in memory, so h5py never
    meets the full disk (it used to crash with exit 139)."""
    import footnav.outputs as outputs

    src = native.write_recording(walk, tmp_path / "src.h5")
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, *_):
            _enospc()

        def __getattr__(self, name):
            return getattr(self.fh, name)

    monkeypatch.setattr(outputs.os, "fdopen", lambda *a, **k: Full(real_fdopen(*a, **k)))
    for cmd, out in ((["convert", str(src)], "c.h5"), (["simulate", "--seed", "1", "--scenario", "static"], "s.h5"),
                     (["run", str(src), "--estimator", "pns"], "r.h5"), (["run", str(src), "--estimator", "pns"], "r.csv")):
        line = _err(capsys, [*cmd, "--out", str(tmp_path / out)])
        assert line == f"footnav: error: {tmp_path / out}: cannot write: no space left on the device (nothing was written)"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src.h5"]


def test_free_space_is_checked_before_h5py_writes(tmp_path, walk, monkeypatch):
    import shutil

    import footnav.outputs as outputs

    monkeypatch.setattr(outputs.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(outputs.OutputError, match=r"not enough disk space: needs up to .* MB, 0.0 MB free"):
        native.write_recording(walk, tmp_path / "x.h5")
    assert list(tmp_path.iterdir()) == []


def test_output_folder_not_writable_fails_before_the_work(tmp_path, walk, capsys, monkeypatch):
    """As root a mode-0500 folder is writable, so os.access is patched for it."""
    import footnav.outputs as outputs

    src = native.write_recording(walk, tmp_path / "src.h5")
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(outputs.os, "access", lambda p, m: False if Path(p) == ro else real(p, m))
    calls = []
    monkeypatch.setattr("footnav.estimators.pns.estimator.PNS.estimate", lambda *a: calls.append(1))
    line = _err(capsys, ["run", str(src), "--estimator", "pns", "--out", str(ro / "x.csv")])
    assert line == f"footnav: error: {ro / 'x.csv'}: folder {ro} is not writable" and not calls


def test_output_that_is_a_folder(tmp_path, walk, capsys):
    src = native.write_recording(walk, tmp_path / "src.h5")
    d = tmp_path / "d.csv"
    d.mkdir()
    line = _err(capsys, ["run", str(src), "--estimator", "pns", "--out", str(d), "--force"])
    assert line == f"footnav: error: {d}: is a folder; give a file name (--force does not replace folders)"
    (tmp_path / "d.h5").mkdir()
    line = _err(capsys, ["convert", str(src), "--out", str(tmp_path / "d.h5"), "--force"])
    assert line == f"footnav: error: {tmp_path / 'd.h5'}: is a folder; give a file name (--force does not replace folders)"


def test_plot_naming_a_file_and_colliding_outputs(tmp_path, walk, capsys):
    src = native.write_recording(walk, tmp_path / "src.h5")
    f = tmp_path / "figs"
    f.write_text("x")
    line = _err(capsys, ["run", str(src), "--estimator", "pns", "--out", str(tmp_path / "t.csv"), "--plot", str(f)])
    assert line == f"footnav: error: {f}: exists and is not a folder"
    line = _err(capsys, ["run", str(src), "--estimator", "pns", "--out", str(tmp_path / "p" / "t.csv"),
                         "--plot", str(tmp_path / "p")])
    assert "outputs collide" in line
    assert not (tmp_path / "t.csv").exists() and not (tmp_path / "p").exists()


def test_existing_figure_fails_before_the_trajectory_is_written(tmp_path, walk, capsys):
    src = native.write_recording(walk, tmp_path / "src.h5")
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "src_pns_steps.png").write_text("a figure the user had")
    line = _err(capsys, ["run", str(src), "--estimator", "pns", "--out", str(tmp_path / "t.csv"), "--plot", str(figs)])
    assert line == f"footnav: error: {figs / 'src_pns_steps.png'}: exists; pass --force to overwrite it"
    assert not (tmp_path / "t.csv").exists() and (figs / "src_pns_steps.png").read_text() == "a figure the user had"


@pytest.mark.parametrize("channel, column, value, unit", [(5, "accel_y", 9.8e6, "m/s²"), (1, "gyro_x", 1e6, "rad/s")])
def test_one_corrupt_sample_beyond_any_sensor_range_is_refused(tmp_path, walk, capsys, channel, column, value, unit):
    """Before: one 1e6 g sample ran with exit 0 and threw the walk ~7 km away."""
    p = _csv(tmp_path / "ok.csv", walk)
    lines = p.read_text().splitlines()
    fields = lines[1001].split(",")
    fields[channel] = f"{value:g}"
    lines[1001] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    for cmd in (["info", str(p)], ["run", str(p), "--estimator", "ekf", "--out", str(tmp_path / "x.csv")]):
        line = _err(capsys, cmd)
        assert f"{p}, column '{column}', sample 1000: stream 'imu0'" in line
        assert "beyond any such sensor's range" in line and unit in line
    assert not (tmp_path / "x.csv").exists()


def test_gait_window_after_the_recording_is_refused_before_the_work(tmp_path, walk, capsys):
    src = native.write_recording(walk, tmp_path / "src.h5")
    line = _err(capsys, ["compare", str(src), "--estimators", "pns", "--gait-window", "1000:2000",
                         "--out", str(tmp_path / "c")])
    assert line.startswith("footnav: error: --gait-window 1000:2000: src lasts only ")
    assert not (tmp_path / "c").exists()


def test_compare_report_folder_and_staging(tmp_path, walk, capsys, monkeypatch):
    """report.html being a folder is refused before the work, the folder untouched;
    the staging folder is made inside the destination, not in its parent."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("old")
    (out / "report.html").mkdir()
    line = _err(capsys, ["compare", "--estimators", "pns", "--out", str(out), "--force"])
    assert line == f"footnav: error: {out / 'report.html'}: is a folder; give a file name (--force does not replace folders)"
    assert (out / "metrics.json").read_text() == "old"
    (out / "report.html").rmdir()
    p = native.write_recording(walk, tmp_path / "w.h5")
    import footnav.outputs as outputs

    parent = tmp_path
    real = os.access
    monkeypatch.setattr(outputs.os, "access", lambda p, m: False if Path(p) == parent else real(p, m))
    made = []
    import tempfile

    real_mkdtemp = tempfile.mkdtemp
    monkeypatch.setattr(tempfile, "mkdtemp", lambda **k: made.append(k["dir"]) or real_mkdtemp(**k))
    assert main(["compare", str(p), "--estimators", "pns", "--out", str(out), "--force"]) == 0
    capsys.readouterr()
    assert made == [out] and sorted(x.name for x in out.iterdir()) == ["metrics.json", "report.html"]


def test_sigterm_during_a_large_write_leaves_no_temp_file(tmp_path):
    code = (
        "import sys, time\n"
        "from footnav.outputs import atomic_output\n"
        "with atomic_output(sys.argv[1]) as fh:\n"
        "    fh.write('x' * (32 << 20)); fh.flush(); print('writing', flush=True)\n"
        "    while True: fh.write('y' * 4096); time.sleep(0.001)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "big.csv")], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    assert any(p.name.startswith(".big.csv.") for p in tmp_path.iterdir())
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


# --- corrupt HDF5 ----------------------------------------------------------------------
def _corrupt_variants(tmp_path, walk):
    import h5py

    good = native.write_recording(walk, tmp_path / "good.h5")
    data = bytearray(good.read_bytes())
    flipped = tmp_path / "flipped.h5"
    for k in range(40, len(data), 97):
        data[k] ^= 0xFF
    flipped.write_bytes(bytes(data))
    header = tmp_path / "header.h5"
    data = bytearray(good.read_bytes())
    data[8:200] = bytes(192)
    header.write_bytes(bytes(data))
    bad_attr = tmp_path / "bad_attr.h5"
    bad_attr.write_bytes(good.read_bytes())
    with h5py.File(bad_attr, "a") as f:
        f["streams/imu0"].attrs["mounting"] = "sideways"
        f["streams/imu0"].attrs["nominal_rate_hz"] = "fast"
    as_dataset = tmp_path / "as_dataset.h5"
    with h5py.File(as_dataset, "w") as f:
        f.attrs["format"] = native.RECORDING_FORMAT
        f["streams"] = np.zeros(3)
    version = tmp_path / "version.h5"
    version.write_bytes(good.read_bytes())
    with h5py.File(version, "a") as f:
        f.attrs["version"] = "one"
    return [flipped, header, bad_attr, as_dataset, version]


def test_corrupt_hdf5_is_one_data_error_naming_the_file(tmp_path, walk, capsys):
    for p in _corrupt_variants(tmp_path, walk):
        with pytest.raises(DataError) as info:
            native.read_recording(p)
        assert info.value.path == str(p), (p.name, info.value)
        line = _err(capsys, ["info", str(p)])
        assert line.startswith(f"footnav: error: {p}: "), line
    assert "not a group" in _err(capsys, ["info", str(tmp_path / "as_dataset.h5")])
    assert "attribute 'nominal_rate_hz' of stream 'imu0' is not a number" in _err(capsys, ["info", str(tmp_path / "bad_attr.h5")])
    with pytest.raises(DataError, match="flipped.h5"):
        native.read_trajectory(tmp_path / "flipped.h5")


@pytest.mark.parametrize("rate", [0.0, -200.0, np.inf])
def test_a_stored_rate_that_is_no_rate_is_refused(tmp_path, walk, capsys, rate):
    """Before: a zero or negative nominal_rate_hz silently read as 'no nominal rate'."""
    import h5py

    src = native.write_recording(walk, tmp_path / "rate.h5")
    with h5py.File(src, "a") as f:
        f["streams/imu0"].attrs["nominal_rate_hz"] = rate
    assert _err(capsys, ["info", str(src)]) == (f"footnav: error: {src}: attribute 'nominal_rate_hz' of stream "
                                                f"'imu0' must be a positive rate in Hz or NaN (none), got {rate!r}")


# --- simulate / convert arguments ---------------------------------------------------------
@pytest.mark.parametrize("args,expect", [
    (["--scenario", "static", "--duration", "-5"], "--duration must be between 1 s and 86400 s (one day), got -5.0"),
    (["--scenario", "static", "--duration", "nan"], "--duration must be between 1 s and 86400 s (one day), got nan"),
    (["--scenario", "static", "--duration", "1e308"], "--duration must be between 1 s and 86400 s"),
    (["--laps", "0"], "--laps must be between 1 and 100"),
    (["--laps", "1000000000"], "--laps must be between 1 and 100"),
    (["--seed", "-1"], "--seed must be a whole number >= 0, got -1"),
    (["--rate", "0"], "--rate must be a sample rate between 5 and 50000 Hz, got 0.0"),
    (["--rate", "nan"], "--rate must be a sample rate between 5 and 50000 Hz, got nan"),
    (["--scenario", "track", "--duration", "60"], "--duration is used by the static scenario only"),
])
def test_simulate_arguments(tmp_path, capsys, args, expect):
    seed = [] if "--seed" in args else ["--seed", "0"]
    line = _err(capsys, ["simulate", *seed, *args, "--out", str(tmp_path / "s.h5")])
    assert expect in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("rate,expect", [
    ("1e9", "--resample must be a rate between 5 and 50000 Hz, got 1000000000.0"),
    ("0.01", "--resample must be a rate between 5 and 50000 Hz, got 0.01"),
])
def test_convert_resample_bounds(tmp_path, walk, capsys, rate, expect):
    src = native.write_recording(walk, tmp_path / "src.h5")
    assert expect in _err(capsys, ["convert", str(src), "--resample", rate, "--out", str(tmp_path / "o.h5")])


def test_resample_api_bounds(walk):
    from footnav.data.validation import resample_recording

    with pytest.raises(DataError, match="resampling rate 2e[+]06 Hz is outside the usable 5-50000 Hz"):
        resample_recording(walk, 2e6)  # refused before 1.4e8 samples are allocated
    short = dataclasses.replace(walk, streams=(walk.primary.slice(0, 5),), truth=None)
    with pytest.raises(DataError, match=r"gives 1 sample\(s\); a usable recording needs at least 10"):
        resample_recording(short, 10.0)


# --- issue item 9: simulated files are valid -----------------------------------------------
@pytest.mark.parametrize("scenario,imus", [("track", 1), ("corridor", 1), ("static", 1), ("corridor", 2)])
def test_simulated_files_pass_info(tmp_path, capsys, scenario, imus):
    out = tmp_path / "s.h5"
    extra = ["--duration", "30"] if scenario == "static" else []
    assert main(["simulate", "--scenario", scenario, "--imus", str(imus), "--seed", "3", *extra, "--out", str(out)]) == 0
    rec = load_recording(out)
    ev = rec.truth.step_events
    assert ev.min() >= 0 and ev.max() < rec.primary.n_samples  # end inclusive: a valid sample index
    assert np.all(rec.truth.zero_velocity["truth"][ev[:, 1]])  # the end is the stance's last sample
    assert main(["info", str(out)]) == 0
    capsys.readouterr()
    if imus == 2:  # the aligned array too
        arr = tmp_path / "arr.h5"
        assert main(["align", str(out), "--out", str(arr)]) == 0
        assert main(["info", str(arr)]) == 0
        capsys.readouterr()


# --- issue item 10: truth glitches ----------------------------------------------------------
def test_held_and_jumping_truth_are_flagged_and_maskable(walk, capsys, tmp_path):
    from footnav.data.validation import mask_truth_glitches
    from footnav.estimators import make_estimator
    from footnav.eval.metrics import evaluate

    tr = walk.truth
    pos = tr.position.copy()
    swing = int(np.flatnonzero(np.linalg.norm(walk.primary.gyro, axis=1) > 2.0)[200])
    pos[swing:swing + 40] = pos[swing]  # VICON holds for 0.4 s while the foot swings
    pos[5000:] += [0.5, 0, 0]  # and jumps by half a metre
    rec = dataclasses.replace(walk, truth=dataclasses.replace(tr, position=pos))
    kinds = [(g.kind, g.start) for g in truth_glitches(rec)]
    assert ("held", swing) in kinds and ("jump", 5000) in kinds
    assert not truth_glitches(walk)  # the simulated truth stands still in stance, exactly: not a hold
    warnings = validate_recording(rec)
    assert any(w.startswith("truth position holds its last value while the IMU moves 1 time(s)") for w in warnings)
    # the end of the hold is a jump too (the truth catches up), as in the VICON data
    assert any("truth position jumps faster than 15 m/s 2 time(s)" in w for w in warnings)
    p = native.write_recording(rec, tmp_path / "glitch.h5")
    assert main(["info", str(p)]) == 0
    assert "truth position holds its last value" in capsys.readouterr().out
    masked = mask_truth_glitches(rec)
    assert np.count_nonzero(~masked.truth.position_valid) == 42
    assert not load_recording(native.write_recording(masked, tmp_path / "m.h5")).truth.position_valid.all()
    traj = make_estimator("pns").estimate(rec)
    a, b = evaluate(traj, rec), evaluate(traj, masked)
    assert b["ate_m"] != a["ate_m"]


def test_vicon_hold_on_pyshoe_trial_is_flagged():
    from tests.conftest import require_dataset

    d = require_dataset("pyshoe-vicon")
    rec = load_recording(d / "2017-11-22-11-22-03.mat")
    held = [g for g in truth_glitches(rec) if g.kind == "held"]
    assert len(held) == 1 and 13.2 < held[0].t0 < 13.4 and 13.6 < held[0].t1 < 13.7
    assert any("holds its last value" in w for w in validate_recording(rec))


# --- issue item 11/12/13: messages ------------------------------------------------------------
@pytest.mark.parametrize("token", ["12x", "1.2.3", "5-3"])
@pytest.mark.parametrize("col", [1, 6])
def test_bad_field_is_blamed_on_its_own_column(tmp_path, walk, capsys, token, col):
    p = _csv(tmp_path / "w.csv", walk, n=300)
    lines = p.read_text().splitlines()
    fields = lines[50].split(",")
    fields[col] = token
    lines[50] = ",".join(fields)
    p.write_text("\n".join(lines) + "\n")
    name = GENERIC_HEADER.split(",")[col]
    assert _err(capsys, ["info", str(p)]) == f"footnav: error: {p}, line 51, column {name!r}: not a number: {token!r}"


def test_bom_and_cr_only_files_read_like_plain_ones(tmp_path, walk):
    p = _csv(tmp_path / "plain.csv", walk, n=3000)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    cr = tmp_path / "cr.csv"
    cr.write_bytes(p.read_bytes().replace(b"\n", b"\r"))
    ref = load_recording(p)
    for q in (bom, cr):
        np.testing.assert_array_equal(load_recording(q).primary.gyro, ref.primary.gyro)


def test_unreadable_and_link_loop_inputs(tmp_path, capsys, monkeypatch):
    loop = tmp_path / "loop.csv"
    os.symlink(loop.name, loop)
    assert _err(capsys, ["info", str(loop)]).endswith(f"{loop}: symbolic link loop (the link points back to itself)")
    dangling = tmp_path / "dangling.csv"
    os.symlink("gone.csv", dangling)
    assert "broken symbolic link (points to gone.csv" in _err(capsys, ["info", str(dangling)])
    locked = tmp_path / "locked.csv"
    locked.write_text("t,gx\n")
    locked.chmod(0)
    if os.geteuid() == 0:  # root reads mode 000 anyway: make open() refuse as it would for a user
        import builtins

        from footnav.data.readers import _files

        real_open = builtins.open
        monkeypatch.setattr(_files, "open", lambda p, *a, **k: _enospc() if False else (
            (_ for _ in ()).throw(PermissionError(errno.EACCES, "Permission denied")) if Path(p) == locked
            else real_open(p, *a, **k)), raising=False)
    assert _err(capsys, ["info", str(locked)]).endswith(f"{locked}: cannot read file (permission denied)")


def test_align_errors_name_the_file(tmp_path, walk, still, capsys):
    a = native.write_recording(walk, tmp_path / "a.h5")
    b = native.write_recording(dataclasses.replace(still, streams=(dataclasses.replace(still.primary, name="b"),)),
                               tmp_path / "b.h5")
    line = _err(capsys, ["align", str(a), str(b), "--out", str(tmp_path / "arr.h5")])
    # the window shrinks to what the recordings hold (here about 8 s)
    assert re.match(rf"footnav: error: {re.escape(str(b))}: stream 'b': no [0-9.]+-s window with enough common motion", line)


def test_no_desaturation_suggestion_in_warnings():
    from footnav.data.validation import motion

    import inspect

    assert "desaturation=true" not in inspect.getsource(motion)


def test_sigterm_during_compare_leaves_no_staging_folder(tmp_path):
    """The CLI turns SIGTERM into an orderly exit (status 143) at any point, so the
    compare's staging folder and temporary files are removed too."""
    code = (
        "import sys, time\n"
        "import footnav.eval.report as report\n"
        "def slow(path, mode):\n"
        "    print('writing', flush=True); time.sleep(60)\n"
        "report._public = slow  # called once both files are staged\n"
        "from footnav.cli import main\n"
        "sys.exit(main(['compare', sys.argv[1], '--estimators', 'pns', '--out', sys.argv[2]]))\n"
    )
    src = tmp_path / "w.h5"
    from footnav.data.simulate import simulate

    native.write_recording(simulate("corridor", 1, seed=0, timing=None, rate_hz=100.0), src)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", code, str(src), str(out)], stdout=subprocess.PIPE, text=True,
                            stderr=subprocess.DEVNULL)
    while proc.stdout.readline().strip() != "writing":
        pass
    staged = [p.name for p in out.iterdir()]
    assert len(staged) == 1 and staged[0].startswith(".footnav-report.")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("value", ["abc", "nan", "0", "-100", "1e9"])
def test_reader_rate_option_is_one_number_parser(tmp_path, walk, capsys, value):
    """rate_hz of every reader goes through one parser (readers._common.rate_option)."""
    s = walk.primary
    p = tmp_path / "norate.csv"
    np.savetxt(p, np.column_stack([s.gyro[:500], s.accel[:500]]), delimiter=",", fmt="%.9g",
               header="gx,gy,gz,ax,ay,az", comments="")
    line = _err(capsys, ["info", str(p), "--format", f"generic-csv?rate_hz={value}"])
    want = "must be a number" if value == "abc" else "must be an IMU sample rate between 5 and 50000 Hz"
    assert line.startswith(f"footnav: error: {p}: rate_hz ") and want in line


def test_a_pipe_is_refused_instead_of_blocking(tmp_path, capsys):
    import os

    fifo = tmp_path / "walk.csv"
    os.mkfifo(fifo)  # before: info hung on it until killed
    line = _err(capsys, ["info", str(fifo)])
    assert line == f"footnav: error: {fifo}: is not a regular file (a pipe or a device); give a file"


def test_a_corrupt_magnetometer_block_is_refused(tmp_path, capsys):
    """Before: mag x × 1e6 on 500 samples passed `info` and moved the PNS's heading."""
    from footnav.data.simulate import simulate

    rec = simulate("corridor", 1, seed=0, timing=None, rate_hz=100.0)
    s = rec.primary
    mag = s.mag.copy()
    mag[600:1100, 0] *= 1e6
    p = tmp_path / "mag.csv"
    np.savetxt(p, np.column_stack([s.t, s.gyro, s.accel, mag]), delimiter=",", fmt="%.9g",
               header="t,gx,gy,gz,ax,ay,az,mx,my,mz", comments="")
    line = _err(capsys, ["info", str(p)])
    assert f"{p}, sample 600: stream 'imu0' mag magnitude" in line and "× the stream's median" in line


def test_one_file_given_twice_is_refused(tmp_path, walk, capsys):
    """Before: compare scored it twice and align built a fake two-unit array from it."""
    src = native.write_recording(walk, tmp_path / "src.h5")
    again = tmp_path / "." / "src.h5"
    for cmd in (["compare", str(src), str(again), "--estimators", "pns", "--out", str(tmp_path / "c")],
                ["align", str(src), str(again), "--out", str(tmp_path / "a.h5")],
                ["run", str(src), str(again), "--imus-are-array", "--estimator", "pns", "--out", str(tmp_path / "r.csv")]):
        assert _err(capsys, cmd) == f"footnav: error: {again}: given twice (also as {src})"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src.h5"]


def test_the_graph_bridges_an_hour_long_gap(tmp_path, walk, capsys):
    """Before: a 1-hour gap ended in 'diverged ... check the detector threshold and the
    sensor units', and later in a refusal; the graph now joins the gap's two ends, as the EKF does."""
    import dataclasses

    s = walk.primary
    t = np.where(np.arange(s.n_samples) >= 3000, s.t + 3600.0, s.t)
    gap = dataclasses.replace(walk, streams=(dataclasses.replace(s, t=t),), truth=None)
    src = native.write_recording(gap, tmp_path / "gap.h5")
    assert main(["run", str(src), "--estimator", "graph", "--out", str(tmp_path / "g.csv")]) == 0
    out, err = capsys.readouterr()
    assert f"footnav: warning: {src}: 1 timestamp gap(s)" in err
    assert "graph: 1 timestamp gap(s) longer than 0.05 s (longest 3600" in out and "joins each gap's two ends" in out
    xy = np.loadtxt(tmp_path / "g.csv", delimiter=",", skiprows=1, usecols=(1, 2))
    assert np.isfinite(xy).all() and np.abs(xy).max() < 2 * np.abs(walk.truth.position).max() + 5.0
