"""Leave-one-dataset-out check of the graph smoother's knobs that were fitted on
pyshoe-vicon alone (issue 15): the gyro trust limit (``stance.trust_limit``), the
no-motion factor's ``still_gyro`` and the adaptive SHOE ``margin``
(``stance.detector.margin``); writes docs/results/graph-defaults.md.

Run: /work/bin/heavy python benchmarks/graph_defaults_cv.py [--workers 1] [--cache /tmp/graph-defaults-cv.json]
[--out docs/results/graph-defaults.md]

Datasets with truth, each scored by its own metric (never mixed in one median):
pyshoe-vicon (40 trials, horizontal ATE against VICON, m; the pyshoe-style error
is reported beside it), llio-own (11 walks, footprint RMSE against
``GCP_meters``, m) and xio-gait-tracking (one closed walk, end-to-start distance,
m), loaded and scored as ``benchmarks/headline.py`` does
(:func:`footnav.eval.batch.find_recordings`, :func:`footnav.pipeline.run_one`,
:func:`footnav.eval.metrics.evaluate`).

Coordinate-wise: each knob takes a few values with the others at their defaults
(the current value included). For each held-out dataset the value with the lowest
score on the other datasets is chosen, and its held-out median set beside the
held-out dataset's own best (in-sample there). A dataset's score is its median
divided by the current default's median on it, so datasets with different metrics
weigh alike (1 = no change); ties go to the value listed first (the current
default, or for the trust limit the rules that do not know the sensor: a
per-sensor limit is in-sample for the one dataset of that sensor). A value replaces
the current default only when every fold chooses it and on no held-out dataset it
does worse than the current value.

Runs are cached per (knob, value, recording) in ``--cache`` (JSON, written
atomically after each recording), so a rerun only computes what is missing; delete
the file after changing the smoother.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.eval.batch import find_recordings
from footnav.eval.metrics import evaluate
from footnav.pipeline import RunSpec, run_one

from _stamp import commit, write

#: dataset → the metric it is scored by (``evaluate``'s key)
METRIC = {"pyshoe-vicon": "ate_m", "llio-own": "footprint_rmse_m", "xio-gait-tracking": "end_error_m"}
LABEL = {"ate_m": "horizontal ATE", "footprint_rmse_m": "footprint RMSE", "end_error_m": "closed-loop end error"}
KEPT = ("ate_m", "pyshoe_m", "footprint_rmse_m", "end_error_m")

#: knob → [(value label, settings, peak fraction)], the current default marked by
#: ``DEFAULT`` in its label list below; the trust-limit rules that know the sensor
#: come last (ties go to the first)
KNOBS = {
    "stance.trust_limit": [
        ("off", {"stance__trust_limit": None}, None),
        ("9 rad/s on every sensor", {"stance__trust_limit": 9.0}, None),
        ("0.9 x the recording's peak rate", {}, 0.9),
        ("auto (sensor model's: 9 rad/s on the 3DM-GX3-25, none otherwise)", {}, None),
    ],
    "still_gyro": [("0.1", {}, None)] + [(f"{v:g}", {"still_gyro": v}, None) for v in (0.05, 0.15, 0.2, 0.3)],
    "stance.detector.margin": [("2.2", {}, None)]
    + [(f"{v:g}", {"stance__detector__margin": v}, None) for v in (1.8, 2.0, 2.4, 2.6)],
}
#: the current default's label per knob
DEFAULT = {"stance.trust_limit": KNOBS["stance.trust_limit"][-1][0], "still_gyro": "0.1",
           "stance.detector.margin": "2.2"}


def recordings() -> dict[str, list[Path]]:
    out = {}
    for ds in METRIC:
        root = dataset_dir(ds)
        if root is None:
            continue
        if ds == "xio-gait-tracking":
            out[ds] = sorted(root.glob("*.csv"))
        else:
            out[ds] = find_recordings(root)[0]
    return out


def key(knob: str, value: str) -> str:
    """Cache key of a grid point; every knob's default is the one shared run."""
    return "default" if DEFAULT[knob] == value else f"{knob}={value}"


