"""``footnav info PATH [--format F] [--json]``: what a recording holds.

Prints duration, sample count, rate statistics (median, min, max) and gaps,
channels with their units, the sensors (streams), the ground truth present, the
static periods found and the validation warnings. ``--json`` prints one JSON
object instead (keys: ``path, format, duration_s, n_samples, rate_hz {median, min,
max}, gaps, sensors, channels, has_truth, truth_kinds, truth, static_periods,
warnings, licence, metadata``).
"""

from __future__ import annotations

import json
import math

import numpy as np

from footnav.commands.common import add_input_args
from footnav.data.model import Recording
from footnav.data.readers import load_recording
from footnav.data.validation import find_static_periods, timing_report, validate_recording

MAX_LISTED = 20


def register(sub) -> None:
    p = sub.add_parser("info", help="describe a recording: duration, rates, channels, truth, warnings")
    add_input_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def _num(x):
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else round(float(x), 6)
    return x


def describe(rec: Recording) -> dict:
    """The facts ``footnav info`` reports, as a JSON-serialisable dict."""
    s = rec.primary
    timing = timing_report(s.t, s.nominal_rate_hz)
    static = find_static_periods(s)
    channels = {"t": "s", "gyro": "rad/s", "accel": "m/s^2 (specific force)"}
    if s.mag is not None:
        channels["mag"] = s.mag_unit
    sensors = []
    for st in rec.streams:
        rep = timing_report(st.t, st.nominal_rate_hz)
        sensors.append({
            "name": st.name,
            "placement": st.placement,
            "n_samples": st.n_samples,
            "duration_s": _num(st.duration_s),
            "rate_hz": {k: _num(v) for k, v in rep["rate_hz"].items()},
            "nominal_rate_hz": st.nominal_rate_hz,
            "channels": ["gyro", "accel"] + (["mag"] if st.mag is not None else []),
            "mag_unit": st.mag_unit if st.mag is not None else None,
        })
    tr = rec.truth
    truth = {}
    if tr is not None:
        if tr.position is not None:
            truth["position_samples"] = int(len(tr.position))
        if tr.footprints is not None:
            truth["footprints"] = int(len(tr.footprints))
        if tr.step_events is not None:
            truth["step_events"] = int(len(tr.step_events))
        if tr.zero_velocity:
            truth["zero_velocity_labels"] = sorted(tr.zero_velocity)
        if tr.path_length_m is not None:
            truth["path_length_m"] = _num(tr.path_length_m)
        truth["closed_loop"] = bool(tr.closed_loop)
        if tr.frame:
            truth["frame"] = tr.frame
    warnings = validate_recording(rec)
    small_meta = {k: v for k, v in rec.metadata.items()
                  if k != "warnings" and (not isinstance(v, (list, dict)) or len(json.dumps(v, default=str)) < 200)}
    return {
        "path": rec.source.path,
        "format": rec.source.format,
        "duration_s": _num(s.duration_s),
        "n_samples": s.n_samples,
        "rate_hz": {k: _num(v) for k, v in timing["rate_hz"].items()},
        "gaps": {"count": len(timing["gaps"]),
                 "longest_s": _num(max((g["dt"] for g in timing["gaps"]), default=0.0)),
                 "first": [{k: _num(v) for k, v in g.items()} for g in timing["gaps"][:MAX_LISTED]]},
        "sensors": sensors,
        "channels": channels,
        "has_truth": bool(tr is not None and tr.kinds),
        "truth_kinds": tr.kinds if tr is not None else [],
        "truth": truth,
        "static_periods": {
            "count": int(len(static)),
            "total_s": _num(float(sum(s.t[b - 1] - s.t[a] for a, b in static))),
            "first": [[_num(s.t[a]), _num(s.t[b - 1])] for a, b in static[:MAX_LISTED]],
        },
        "warnings": warnings,
        "licence": rec.source.licence,
        "metadata": small_meta,
    }


def _text(d: dict) -> str:
    r = d["rate_hz"]
    lines = [
        f"file:      {d['path']}",
        f"format:    {d['format']}" + (f"   licence: {d['licence']}" if d["licence"] else ""),
        f"duration:  {d['duration_s']:.3f} s, {d['n_samples']} samples",
        f"rate:      median {r['median']:.2f} Hz (min {r['min']:.2f}, max {r['max']:.2f}); "
        f"{d['gaps']['count']} gap(s), longest {d['gaps']['longest_s']:.4f} s",
        "channels:  " + ", ".join(f"{k} [{v}]" for k, v in d["channels"].items()),
        "sensors:",
    ]
    for s in d["sensors"]:
        lines.append(f"  {s['name']:<8} {s['placement']:<11} {s['n_samples']} samples, "
                     f"{s['rate_hz']['median']:.2f} Hz, {'+'.join(s['channels'])}")
    lines.append("truth:     " + (", ".join(d["truth_kinds"]) if d["has_truth"] else "none"))
    for k, v in d["truth"].items():
        lines.append(f"  {k}: {v}")
    sp = d["static_periods"]
    first = ", ".join(f"{max(a, 0.0) + 0.0:.2f}-{b:.2f} s" for a, b in sp["first"][:5])  # no "-0.00"
    lines.append(f"static:    {sp['count']} period(s), {sp['total_s']:.2f} s in all" + (f" (first: {first})" if first else ""))
    lines.append("warnings:" + ("  none" if not d["warnings"] else ""))
    lines += [f"  - {w}" for w in d["warnings"]]
    return "\n".join(lines)


def _run(args) -> int:
    rec = load_recording(args.path, format=args.format)
    d = describe(rec)
    if args.json:
        print(json.dumps(d, default=str))
    else:
        print(_text(d))
    return 0
