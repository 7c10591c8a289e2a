"""``footnav align A B ... --out ARRAY.h5 [--json]``: time-align co-located IMUs.

Every stream of every input (the first stream of the first input is the reference)
gets a clock model from cross-correlating angular-rate magnitudes over sliding
windows (:mod:`footnav.arrays.align`) and is resampled onto the reference's
timestamps. The aligned array is written as one native HDF5 recording; ``--json``
prints ``{"offsets_s": [...], "drift_ppm": [...], "residual_samples": [...], ...}``
(one entry per stream, offsets in s relative to the reference, residual = max
window misalignment after the fit, in reference samples).
"""

from __future__ import annotations

import json
import math
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("align", help="time-align recordings of co-located IMUs into one array file")
    p.add_argument("paths", nargs="+", metavar="PATH", help="recordings of the same motion (one or more streams each)")
    p.add_argument("--format", default=None, help="input format (default: auto-detect)")
    p.add_argument("--out", required=True, help="aligned array output (.h5)")
    p.add_argument("--segment", type=float, default=None, metavar="S",
                   help="piecewise-linear clock with knots every S seconds (default: offset + drift)")
    p.add_argument("--max-offset", type=float, default=10.0, help="largest clock offset searched, s")
    p.add_argument("--calibrate", action="store_true", help="also estimate each unit's mounting from the gyros")
    p.add_argument("--json", action="store_true", help="print the alignment report as one JSON object")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from footnav.arrays.align import TimeAligner, align_recordings
    from footnav.data.native import write_recording
    from footnav.data.readers import load_recording
    from footnav.outputs import check_writable

    out = Path(args.out)
    if out.suffix.lower() not in (".h5", ".hdf5"):
        from footnav.errors import ConfigError

        raise ConfigError(f"--out {out}: align writes footnav's native HDF5 format, use a .h5 file name")
    check_writable(out, args.force)
    from footnav.commands.common import check_distinct_inputs

    check_distinct_inputs(args.paths)
    recs = [load_recording(Path(p), format=args.format) for p in args.paths]
    aligner = TimeAligner(segment_s=args.segment, max_offset_s=args.max_offset)
    rec = align_recordings(recs, aligner)
    if args.calibrate:
        from footnav.arrays.calibration import RelativeCalibration

        rec = RelativeCalibration().fit_transform(rec)
    write_recording(rec, out, force=args.force)
    rep = aligner.report_
    summary = {
        "reference": rep[0]["name"],
        "streams": [r["name"] for r in rep],
        "offsets_s": [r["offset_s"] for r in rep],
        "drift_ppm": [r["drift_ppm"] for r in rep],
        "residual_samples": [r["residual_samples_max"] for r in rep],
        "residual_samples_rms": [r["residual_samples_rms"] for r in rep],
        "windows_used": [r["windows"] for r in rep],
        "samples": rec.primary.n_samples,
        "out": str(out),
    }
    if args.json:
        print(json.dumps({k: _clean(v) for k, v in summary.items()}))
    else:
        for r in rep:
            print(f"{r['name']}: offset {r['offset_s']:+.4f} s, drift {r['drift_ppm']:+.1f} ppm, "
                  f"residual max {r['residual_samples_max']:.3f} samples ({r['windows'][0]}/{r['windows'][1]} windows)")
        print(f"aligned {len(rep)} streams, {rec.primary.n_samples} samples -> {out}")
    return 0


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_clean(x) for x in v]
    return v
