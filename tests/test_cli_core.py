import pytest

from footnav.base import Algorithm
from footnav.cli import main
from footnav.commands.common import parse_setting
from footnav.errors import ConfigError


def test_unknown_estimator_is_one_line_exit_2(capsys, tmp_path, static_recording):
    from footnav.data import native

    p = native.write_recording(static_recording, tmp_path / "r.h5")
    rc = main(["run", str(p), "--estimator", "nope", "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("footnav: error:") and err.count("\n") == 1 and "nope" in err


def test_missing_file_is_reported(capsys, tmp_path):
    rc = main(["run", str(tmp_path / "absent.csv"), "--estimator", "ekf", "--out", str(tmp_path / "o.csv")])
    assert rc == 2
    assert "absent.csv: no such file" in capsys.readouterr().err


def test_usage_error_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("footnav: error:") and err.count("\n") == 1


def test_parse_setting_never_evaluates():
    assert parse_setting("k_d=0.01") == ("k_d", 0.01)
    assert parse_setting("detector.threshold=3e5") == ("detector__threshold", 3e5)
    assert parse_setting("name=__import__('os')") == ("name", "__import__('os')")
    with pytest.raises(ConfigError):
        parse_setting("novalue")


def test_set_params_nested_and_unknown():
    from dataclasses import dataclass, field

    @dataclass
    class Inner(Algorithm):
        threshold: float = 1.0

    @dataclass
    class Outer(Algorithm):
        gain: float = 0.5
        detector: Inner = field(default_factory=Inner)

    o = Outer().set_params(gain=2.0, detector__threshold=3.0)
    assert o.gain == 2.0 and o.detector.threshold == 3.0
    assert o.get_params()["detector"] == {"name": "Inner", "threshold": 3.0}
    with pytest.raises(ConfigError, match="no setting 'gainz'"):
        o.set_params(gainz=1)


def test_outputs_get_the_usual_file_mode(tmp_path):
    import os

    from footnav.outputs import atomic_output

    target = tmp_path / "o.txt"
    with atomic_output(target) as fh:
        fh.write("x")
    mask = os.umask(0)
    os.umask(mask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_a_closed_pipe_on_stdout_ends_quietly(tmp_path, static_recording):
    import os
    import subprocess
    import sys

    from footnav.data import native

    p = native.write_recording(static_recording, tmp_path / "r.h5")
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line (`footnav info r.h5 | head -0`)
    try:
        done = subprocess.run([sys.executable, "-m", "footnav", "info", str(p)], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert done.returncode == 141 and done.stderr == ""


def test_an_unexpected_failure_is_one_line_and_debug_shows_it(capsys, monkeypatch, tmp_path, static_recording):
    from footnav.commands import info
    from footnav.data import native

    p = native.write_recording(static_recording, tmp_path / "r.h5")

    def broken(args):
        raise ValueError("first line\nsecond line")

    monkeypatch.setattr(info, "_run", broken)
    assert main(["info", str(p)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("footnav: error: unexpected ValueError: first line") and err.count("\n") == 1
    with pytest.raises(ValueError):
        main(["--debug", "info", str(p)])
