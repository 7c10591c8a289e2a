"""``footnav tune PATH [PATH ...] --estimator NAME --space KEY=LOW:HIGH [...] [--cv]``.

Tunes settings of one estimator against a metric of
:func:`footnav.eval.metrics.evaluate` over the recordings
(:func:`footnav.eval.tuning.tune`: a log-scale grid of ``--grid`` points per
setting, then Nelder-Mead from the best point). ``--space KEY=LOW:HIGH`` searches
``KEY`` (``set_params`` syntax, nested with ``.``) between LOW and HIGH on a log
scale, ``KEY=LOW:HIGH:linear`` on a linear one. The base settings use the
run-spec syntax of every command (``--preset``, ``--set``, ``--detector``,
``--threshold``, ``--fusion``; :mod:`footnav.pipeline`). With ``--cv`` it runs
leave-one-recording-out cross-validation instead and reports the self-tuned,
cross-tuned and default errors per recording (tuning and scoring on the same
recordings is in-sample: the ``self`` column says so). ``--json`` prints one JSON
object.
"""

from __future__ import annotations

import json
import math


def register(sub) -> None:
    from footnav.commands.common import add_input_args
    from footnav.eval.tuning import METHODS
    from footnav.pipeline import add_spec_args

    p = sub.add_parser("tune", help="tune an estimator's settings against a metric (optionally cross-validated)")
    add_input_args(p, many=True)
    p.add_argument("--estimator", required=True, help="pns, ekf, ekf-rts or graph")
    add_spec_args(p)
    p.add_argument("--space", action="append", required=True, metavar="KEY=LOW:HIGH[:linear]",
                   help="a tuned setting and its range (repeatable; log scale unless :linear)")
    p.add_argument("--metric", default="pyshoe_m", help="metric to minimise (a key of evaluate(); default pyshoe_m)")
    p.add_argument("--method", default="grid+nelder-mead", choices=METHODS, help="search (default grid+nelder-mead)")
    p.add_argument("--grid", type=int, default=5, help="grid points per tuned setting (default 5)")
    p.add_argument("--max-evals", type=int, default=20, help="most Nelder-Mead evaluations (default 20)")
    p.add_argument("--aggregate", default="mean", choices=("mean", "median"), help="over recordings (default mean)")
    p.add_argument("--cv", action="store_true", help="leave-one-recording-out cross-validation of the tuning")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def parse_space(items: list[str]) -> dict[str, tuple]:
    """``["k_d=1e-4:1", "detector.threshold=0.1:1:linear"]`` → the tuning space."""
    from footnav.errors import ConfigError

    space: dict[str, tuple] = {}
    for item in items:
        key, sep, rng = item.partition("=")
        parts = rng.split(":")
        if not sep or not key.strip() or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] not in ("log", "linear")):
            raise ConfigError(f"--space expects KEY=LOW:HIGH or KEY=LOW:HIGH:linear, got {item!r}")
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise ConfigError(f"--space {item}: LOW and HIGH must be numbers") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError(f"--space {item}: LOW and HIGH must be finite")
        name = key.strip().replace(".", "__")
        if name in space:
            raise ConfigError(f"--space {item}: {key.strip()} is given twice")
        space[name] = (low, high, *parts[2:])
    return space


def run(args) -> int:
    from footnav.base import annotation_parts
    from footnav.commands.common import load_inputs
    from footnav.errors import ConfigError
    from footnav.eval.tuning import Evaluator, cross_validate, parse_space as check_space, tune
    from footnav.pipeline import setting_info, specs_from_args

    (spec,) = specs_from_args(args, [args.estimator])
    space = parse_space(args.space)
    check_space(space)
    est = spec.build()  # bad base settings fail before any recording is read
    for key in space:  # the search moves on a continuous scale
        has, _, annotation = setting_info(est, key)
        if not has:
            raise ConfigError(f"--space {key.replace('__', '.')}: {est.name} has no such setting")
        if "int" in annotation_parts(annotation) and "float" not in annotation_parts(annotation):
            raise ConfigError(f"--space {key.replace('__', '.')}: a whole-number setting; tune searches continuous ones")
    if args.max_evals < 1 or args.grid < 1:
        raise ConfigError(f"--max-evals and --grid must be at least 1, got {args.max_evals} and {args.grid}")
    recs = [load_inputs([p], args.format) for p in args.paths]
    names = [r.name for r in recs]
    if args.cv:
        cv = cross_validate(spec, space, recs, metric=args.metric, method=args.method, n_grid=args.grid,
                            max_evals=args.max_evals, aggregate=args.aggregate, names=names)
        out = {"estimator": cv.estimator, "metric": cv.metric, "n_runs": cv.n_runs, "summary": cv.summary(),
               "folds": [{"recording": f.recording, "default": f.default_error, "self": f.self_error,
                          "self_settings": f.self_settings, "cross": f.cross_error,
                          "cross_settings": f.cross_settings} for f in cv.folds],
               "failures": cv.failures}
        if args.json:
            print(json.dumps(out))
            return 0
        print(f"{cv.estimator}: leave-one-recording-out on {len(recs)} recordings, {args.metric} "
              f"({cv.n_runs} runs; 'self' is tuned on the recording it is scored on: in-sample)")
        for f in out["folds"]:
            print(f"  {f['recording']}: default {f['default']:.4g}, self {f['self']:.4g}, cross {f['cross']:.4g}")
        s = out["summary"]
        print(f"  median: default {s['default_median']:.4g}, self {s['self_median']:.4g}, "
              f"cross {s['cross_median']:.4g}, gap {s['gap_median']:+.4g}")
        for k, msg in list(cv.failures.items())[:5]:
            print(f"  failed: {k}: {msg}")
        return 0
    ev = Evaluator(spec, recs, metric=args.metric)
    res = tune(spec, space, recs, metric=args.metric, method=args.method, n_grid=args.grid,
               max_evals=args.max_evals, aggregate=args.aggregate, evaluator=ev)
    default = ev.score({}, range(len(recs)), args.aggregate)
    out = {"estimator": spec.name, "metric": args.metric, "settings": res.settings, "score": res.score,
           "default_score": default, "evaluations": res.n_evaluations, "recordings": names}
    if args.json:
        print(json.dumps(out))
        return 0
    shown = ", ".join(f"{k.replace('__', '.')}={v:.4g}" for k, v in res.settings.items())
    print(f"{spec.name}: best {shown}: {args.aggregate} {args.metric} {res.score:.4g} "
          f"(defaults {default:.4g}) over {len(recs)} recording(s), {res.n_evaluations} evaluations; "
          "in-sample: tuned and scored on the same recordings (use --cv for held-out errors)")
    return 0
