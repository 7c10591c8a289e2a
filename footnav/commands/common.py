"""Argument helpers shared by several sub-commands."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from footnav.data.model import Recording, SourceInfo
from footnav.data.readers import load_recording
from footnav.errors import ConfigError


def add_input_args(p, many: bool = False) -> None:
    p.add_argument("paths" if many else "path", nargs="+" if many else None, metavar="PATH",
                   help="recording file(s)" if many else "recording file")
    p.add_argument("--format", default=None, help="input format (default: auto-detect)")


def parse_setting(text: str) -> tuple[str, Any]:
    """``key=value`` → (key, value) by the one settings syntax and value parser
    (:func:`footnav.pipeline.split_setting`, :func:`footnav.pipeline.parse_value`);
    never evaluated."""
    from footnav.pipeline import parse_value, split_setting

    target, key, raw = split_setting(text)
    if target is not None:
        raise ConfigError(f"--set expects key=value, got {text!r}")
    return key, parse_value(key, raw)


def check_distinct_inputs(paths) -> None:
    """:class:`ConfigError` when one file is given twice (it would count twice in a
    comparison, or make a fake array of identical units)."""
    seen: dict[Path, str] = {}
    for p in paths:
        key = Path(p).resolve()
        if key in seen:
            raise ConfigError(f"{p}: given twice (also as {seen[key]})")
        seen[key] = str(p)


def load_inputs(paths: list[str], fmt: str | None, as_array: bool = False) -> Recording:
    """Load one recording, or several merged into one multi-stream recording
    (``as_array``: co-located IMUs of the same motion; streams renamed ``imuK`` when
    names collide). Without ``as_array`` only one path is accepted."""
    check_distinct_inputs(paths)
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
    from footnav.pipeline import require_single_stream as check

    check(rec, what)


def add_constraint_args(p) -> None:
    """What the user knows after the walk (:mod:`footnav.data.constraints`)."""
    p.add_argument("--anchors", default=None, metavar="FILE.csv",
                   help="known positions: header t,x,y[,z][,sigma_m]; map frame x,y horizontal, z down (negate y of a "
                        "z-up map); t in the recording's seconds; sigma_m default 0.05 m")
    p.add_argument("--revisits", default=None, metavar="FILE.csv",
                   help="the foot was at the same place at t1 and t2: header t1,t2[,sigma_m]")
    p.add_argument("--closed-loop", action="store_true", help="the first and last stances are at the same place")
    p.add_argument("--laps", default=None, metavar="FILE.csv|T1,T2,...",
                   help="lap boundary times (a CSV with a t column, or a list): each revisits the first; "
                        "the laps are the smoothing windows")


def constraints_from_args(args):
    """The :class:`~footnav.data.constraints.Constraints` of :func:`add_constraint_args`'s
    options, or None when none was given."""
    from footnav.data.constraints import Constraints, parse_laps, read_anchors, read_revisits

    anchors = read_anchors(args.anchors) if getattr(args, "anchors", None) else ()
    revisits = read_revisits(args.revisits) if getattr(args, "revisits", None) else ()
    laps = parse_laps(args.laps) if getattr(args, "laps", None) is not None else None
    cons = Constraints(anchors=anchors, revisits=revisits, closed_loop=bool(getattr(args, "closed_loop", False)), laps=laps)
    return None if cons.empty else cons
