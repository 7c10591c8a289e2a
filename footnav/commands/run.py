"""``footnav run PATH [PATH ...] --estimator NAME --out traj.csv``.

Runs one estimator on one recording (or on several files of one IMU array with
``--imus-are-array``) and writes the trajectory: CSV (one row per input sample,
header ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance``, NED metres, origin at the first
sample) or, for a ``.h5`` output, footnav's native HDF5 trajectory. Outputs are
written atomically and never overwrite a file without ``--force``.
"""

from __future__ import annotations

import time
from pathlib import Path

from footnav.commands.common import add_input_args, load_inputs, parse_settings, require_single_stream
from footnav.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("run", help="run one estimator on a recording")
    add_input_args(p, many=True)
    p.add_argument("--estimator", required=True, help="pns, ekf, ekf-rts or graph")
    p.add_argument("--preset", default=None, help="named settings preset of the estimator")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting (repeatable; nested: detector.threshold=...)")
    p.add_argument("--detector", default=None, help="zero-velocity detector name (shoe, ared, amvd, mbgtd, angular-rate, labels)")
    p.add_argument("--threshold", type=float, default=None, help="detector threshold in the detector's unit")
    p.add_argument("--fusion", default=None, help="fuse an IMU array into one virtual IMU first (average, weighted, ...)")
    p.add_argument("--imus-are-array", action="store_true", help="several PATHs are co-located IMUs of one array")
    p.add_argument("--out", required=True, help="trajectory output (.csv or .h5)")
    p.add_argument("--plot", default=None, metavar="DIR", help="also write the estimator's figures into DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=run)


def build_estimator(args):
    from footnav.detectors import make_detector
    from footnav.estimators import make_estimator

    est = make_estimator(args.estimator, preset=args.preset)
    if args.detector is not None or args.threshold is not None:
        params = est.get_params(deep=False)
        if "detector" not in params:
            raise ConfigError(f"estimator {args.estimator!r} takes no --detector/--threshold")
        det = make_detector(args.detector) if args.detector else params["detector"]
        if args.threshold is not None:
            det.set_params(threshold=args.threshold)
        est.set_params(detector=det)
    settings = parse_settings(args.set)
    if settings:
        est.set_params(**settings)
    return est


def prepare_recording(est, rec, fusion: str | None):
    """Fuse an array when asked; refuse a multi-stream recording for single-IMU
    estimators without a fusion strategy."""
    if fusion:
        from footnav.arrays.fusion import make_fusion

        if est.supports_arrays and "fusion" in est.get_params(deep=False):
            est.set_params(fusion=fusion)
            return rec
        return make_fusion(fusion).fuse(rec)
    if not est.supports_arrays:
        require_single_stream(rec, f"estimator {est.name!r}")
    return rec


def _warn_gaps(rec) -> None:
    """One line on stderr for timestamp gaps too long to integrate across (the
    estimators bridge them and say how in their notes)."""
    import sys

    from footnav.data.validation import recording_gaps
    from footnav.data.validation.timing import LONG_GAP_S

    gaps = recording_gaps(rec, min_dt=LONG_GAP_S)
    if gaps:
        worst = max(gaps, key=lambda g: g.dt)
        print(f"footnav: warning: {rec.source.path or rec.name}: {len(gaps)} timestamp gap(s) longer than "
              f"{LONG_GAP_S:g} s, longest {worst.dt:.3g} s before sample {worst.sample} (t={worst.t:.3f} s); "
              "the motion in a gap is unknown (the estimator's notes say how it bridged them)", file=sys.stderr)


def run(args) -> int:
    from footnav.data import native
    from footnav.outputs import check_distinct, check_folder, check_writable, write_trajectory_csv

    out = Path(args.out)
    plot_dir = Path(args.plot) if args.plot else None
    check_distinct(out, plot_dir)
    check_writable(out, args.force)
    if plot_dir is not None:  # checked before the work, created only after it
        check_folder(plot_dir)
    rec = load_inputs(args.paths, args.format, as_array=args.imus_are_array)
    _warn_gaps(rec)
    est = build_estimator(args)
    rec = prepare_recording(est, rec, args.fusion)
    t0 = time.perf_counter()
    traj = est.estimate(rec)
    elapsed = time.perf_counter() - t0
    if out.suffix.lower() in (".h5", ".hdf5"):
        native.write_trajectory(traj, out, force=args.force)
    else:
        write_trajectory_csv(traj, out, force=args.force)
    written = [str(out)]
    if plot_dir is not None:
        plot_dir.mkdir(exist_ok=True)
        written += [str(p) for p in est.plots(rec, traj, plot_dir, force=args.force)]
    print(f"{est.name}: {traj.n_samples} samples in {elapsed:.3f} s -> {', '.join(written)}")
    for note in est.notes():
        print(f"{est.name}: {note}")
    return 0
