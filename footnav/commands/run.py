"""``footnav run PATH [PATH ...] --estimator NAME --out traj.csv``.

Runs one estimator on one recording (or on several files of one IMU array with
``--imus-are-array``) and writes the trajectory: CSV (one row per input sample,
header ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance``, NED metres, origin at the first
sample) or, for a ``.h5`` output, footnav's native HDF5 trajectory. Outputs are
written atomically and never overwrite a file without ``--force``.

Constraints (``--anchors``, ``--revisits``, ``--closed-loop``, ``--laps``,
:mod:`footnav.data.constraints`) go to estimators that take them (the graph, the
EKF and EKF-RTS: revisits there by stochastic cloning); with
anchors the output is in their map frame instead of from the origin. How far each
constraint time moved to its stance, and any constraint rejected as an outlier, are
printed as notes.
"""

from __future__ import annotations

import sys
from pathlib import Path

from footnav.errors import ConfigError

from footnav.commands.common import add_constraint_args, add_input_args, constraints_from_args, load_inputs


def register(sub) -> None:
    from footnav.pipeline import add_spec_args

    p = sub.add_parser("run", help="run one estimator on a recording")
    add_input_args(p, many=True)
    p.add_argument("--estimator", required=True, help="pns, ekf, ekf-rts or graph")
    add_spec_args(p)
    add_constraint_args(p)
    p.add_argument("--imus-are-array", action="store_true", help="several PATHs are co-located IMUs of one array")
    p.add_argument("--out", required=True, help="trajectory output (.csv or .h5)")
    p.add_argument("--plot", default=None, metavar="DIR", help="also write the estimator's figures into DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=run)


def _warn_gaps(rec) -> None:
    """One line on stderr for timestamp gaps too long to integrate across (the
    estimators bridge them and say how in their notes)."""
    from footnav.data.validation import recording_gaps
    from footnav.data.validation.timing import LONG_GAP_S

    gaps = recording_gaps(rec, min_dt=LONG_GAP_S)
    if gaps:
        worst = max(gaps, key=lambda g: g.dt)
        print(f"footnav: warning: {rec.source.path or rec.name}: {len(gaps)} timestamp gap(s) longer than "
              f"{LONG_GAP_S:g} s, longest {worst.dt:.3g} s before sample {worst.sample} (t={worst.t:.3f} s); "
              "the motion in a gap is unknown: trust the trajectory across one only where the estimator notes "
              "that it bridged it", file=sys.stderr)


def run(args) -> int:
    from footnav.data import native
    from footnav.outputs import check_distinct, check_folder, check_writable, write_trajectory_csv
    from footnav.pipeline import run_one, specs_from_args

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".h5", ".hdf5"):
        raise ConfigError(f"--out {out}: give a .csv (text) or .h5 (footnav's HDF5) file name")
    plot_dir = Path(args.plot) if args.plot else None
    check_distinct(out, plot_dir)
    check_writable(out, args.force)
    if plot_dir is not None:  # checked before the work, created only after it
        check_folder(plot_dir)
    (spec,) = specs_from_args(args, [args.estimator])
    est0 = spec.build()  # bad settings (and constraint files) fail before the recording is read
    spec.constraints = constraints_from_args(args)
    if spec.constraints is not None and not est0.supports_constraints:
        raise ConfigError(f"estimator {args.estimator!r} takes no --anchors/--revisits/--closed-loop/--laps; use graph, ekf or ekf-rts")
    rec = load_inputs(args.paths, args.format, as_array=args.imus_are_array)
    if plot_dir is not None:  # the figures' own names, now that the recording's is known
        check_folder(plot_dir, est0.plot_names(rec.name), args.force)
    _warn_gaps(rec)
    result = run_one(spec, rec, default_fusion=None)
    traj, est = result.trajectory, result.estimator
    if out.suffix.lower() in (".h5", ".hdf5"):
        native.write_trajectory(traj, out, force=args.force)
    else:
        write_trajectory_csv(traj, out, force=args.force)
    written = [str(out)]
    if plot_dir is not None and est.plot_names(rec.name):
        plot_dir.mkdir(exist_ok=True)
        written += [str(p) for p in est.plots(result.input, traj, plot_dir, force=args.force)]
    elif plot_dir is not None:
        print(f"{est.name}: --plot: this estimator draws no figures of its own (`footnav compare` draws every "
              f"estimator's); nothing written to {plot_dir}", file=sys.stderr)
    print(f"{est.name}: {traj.n_samples} samples in {result.runtime_s:.3f} s -> {', '.join(written)}")
    for note in result.notes + result.estimator_notes:
        print(f"{est.name}: {note}")
    return 0
