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
