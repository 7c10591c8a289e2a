"""``footnav run PATH [PATH ...] --estimator NAME --out traj.csv``.

Runs one estimator on one recording (or on several files of one IMU array with
``--imus-are-array``) and writes the trajectory: CSV (one row per input sample,
header ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,stance``, NED metres, origin at the first
sample) or, for a ``.h5`` output, footnav's native HDF5 trajectory. Outputs are
written atomically and never overwrite a file without ``--force``.
"""

from __future__ import annotations

from pathlib import Path

from footnav.commands.common import add_input_args, load_inputs


def register(sub) -> None:
    from footnav.pipeline import add_spec_args

    p = sub.add_parser("run", help="run one estimator on a recording")
    add_input_args(p, many=True)
    p.add_argument("--estimator", required=True, help="pns, ekf, ekf-rts or graph")
    add_spec_args(p)
    p.add_argument("--imus-are-array", action="store_true", help="several PATHs are co-located IMUs of one array")
    p.add_argument("--out", required=True, help="trajectory output (.csv or .h5)")
    p.add_argument("--plot", default=None, metavar="DIR", help="also write the estimator's figures into DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=run)


def run(args) -> int:
    from footnav.data import native
    from footnav.outputs import check_writable, write_trajectory_csv
    from footnav.pipeline import run_one, specs_from_args

    out = Path(args.out)
    check_writable(out, args.force)
    (spec,) = specs_from_args(args, [args.estimator])
    spec.build()  # bad settings fail before the recording is read
    plot_dir = Path(args.plot) if args.plot else None
    if plot_dir is not None:
        plot_dir.mkdir(parents=True, exist_ok=True)
    rec = load_inputs(args.paths, args.format, as_array=args.imus_are_array)
    result = run_one(spec, rec, default_fusion=None)
    traj, est = result.trajectory, result.estimator
    if out.suffix.lower() in (".h5", ".hdf5"):
        native.write_trajectory(traj, out, force=args.force)
    else:
        write_trajectory_csv(traj, out, force=args.force)
    written = [str(out)]
    if plot_dir is not None:
        written += [str(p) for p in est.plots(result.input, traj, plot_dir, force=args.force)]
    print(f"{est.name}: {traj.n_samples} samples in {result.runtime_s:.3f} s -> {', '.join(written)}")
    for note in result.notes + result.estimator_notes:
        print(f"{est.name}: {note}")
    return 0
