"""``footnav compare [PATH ...] [--estimators pns,ekf,ekf-rts,graph] [--out DIR]``.

Runs each estimator on each recording and writes ``DIR/metrics.json`` (per
recording and estimator: ``ate_m`` against truth positions, ``footprint_rmse_m``
against measured footprints, ``pyshoe_m``, ``end_error_m``, ``end_error_pct``,
``distance_m``, ``steps``, ``runtime_s`` after a warm-up, ... with null where the
truth does not allow a metric; the warm-up's compile time under ``warmup``) and one
self-contained ``DIR/report.html`` (figures embedded, opens offline; the gait-phase
figure covers the whole recording unless ``--gait-window START:END``). With no PATH it runs on the recording shipped
with footnav. ``DIR`` defaults to ``./footnav-out``; existing outputs are kept
unless ``--force``. Settings use the run-spec syntax of every command
(:mod:`footnav.pipeline`): ``--set EST:KEY=VALUE`` for one estimator, ``--set
KEY=VALUE`` for every estimator that has ``KEY``, ``--preset``, ``--detector``,
``--threshold``, ``--fusion``. ``--ablation`` adds the
ablation table (:mod:`footnav.eval.ablation`: every estimator compared, the graph
and the EKF-RTS by default, with each robustness step switched off in turn; steps
it lacks shown "n/a"). Estimators missing from this build are skipped with
a note; an estimator that fails on a recording is reported and the exit status is 1.
"""

from __future__ import annotations

import sys
from pathlib import Path

from footnav.errors import ConfigError, FootnavError

DEFAULT_OUT = "footnav-out"


def register(sub) -> None:
    from footnav.pipeline import add_spec_args

    p = sub.add_parser("compare", help="run several estimators on recordings; metrics.json + report.html")
    p.add_argument("paths", nargs="*", metavar="PATH",
                   help="recording file(s), each compared separately (default: the embedded recording)")
    p.add_argument("--format", default=None, help="input format (default: auto-detect)")
    p.add_argument("--estimators", default="pns,ekf,ekf-rts,graph",
                   help="comma-separated estimator names (default: pns,ekf,ekf-rts,graph)")
    add_spec_args(p, multi=True)
    p.add_argument("--anchor-every", type=int, default=None, metavar="K",
                   help="give every K-th measured footprint as an anchor to the estimators that take constraints; "
                        "score the others (map frame, no alignment) as anchored_rmse_m")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: ./{DEFAULT_OUT})")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--ablation", action="store_true",
                   help="also run each estimator with each robustness step of its stance pipeline switched off "
                        "(one at a time) and add the ablation table to metrics.json and the report")
    p.add_argument("--gait-window", default=None, metavar="START:END",
                   help="seconds from each recording's start shown in the gait-phase figure "
                        "(default: the whole recording)")
    p.set_defaults(func=run)


def parse_estimators(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError("--estimators is empty; give e.g. pns,ekf,ekf-rts,graph")
    from footnav.estimators import REGISTRY

    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise ConfigError(f"unknown estimator(s) {', '.join(unknown)}; choose from {', '.join(REGISTRY)}")
    return names


def parse_window(text: str | None) -> tuple[float, float] | None:
    """``"START:END"`` (seconds) → (start, end); None passes through."""
    if text is None:
        return None
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise ConfigError(f"--gait-window must be START:END in seconds, e.g. 30:60, got {text!r}") from None
    if not (0 <= a < b):
        raise ConfigError(f"--gait-window needs 0 <= START < END, got {text!r}")
    return a, b


def load_default_recording():
    """The small real recording shipped with footnav."""
    try:
        from footnav.data.embedded import load_default
    except ImportError:
        raise FootnavError("this build ships no default recording; pass a recording PATH") from None
    return load_default()


def run(args) -> int:
    from footnav.data.readers import load_recording
    from footnav.eval.compare import compare
    from footnav.eval.report import OUTPUT_FILES, write_outputs
    from footnav.outputs import check_folder
    from footnav.pipeline import specs_from_args

    names = parse_estimators(args.estimators)
    if args.anchor_every is not None:
        from footnav.eval.constrained import check_anchor_every

        check_anchor_every(args.anchor_every)  # before the work (0 is not "off")
    spec_notes: list[str] = []
    specs = specs_from_args(args, names, notes=spec_notes)
    window = parse_window(args.gait_window)
    out = Path(args.out)
    check_folder(out, OUTPUT_FILES, args.force)  # before the work
    if args.paths:
        from footnav.commands.common import check_distinct_inputs

        check_distinct_inputs(args.paths)
        recordings = [load_recording(Path(p), format=args.format) for p in args.paths]
    else:
        recordings = [load_default_recording()]
    for rec in recordings if window is not None else []:
        length = float(rec.primary.t[-1] - rec.primary.t[0])
        if window[0] >= length:
            raise ConfigError(f"--gait-window {args.gait_window}: {rec.name} lasts only {length:.1f} s")

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    comp = compare(recordings, specs, progress=progress, anchor_every=args.anchor_every)
    comp.notes[:0] = spec_notes
    if args.ablation:
        from footnav.eval.ablation import ablate_comparison, plan_ablation

        comp.ablation = ablate_comparison(comp, plan_ablation(specs), progress=progress,
                                          anchor_every=args.anchor_every)
    for note in comp.notes:
        print(f"footnav: note: {note}", file=sys.stderr)
    for r in comp.runs:
        if r.metrics.get("frame_warning"):
            print(f"footnav: warning: {r.recording}, {r.estimator}: {r.metrics['frame_warning']}", file=sys.stderr)
    written = write_outputs(comp, out, force=args.force, gait_window=window)
    from footnav.eval.compare import verdict

    print(verdict(comp))
    print("wrote " + ", ".join(str(p) for p in written))
    if comp.failed:
        for r in comp.failed:
            print(f"footnav: error: {r.note}", file=sys.stderr)
        return 1
    return 0