def points() -> dict[str, tuple[dict, float | None]]:
    """Distinct grid points: key → (settings, peak fraction)."""
    out = {}
    for knob, values in KNOBS.items():
        for label, settings, peak in values:
            out.setdefault(key(knob, label), (settings, peak))
    return out


def _run(task) -> tuple[str, dict]:
    path, todo = task
    rec = load_recording(path)
    out = {}
    for k, (settings, peak) in todo.items():
        settings = dict(settings)
        if peak is not None:
            settings["stance__trust_limit"] = float(peak * np.max(np.abs(rec.primary.gyro)))
        try:
            m = evaluate(run_one(RunSpec("graph", settings=settings), rec).trajectory, rec)
            out[k] = {name: (None if m.get(name) is None else float(m[name])) for name in KEPT}
        except Exception as exc:  # a failed run scores as infinitely bad, and is named in the report
            out[k] = {"error": f"{type(exc).__name__}: {exc}"}
    return str(path), out


def load_cache(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def save_cache(path: Path, cache: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-")
    with os.fdopen(fd, "w") as fh:
        json.dump(cache, fh, indent=0, sort_keys=True)
    os.replace(tmp, path)


def errors(cache, sets, k, metric=None) -> dict[str, np.ndarray]:
    """dataset → per-recording errors of grid point ``k`` (inf for a failed run)."""
    out = {}
    for ds, paths in sets.items():
        name = metric or METRIC[ds]
        vals = []
        for p in paths:
            r = cache[str(p)][k]
            v = r.get(name) if "error" not in r else None
            vals.append(float("inf") if v is None else v)
        out[ds] = np.array(vals)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1, help="processes (one /work/bin/heavy slot is one core)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "graph-defaults-cv.json"))
    ap.add_argument("--out", default="docs/results/graph-defaults.md")
    args = ap.parse_args()
    stamp, when = commit(), dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    sets = recordings()
    if len(sets) < 2:
        raise SystemExit("needs at least two of pyshoe-vicon, llio-own, xio-gait-tracking under FOOTNAV_DATASETS")
    grid = points()
    cache_path = Path(args.cache)
    cache = load_cache(cache_path)
    tasks = []
    for paths in sets.values():
        for p in paths:
            todo = {k: v for k, v in grid.items() if k not in cache.get(str(p), {})}
            if todo:
                tasks.append((str(p), todo))
    print(f"{sum(len(t[1]) for t in tasks)} runs to do on {len(tasks)} recordings", flush=True)
    with ProcessPoolExecutor(args.workers) as pool:
        for i, (path, res) in enumerate(pool.map(_run, tasks)):
            cache.setdefault(path, {}).update(res)
            save_cache(cache_path, cache)
            print(f"  {i + 1}/{len(tasks)} {Path(path).name}", flush=True)

    names = list(sets)
    med = {k: {ds: float(np.median(e)) for ds, e in errors(cache, sets, k).items()} for k in grid}
    base = med["default"]

    def score(k, datasets) -> float:
        return sum(med[k][ds] / base[ds] for ds in datasets)

    fold_lines, every_lines, verdict_lines, changed = [], [], [], {}
    for knob, values in KNOBS.items():
        keys = [key(knob, label) for label, _, _ in values]
        labels = [label for label, _, _ in values]
        chosen = []
        for ds in names:
            others = [o for o in names if o != ds]
            i = int(np.argmin([score(k, others) for k in keys]))  # first of equals
            b = int(np.argmin([med[k][ds] for k in keys]))
            chosen.append((ds, i))
            fold_lines.append(
                f"| {knob} | {ds} | {labels[i]} | {score(keys[i], others):.3f} | {med[keys[i]][ds]:.4f} | "
                f"{base[ds]:.4f} | {labels[b]}: {med[keys[b]][ds]:.4f} |")
        picks = {i for _, i in chosen}
        default_i = labels.index(DEFAULT[knob])
        only = next(iter(picks)) if len(picks) == 1 else None
        if only is not None and only != default_i and all(med[keys[only]][ds] <= base[ds] for ds in names):
            changed[knob] = labels[only]
            verdict_lines.append(f"- `{knob}`: **{labels[only]}** (was {DEFAULT[knob]}): every fold chose it and it "
                                 "is no worse than the current value on any held-out dataset.")
        else:
            why = ("every fold chose the current value" if only == default_i
                   else "the folds do not agree on one value that holds: "
                   + "; ".join(f"held out {ds}, chosen {labels[i]}" for ds, i in chosen))
            verdict_lines.append(f"- `{knob}`: kept at **{DEFAULT[knob]}** ({why}).")
        for label, k in zip(labels, keys):
            ps = float(np.median(errors(cache, sets, k, "pyshoe_m")["pyshoe-vicon"])) if "pyshoe-vicon" in sets else None
            every_lines.append(f"| {knob} | {label}{' (current)' if label == DEFAULT[knob] else ''} | "
                               + " | ".join(f"{med[k][ds]:.4f}" for ds in names)
                               + (f" | {ps:.4f}" if ps is not None else "") + f" | {score(k, names):.3f} |")

    wanted = {str(p) for ps in sets.values() for p in ps}
    failures = [f"- {Path(p).name} × {k}: {r['error']}" for p, rs in cache.items() if p in wanted
                for k, r in rs.items() if k in grid and "error" in r]
    metrics = "; ".join(f"{ds}: {LABEL[METRIC[ds]]} (m)" for ds in names)
    text = "\n".join([
        "# Graph smoother defaults: leave-one-dataset-out check", "",
        f"Written by `benchmarks/graph_defaults_cv.py` at commit {stamp}, {when}. Datasets: "
        + ", ".join(f"{ds} ({len(p)} recordings)" for ds, p in sets.items()) + f". Scored by {metrics}.",
        "The knobs issue 15 names as fitted on pyshoe-vicon alone, each varied with the others at their defaults "
        "(coordinate-wise). A fold holds one dataset out, chooses the value with the lowest score on the others "
        "(score: the sum over those datasets of the median error divided by the current default's median there; "
        "1 per dataset = no change) and reports the held-out median of that choice beside the held-out dataset's "
        "own best value, which is **in-sample** (chosen and scored on the same recordings). Ties go to the value "
        "listed first: the current default, or for the trust limit the rules that do not know the sensor model "
        "(the `auto` limit of 9 rad/s belongs to pyshoe-vicon's 3DM-GX3-25 and was fitted there, so it is in-sample "
        "for pyshoe-vicon by construction).", "",
        "## Folds", "",
        "| knob | held out | chosen on the others | training score | held-out median of the choice | "
        "held-out median, current default | in-sample best on the held-out set |",
        "|---|---|---|---|---|---|---|",
        *fold_lines, "",
        "## Verdict", "",
        "A value replaces the current default only when every fold chooses it and it does no worse than the current "
        "value on any held-out dataset (fewer knobs that hold everywhere beat many that fit one dataset).", "",
        *verdict_lines, "",
        "## Every grid point (in-sample medians, m)", "",
        "| knob | value | " + " | ".join(f"{ds} {LABEL[METRIC[ds]]}" for ds in names)
        + (" | pyshoe-vicon pyshoe-style" if "pyshoe-vicon" in sets else "") + " | score, all datasets |",
        "|---|---|" + "---|" * (len(names) + ("pyshoe-vicon" in sets) + 1),
        *every_lines, "",
        *(["## Failed runs (scored as infinitely bad)", "", *failures, ""] if failures else []),
    ])
    write(Path(args.out), text)
    print(text)
    print(json.dumps({"changed": changed}))


if __name__ == "__main__":
    main()
