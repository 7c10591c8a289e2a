"""Argument helpers shared by several sub-commands."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from footnav.data.model import Recording, SourceInfo
from footnav.data.readers import load_recording
from footnav.errors import ConfigError, DataError


def add_input_args(p, many: bool = False) -> None:
    p.add_argument("paths" if many else "path", nargs="+" if many else None, metavar="PATH",
                   help="recording file(s)" if many else "recording file")
    p.add_argument("--format", default=None, help="input format (default: auto-detect)")


def parse_setting(text: str) -> tuple[str, Any]:
    """``key=value`` → (key, value). Values are JSON (numbers, true/false, lists,
    quoted strings); anything else is kept as a plain string. Never evaluated."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set expects key=value, got {text!r}")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key.replace(".", "__"), value


def parse_settings(items: list[str] | None) -> dict[str, Any]:
    return dict(parse_setting(s) for s in items or [])


def load_inputs(paths: list[str], fmt: str | None, as_array: bool = False) -> Recording:
    """Load one recording, or several merged into one multi-stream recording
    (``as_array``: co-located IMUs of the same motion; streams renamed ``imuK`` when
    names collide). Without ``as_array`` only one path is accepted."""
    recs = [load_recording(Path(p), format=fmt) for p in paths]
    if len(recs) == 1:
        return recs[0]
    if not as_array:
        raise ConfigError("several recordings given: pass --imus-are-array to treat them as one IMU array")
    streams = []
    for k, rec in enumerate(recs):
        for s in rec.streams:
            name = s.name if all(s.name != o.name for o in streams) else f"imu{k}"
            streams.append(dataclasses.replace(s, name=name))
    first = recs[0]
    source = SourceInfo(
        path=";".join(r.source.path for r in recs),
        format="+".join(sorted({r.source.format for r in recs})),
        licence=first.source.licence,
        attribution=first.source.attribution,
    )
    return Recording(streams=tuple(streams), truth=first.truth, source=source, metadata=first.metadata)


def require_single_stream(rec: Recording, what: str) -> None:
    if len(rec.streams) > 1:
        raise DataError(
            f"recording has {len(rec.streams)} IMU streams; {what} uses one: pass --fusion average|weighted",
            path=rec.source.path or None,
        )
