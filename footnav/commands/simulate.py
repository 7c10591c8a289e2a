"""``footnav simulate --scenario track --imus N [--bracket 2x2] [--degraded K] --seed S --out FILE.h5``.

Writes a simulated recording (footnav native HDF5) with truth: one stream per unit,
each on its own logger clock unless ``--synchronous``. See
:mod:`footnav.data.simulate` for the models.
"""

from __future__ import annotations

import math
from pathlib import Path

#: most laps one command simulates: 100 laps of the track is over 8 h, a long shift
MAX_LAPS = 100
#: longest static recording, s: Allan deviations rarely need more than a day
MAX_DURATION_S = 86400.0


def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a foot-mounted IMU (array) recording with truth")
    p.add_argument("--scenario", default="track", help="track (404.6 m lap), corridor, stairs or static")
    p.add_argument("--imus", type=int, default=1, help="number of co-located units (1-4)")
    p.add_argument("--bracket", default=None, help="bracket layout: 2x1 or 2x2 (default: smallest that fits)")
    p.add_argument("--degraded", type=int, default=0, help="how many units (the last ones) are of degraded quality")
    p.add_argument("--seed", type=int, required=True, help="random seed (same seed, same recording)")
    p.add_argument("--sensor", default="yei-3space", help="noise model name (footnav.sensors)")
    p.add_argument("--rate", type=float, default=None, help="uniform sample rate in Hz instead of the YEI's 61.5/63.3 Hz with drops")
    p.add_argument("--synchronous", action="store_true", help="one logger for all units (shared clock and sample instants)")
    p.add_argument("--ideal", action="store_true", help="error-free sensors")
    p.add_argument("--duration", type=float, default=None, help="length of a static recording, s (static scenario only)")
    p.add_argument("--laps", type=int, default=1, help="walk a closed scenario N times; the truth keeps the true lap times")
    p.add_argument("--out", required=True, help="output .h5")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from footnav.data.native import write_recording
    from footnav.data.simulate import SampleTiming, simulate
    from footnav.data.validation.timing import MAX_RATE_HZ, MIN_RATE_HZ
    from footnav.errors import ConfigError
    from footnav.outputs import check_writable

    out = Path(args.out)
    if out.suffix.lower() not in (".h5", ".hdf5"):
        raise ConfigError(f"--out {out}: simulate writes footnav's native HDF5 format, use a .h5 file name")
    check_writable(out, args.force)
    if args.rate is not None and not (math.isfinite(args.rate) and MIN_RATE_HZ <= args.rate <= MAX_RATE_HZ):
        raise ConfigError(f"--rate must be a sample rate between {MIN_RATE_HZ:g} and {MAX_RATE_HZ:g} Hz, got {args.rate}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be a whole number >= 0, got {args.seed}")
    if not 1 <= args.laps <= MAX_LAPS:
        raise ConfigError(f"--laps must be between 1 and {MAX_LAPS} (a lap of the track takes about 5 min), got {args.laps}")
    if args.duration is not None:
        if args.scenario != "static":
            raise ConfigError(f"--duration is used by the static scenario only; the {args.scenario} scenario lasts "
                              "as long as its path takes to walk")
        if not (math.isfinite(args.duration) and 1.0 <= args.duration <= MAX_DURATION_S):
            raise ConfigError(f"--duration must be between 1 s and {MAX_DURATION_S:g} s (one day), got {args.duration}")
    kwargs = {}
    if args.rate is not None:
        kwargs.update(timing=None, rate_hz=args.rate)
    else:
        kwargs.update(timing=SampleTiming())
    rec = simulate(args.scenario, args.imus, bracket=args.bracket, degraded=args.degraded, seed=args.seed,
                   sensor=args.sensor, synchronous=args.synchronous, ideal=args.ideal, duration_s=args.duration,
                   laps=args.laps, **kwargs)
    write_recording(rec, out, force=args.force)
    s = rec.primary
    print(f"simulated {args.scenario}: {len(rec.streams)} unit(s), {s.n_samples} samples, "
          f"{s.duration_s:.1f} s, path {rec.truth.path_length_m:.1f} m -> {out}")
    return 0
