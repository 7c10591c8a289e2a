"""``footnav convert PATH --out FILE.h5 [--format F] [--resample HZ] [--force]``.

Reads any supported recording (format auto-detected) and writes it in footnav's
native HDF5 format (:mod:`footnav.data.native`), atomically; an existing output
is only replaced with ``--force``. ``--resample HZ`` puts every stream on a
uniform grid first (linear interpolation; truth sample indices moved to the
nearest new sample).
"""

from __future__ import annotations

import math
from pathlib import Path

from footnav.commands.common import add_input_args
from footnav.data.native import write_recording
from footnav.data.readers import load_recording
from footnav.data.validation import resample_recording
from footnav.data.validation.timing import MAX_RATE_HZ, MIN_RATE_HZ
from footnav.errors import ConfigError
from footnav.outputs import check_writable


def register(sub) -> None:
    p = sub.add_parser("convert", help="convert a recording to footnav's native HDF5 format")
    add_input_args(p)
    p.add_argument("--out", required=True, metavar="FILE.h5", help="output HDF5 file")
    p.add_argument("--resample", type=float, default=None, metavar="HZ", help="resample to a uniform rate first")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=_run)


def _run(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in (".h5", ".hdf5"):
        raise ConfigError(f"--out {out}: the native format is HDF5, use a .h5 file name")
    check_writable(out, args.force)  # fail before reading a big input
    if args.resample is not None and not (math.isfinite(args.resample) and MIN_RATE_HZ <= args.resample <= MAX_RATE_HZ):
        raise ConfigError(f"--resample must be a rate between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, got {args.resample}")
    rec = load_recording(args.path, format=args.format)
    if args.resample is not None:
        rec = resample_recording(rec, args.resample)  # refuses too few or too many samples before allocating
    write_recording(rec, out, force=args.force)
    s = rec.primary
    print(f"wrote {out}: {len(rec.streams)} stream(s), {s.n_samples} samples, {s.duration_s:.2f} s"
          + (f", truth: {', '.join(rec.truth.kinds)}" if rec.truth is not None and rec.truth.kinds else ""))
    return 0
