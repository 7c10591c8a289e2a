"""``footnav bench DIR --out OUT [--estimators pns,ekf,...] [--workers N | --scheduler ADDR]``.

Runs every recording in ``DIR`` (files matching ``--pattern`` that a reader
recognises) through every estimator on Dask — a local cluster of ``--workers``
processes, or an existing scheduler (``--scheduler tcp://host:8786``) — with a
progress bar on stderr. Writes ``OUT/tasks/<key>.json`` per task (atomically),
``OUT/results.csv`` (one row per recording × estimator: metrics of
:func:`footnav.eval.metrics.evaluate`, runtime) and ``OUT/summary.md`` (median and
interquartile range per estimator per dataset). Running again into the same ``OUT``
resumes: finished tasks are not redone (``--force`` reruns them); a task is
finished only for the same recording content, reader options, settings and footnav
version. Settings use the run-spec syntax of every command
(:mod:`footnav.pipeline`): ``--set EST:KEY=VALUE`` for one estimator, ``--set
KEY=VALUE`` for every estimator that has ``KEY``, ``--preset``, ``--detector``,
``--threshold``, ``--fusion``. ``--ablation`` also runs every estimator with each
robustness step switched off in turn (:mod:`footnav.eval.ablation`); summary.md then
ends with the ablation table (its main table keeps the defaults only). Exit status 1 (with how many) when any task failed.
"""

from __future__ import annotations

DEFAULT_ESTIMATORS = "pns,ekf,ekf-rts,graph"


def register(sub) -> None:
    from footnav.pipeline import add_spec_args

    p = sub.add_parser("bench", help="run every recording of a folder through every estimator on Dask")
    p.add_argument("dir", metavar="DIR", help="folder of recordings")
    p.add_argument("--out", required=True, metavar="OUT", help="bench folder (created; reused to resume)")
    p.add_argument("--estimators", default=DEFAULT_ESTIMATORS, help=f"comma-separated (default {DEFAULT_ESTIMATORS})")
    p.add_argument("--pattern", default="*", help="glob of recording files inside DIR ('**/*.mat' recurses)")
    p.add_argument("--format", default=None, help="input format (default: auto-detect each file)")
    p.add_argument("--workers", type=int, default=2, help="local Dask worker processes (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use an existing Dask scheduler instead")
    add_spec_args(p, multi=True)
    p.add_argument("--ablation", action="store_true",
                   help="also run each estimator with each robustness step switched off (one at a time); "
                        "summary.md gets the ablation table")
    p.add_argument("--anchor-every", type=int, default=None, metavar="K",
                   help="give every K-th measured footprint as an anchor to estimators that take constraints; "
                        "score the others as anchored_rmse_m")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--force", action="store_true", help="rerun finished tasks; use a non-bench folder")
    p.set_defaults(func=run)


def run(args) -> int:
    import sys

    from footnav.errors import ConfigError
    from footnav.eval.batch import check_out_dir, check_workers, find_recordings, plan_tasks, run_bench
    from footnav.pipeline import specs_from_args

    names = [n.strip() for n in args.estimators.split(",") if n.strip()]
    if not names:
        raise ConfigError("--estimators is empty")
    if args.anchor_every is not None:
        from footnav.eval.constrained import check_anchor_every

        check_anchor_every(args.anchor_every)  # before the work (0 is not "off")
    spec_notes: list[str] = []
    specs = specs_from_args(args, names, notes=spec_notes)
    if args.scheduler is None:
        check_workers(args.workers)  # before the work
    check_out_dir(args.out, args.force)
    paths, notes = find_recordings(args.dir, args.pattern, args.format)
    notes = spec_notes + notes
    ablation = None
    if args.ablation:
        from footnav.eval.ablation import plan_ablation

        ablation = plan_ablation(specs)
        specs = specs + [v.spec for v in ablation.ablated]
    tasks, more = plan_tasks(paths, specs, fmt=args.format, anchor_every=args.anchor_every)
    notes += more
    if not tasks:
        raise ConfigError("no estimator of --estimators is available: " + "; ".join(more))
    report = run_bench(tasks, args.out, workers=args.workers, scheduler=args.scheduler, notes=notes,
                       progress=not args.no_progress, force=args.force, ablation=ablation)
    failed = sum(r["status"] != "ok" for r in report.records)
    print(f"{len(report.records)} tasks ({len(paths)} recordings × {len({t.estimator for t in tasks})} estimators): "
          f"{report.ran} run, {report.reused} reused, {failed} failed")
    for n in report.notes:
        print(f"note: {n}")
    print("wrote " + ", ".join(str(p) for p in report.outputs))
    if failed:
        print(f"footnav: error: {failed} of {len(report.records)} tasks failed (see {report.outputs[1]})",
              file=sys.stderr)
        return 1
    return 0
