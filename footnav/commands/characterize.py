"""``footnav characterize PATH --out DIR [--datasheet MODEL]``: noise of an IMU at rest.

Reads a static recording (any supported format), and writes into ``DIR``:
``summary.json`` (per channel: mean, σ, white-noise density from the Welch PSD,
Allan-deviation noise terms N, B, K in SI and datasheet units, and the comparison
with ``--datasheet`` when given), ``psd.png`` (thesis settings and scipy defaults),
``histograms.png`` and ``allan.png``. Existing files are kept unless ``--force``.
"""

from __future__ import annotations

from pathlib import Path

from footnav.commands.common import add_input_args


def register(sub) -> None:
    from footnav.sensors import SENSOR_MODELS

    p = sub.add_parser("characterize", help="noise characterisation of static IMU data (PSD, histograms, Allan)")
    add_input_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--datasheet", default=None, metavar="MODEL",
                   help=f"compare with a datasheet model: {', '.join(SENSOR_MODELS)}")
    p.add_argument("--stream", default=None, help="stream to analyse (default: the primary stream)")
    p.add_argument("--fit", default="lsq", choices=("lsq", "slope"), help="Allan noise-term fit (default lsq)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=run)


def run(args) -> int:
    from footnav.data.readers import load_recording
    from footnav.eval.characterize import StaticCharacterization, output_paths, write_outputs
    from footnav.outputs import check_folder

    out = Path(args.out)
    char = StaticCharacterization(stream=args.stream, datasheet=args.datasheet, fit_method=args.fit)
    check_folder(out, [p.name for p in output_paths(out)], args.force)
    rec = load_recording(Path(args.path), format=args.format)
    char.run(rec)
    out.mkdir(parents=True, exist_ok=True)
    written = write_outputs(char, out, force=args.force)
    summary = char.summary_
    print(f"{summary['stream']}: {summary['n_samples']} samples at {summary['rate_hz']:.1f} Hz "
          f"({summary['duration_s'] / 60:.1f} min)")
    for ch, entry in summary["channels"].items():
        a = entry["allan_si"]
        print(f"  {ch:8s} σ={entry['std_si']:.3g}  N={a['white']:.3g}  B={a['bias_instability']:.3g}  "
              f"K={a['rate_random_walk']:.3g}  [{entry['unit_si']}]")
    for w in summary["warnings"]:
        print(f"  warning: {w}")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
