"""Leave-one-dataset-out check of the graph smoother's knobs that were fitted on
pyshoe-vicon alone (issue 15): the gyro trust limit (``stance.trust_limit``), the
no-motion factor's ``still_gyro``, the adaptive SHOE ``margin``
(``stance.detector.margin``) and, as the EKF's check did for the filter, the walking
threshold (``stance.detector.threshold``) and the rejection's σ
(``stance.rejection.sigma``, the filter's ZUPT gate), and the stance-edge ZUPT σ
(``zupt_lever``), the specific-force rotation (``accel_rotation``) and the stance
and swing keyframe spacings (``stance_dt``, ``swing_dt``) and the IMU factors'
model-error noise (``gyro_noise``, ``accel_noise``); writes docs/results/graph-defaults.md.

Run: /work/bin/heavy python benchmarks/graph_defaults_cv.py [--workers 1] [--cache /tmp/graph-defaults-cv.json]
[--out docs/results/graph-defaults.md] [--knobs zupt_lever ...]

Datasets with truth, each scored by its own metric (never mixed in one median):
pyshoe-vicon (40 trials, horizontal ATE against VICON, m, and, as a second
scoring, the pyshoe-style error: headline.py reports both), llio-own (11 walks,
footprint RMSE against ``GCP_meters``, m), xio-gait-tracking (one closed walk,
end-to-start distance, m) and gaitmap-example (its one walk with motion capture,
horizontal ATE, m; not in the EKF's check, but the graph's ``still_gyro`` was
already looked at there), loaded and scored as ``benchmarks/headline.py`` does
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
the current default only when every fold under both scorings chooses it and on no
held-out dataset it does worse than the current value.

Runs are cached per (knob, value, recording) in ``--cache`` (JSON, written
atomically after each recording), so a rerun only computes what is missing; the
cache is dropped when ``footnav/`` differs from the code that wrote it.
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
from footnav.detectors.stance_pipeline import resolve_trust_limit
from footnav.estimators.ekf import AUTO_LIMIT_FRACTION, AUTO_LIMIT_MIN
from footnav.estimators.graph import GraphSmoother
from footnav.eval.batch import find_recordings
from footnav.eval.metrics import evaluate
from footnav.pipeline import RunSpec, run_one

from _stamp import ROOT, commit, write

#: dataset → the metric it is scored by (``evaluate``'s key)
METRIC = {"pyshoe-vicon": "ate_m", "llio-own": "footprint_rmse_m", "xio-gait-tracking": "end_error_m",
          "gaitmap-example": "ate_m"}
LABEL = {"ate_m": "horizontal ATE", "footprint_rmse_m": "footprint RMSE", "end_error_m": "closed-loop end error"}
KEPT = ("ate_m", "pyshoe_m", "footprint_rmse_m", "end_error_m")

#: knob → [(value label, settings, trust-limit rule)]; the rule (None, ``"peak"``:
#: AUTO_LIMIT_FRACTION × the recording's largest gyro reading; ``"ekf"``: the EKF's
#: ``gyro_trust_limit="auto"``) sets ``stance.trust_limit`` per recording. The
#: trust-limit rules that know the sensor come last (ties go to the first).
GYRO_NOISE, ACCEL_NOISE = GraphSmoother.gyro_noise, GraphSmoother.accel_noise
KNOBS = {
    "stance.trust_limit": [
        ("off", {"stance__trust_limit": None}, None),
        ("9 rad/s on every sensor", {"stance__trust_limit": 9.0}, None),
        ("0.9 x the recording's peak rate", {}, "peak"),
        ("the EKF's auto rule (sensor model's, else 0.9 x the peak rate above 5 rad/s)", {}, "ekf"),
        ("auto (sensor model's: 9 rad/s on the 3DM-GX3-25, none otherwise)", {}, None),
    ],
    "still_gyro": [("0.1", {}, None)] + [(f"{v:g}", {"still_gyro": v}, None) for v in (0.05, 0.15, 0.2, 0.3)],
    "stance.detector.margin": [("2.2", {}, None)]
    + [(f"{v:g}", {"stance__detector__margin": v}, None) for v in (1.8, 2.0, 2.4, 2.6)],
    # the knobs the EKF's check chose, for the graph too: walking threshold and gate
    "stance.detector.threshold": [("1e+08", {}, None)]
    + [(f"{v:.0e}", {"stance__detector__threshold": v}, None) for v in (5e7, 2e8, 3e8)]
    + [("3e+08, fixed on the 3DM-GX5-25 (the EKF's default detector)",
        {"stance__detector__threshold": 3e8, "stance__detector__fixed_sensors": ["3dm-gx5-25"]}, None)],
    "stance.rejection.sigma": [("4", {}, None)]
    + [(f"{v:g}", {"stance__rejection__sigma": v}, None) for v in (3.0, 5.0, 6.0)],
    # the stance-edge ZUPT sigma (sqrt(σ² + (lever |ω|)²): a foot rolling on its heel or
    # toe moves the sensor at ω × r), alone and with clipped swings loosened by the EKF's rule
    "zupt_lever": [("0 m", {}, None)]
    + [(f"{v:g} m", {"zupt_lever": v}, None) for v in (0.02, 0.05)]
    + [(f"{v:g} m, with the EKF's trust-limit rule", {"zupt_lever": v}, "ekf") for v in (0.02, 0.05)],
    # each sample's specific force rotated by half its interval's rotation before it is
    # integrated (a numerical-integration choice, seen to help exp 15's closed loop)
    "accel_rotation": [("start", {}, None), ("midpoint", {"accel_rotation": "midpoint"}, None)],
    # keyframe spacing in stance: fewer stance keyframes make a long walk's graph smaller
    # (a speed lever, issue 14); each keyframe carries a ZUPT, so fewer means less velocity
    # information unless the IMU factors between them carry it
    "stance_dt": [("0.05 s", {}, None)] + [(f"{v:g} s", {"stance_dt": v}, None) for v in (0.075, 0.1)],
    # and in swing (a swing of ~0.4-0.6 s holds 3-4 keyframes at 0.15 s)
    "swing_dt": [("0.15 s", {}, None)] + [(f"{v:g} s", {"swing_dt": v}, None) for v in (0.1, 0.25, 0.4)],
    # the model-error white noise of the IMU factors (pyshoe's 0.5 m/s² and 0.5 °/s per
    # sample at 200 Hz): how freely the smoother bends rotation against stride length
    "gyro_noise": [("x1", {}, None)] + [(f"x{v:g}", {"gyro_noise": v * GYRO_NOISE}, None) for v in (0.5, 2, 4)],
    "accel_noise": [("x1", {}, None)] + [(f"x{v:g}", {"accel_noise": v * ACCEL_NOISE}, None) for v in (0.5, 2)],
    "accel_noise_rate_hz": [("every rate", {}, None), ("200 Hz, x(200/rate)^1.5", {"accel_noise_rate_hz": 200.0}, None)],
}
#: the current default's label per knob
DEFAULT = {"stance.trust_limit": KNOBS["stance.trust_limit"][-1][0], "still_gyro": "0.1",
           "stance.detector.margin": "2.2", "stance.detector.threshold": "1e+08", "stance.rejection.sigma": "4",
           "zupt_lever": "0 m", "accel_rotation": "start", "stance_dt": "0.05 s", "swing_dt": "0.15 s",
           "gyro_noise": "x1", "accel_noise": "x1", "accel_noise_rate_hz": "every rate"}


def recordings() -> dict[str, list[Path]]:
    out = {}
    for ds in METRIC:
        root = dataset_dir(ds)
        if root is None:
            continue
        if ds == "xio-gait-tracking":
            out[ds] = sorted(root.glob("*.csv"))
        elif ds == "gaitmap-example":  # the one walk with mocap (imu_sample_not_rotated.csv is the same walk)
            out[ds] = [root / "imu_sample.csv"] if (root / "imu_sample.csv").exists() else []
        else:
            out[ds] = find_recordings(root)[0]
    return {ds: paths for ds, paths in out.items() if paths}


def key(knob: str, value: str) -> str:
    """Cache key of a grid point; every knob's default is the one shared run."""
    return "default" if DEFAULT[knob] == value else f"{knob}={value}"


def points() -> dict[str, tuple[dict, str | None]]:
    """Distinct grid points: key → (settings, peak fraction)."""
    out = {}
    for knob, values in KNOBS.items():
        for label, settings, peak in values:
            out.setdefault(key(knob, label), (settings, peak))
    return out


def trust_rule(rule: str, rec) -> float | None:
    """``stance.trust_limit`` of a per-recording rule (see ``KNOBS``), rad/s."""
    top = float(np.max(np.abs(rec.primary.gyro)))
    if rule == "peak":
        return AUTO_LIMIT_FRACTION * top
    limit = resolve_trust_limit("auto", rec)  # the sensor model's, None for an unknown sensor
    if limit is None and top > AUTO_LIMIT_MIN:
        limit = AUTO_LIMIT_FRACTION * top
    return limit


def _run(task) -> tuple[str, dict]:
    path, todo = task
    rec = load_recording(path)
    out = {}
    for k, (settings, peak) in todo.items():
        settings = dict(settings)
        if peak is not None:
            settings["stance__trust_limit"] = trust_rule(peak, rec)
        try:
            m = evaluate(run_one(RunSpec("graph", settings=settings), rec).trajectory, rec)
            out[k] = {name: (None if m.get(name) is None else float(m[name])) for name in KEPT}
        except Exception as exc:  # a failed run scores as infinitely bad, and is named in the report
            out[k] = {"error": f"{type(exc).__name__}: {exc}"}
    return str(path), out


def code_version() -> str:
    """Git tree hash of ``footnav/`` (with ``+`` when it has uncommitted changes):
    a cache written by other code is not reused."""
    import subprocess

    run = lambda *a: subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()  # noqa: E731
    return run("rev-parse", "HEAD:footnav") + ("+" if run("status", "--porcelain", "footnav") else "")


def load_cache(path: Path) -> dict:
    """The cached runs if ``footnav/`` is as when they were made, else an empty cache."""
    cache = json.loads(path.read_text()) if path.exists() else {}
    code = code_version()
    if cache.get("_code") != code or code.endswith("+"):
        cache = {"_code": code}
    return cache


def save_cache(path: Path, cache: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-")
    with os.fdopen(fd, "w") as fh:
        json.dump(cache, fh, indent=0, sort_keys=True)
    os.replace(tmp, path)


def errors(cache, sets, k, scoring) -> dict[str, np.ndarray]:
    """dataset → per-recording errors of grid point ``k`` under ``scoring``
    (dataset → metric key; inf for a failed run)."""
    out = {}
    for ds, paths in sets.items():
        vals = []
        for p in paths:
            r = cache[str(p)][k]
            v = r.get(scoring[ds]) if "error" not in r else None
            vals.append(float("inf") if v is None else v)
        out[ds] = np.array(vals)
    return out


def run_missing(pool, cache, cache_path, wanted: dict[str, dict]) -> None:
    """Compute the grid points ``wanted`` (recording path → {key: (settings, rule)})
    that the cache lacks, saving the cache after each recording."""
    tasks = [(p, todo) for p, pts in wanted.items()
             if (todo := {k: v for k, v in pts.items() if k not in cache.get(p, {})})]
    print(f"{sum(len(t[1]) for t in tasks)} runs to do on {len(tasks)} recordings", flush=True)
    for i, (path, res) in enumerate(pool.map(_run, tasks)):
        cache.setdefault(path, {}).update(res)
        save_cache(cache_path, cache)
        print(f"  {i + 1}/{len(tasks)} {Path(path).name}", flush=True)


def cross_validate(med, names, knob) -> list[tuple[str, int, int]]:
    """Per held-out dataset (name, chosen index, in-sample best index) for ``knob``
    under the medians ``med`` (grid key → dataset → median)."""
    keys = [key(knob, label) for label, _, _ in KNOBS[knob]]
    base = med["default"]
    folds = []
    for ds in names:
        others = [o for o in names if o != ds]
        i = int(np.argmin([sum(med[k][o] / base[o] for o in others) for k in keys]))  # first of equals
        b = int(np.argmin([med[k][ds] for k in keys]))
        folds.append((ds, i, b))
    return folds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1, help="processes (one /work/bin/heavy slot is one core)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "graph-defaults-cv.json"))
    ap.add_argument("--out", default="docs/results/graph-defaults.md")
    ap.add_argument("--knobs", nargs="*", default=None, choices=list(KNOBS), help="only these knobs (default: all)")
    args = ap.parse_args()
    if args.knobs:
        for knob in [k for k in KNOBS if k not in args.knobs]:
            del KNOBS[knob]
    stamp, when = commit(), dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    sets = recordings()
    if len(sets) < 2:
        raise SystemExit("needs at least two of " + ", ".join(METRIC) + " under FOOTNAV_DATASETS")
    grid = points()
    cache_path = Path(args.cache)
    cache = load_cache(cache_path)
    names = list(sets)
    scorings = {"ATE": dict(METRIC)}
    if "pyshoe-vicon" in sets:  # headline.py reports both of pyshoe-vicon's metrics; a change must hold under both
        scorings["pyshoe-style"] = {**METRIC, "pyshoe-vicon": "pyshoe_m"}
    with ProcessPoolExecutor(args.workers) as pool:
        run_missing(pool, cache, cache_path, {str(p): grid for ps in sets.values() for p in ps})
        med = {sc: {k: {ds: float(np.median(e)) for ds, e in errors(cache, sets, k, m).items()} for k in grid}
               for sc, m in scorings.items()}
        mean = {k: {ds: float(np.mean(e)) for ds, e in errors(cache, sets, k, METRIC).items()} for k in grid}
        fold_lines = {sc: [] for sc in scorings}
        every_lines, verdict_lines, changed = [], [], {}
        for knob, values in KNOBS.items():
            keys = [key(knob, label) for label, _, _ in values]
            labels = [label for label, _, _ in values]
            default_i = labels.index(DEFAULT[knob])
            worse, picks, ate_picks = [], set(), {}
            for sc, scoring in scorings.items():
                m, base = med[sc], med[sc]["default"]
                for ds, i, b in cross_validate(m, names, knob):
                    others = [o for o in names if o != ds]
                    train = sum(m[keys[i]][o] / base[o] for o in others)
                    fold_lines[sc].append(
                        f"| {knob} | {ds} | {labels[i]} | {train:.3f} | {m[keys[i]][ds]:.4f} | {base[ds]:.4f} | "
                        f"{labels[b]}: {m[keys[b]][ds]:.4f} |")
                    picks.add(i)
                    ate_picks.setdefault(sc, set()).add(i)
                    if m[keys[i]][ds] > base[ds]:
                        worse.append(f"{ds} ({LABEL.get(scoring[ds], 'pyshoe-style error')}: {labels[i]} {m[keys[i]][ds]:.4f} against {base[ds]:.4f})")
            worse = list(dict.fromkeys(worse))  # a dataset scored alike under both scorings: once
            only = next(iter(picks)) if len(picks) == 1 else None
            if only is not None and only != default_i and not worse:
                changed[knob] = (labels[only], keys[only])
                verdict_lines.append(f"- `{knob}`: **{labels[only]}** (was {DEFAULT[knob]}): every fold under both "
                                     "scorings chose it, and no held-out median is worse than the current value's.")
            elif only == default_i:
                verdict_lines.append(f"- `{knob}`: kept at **{DEFAULT[knob]}**: every fold under both scorings chose it.")
            else:
                verdict_lines.append(
                    f"- `{knob}`: kept at **{DEFAULT[knob]}**: the folds do not agree on one value that holds (chosen: "
                    f"{', '.join(labels[i] for i in sorted(picks))}"
                    + (f"; the choice is worse held out on {'; '.join(worse)}" if worse else "") + ").")
            first = ate_picks.get("ATE", set())
            if len(scorings) > 1 and len(first) == 1 and (j := next(iter(first))) != default_i and knob not in changed \
                    and all(med["ATE"][keys[j]][ds] <= med["ATE"]["default"][ds] for ds in names):
                e0 = errors(cache, sets, "default", METRIC)["pyshoe-vicon"]
                e1 = errors(cache, sets, keys[j], METRIC)["pyshoe-vicon"]
                verdict_lines.append(
                    f"  Scored by ATE alone, every fold would choose {labels[j]} and no held-out median would be "
                    f"worse; but pyshoe-vicon's mean ATE goes from {np.mean(e0):.4f} to {np.mean(e1):.4f} m, "
                    f"{int(np.sum(e1 > 1.5 * e0))} of its {len(e0)} trials more than 1.5 x worse "
                    f"({int(np.sum(e1 < e0))} better, {int(np.sum(e1 > e0))} worse): a lower median bought with a "
                    "heavier tail, and the pyshoe-style error disagrees.")
            for label, k in zip(labels, keys):
                cells = [f"{med['ATE'][k][ds]:.4f} / {mean[k][ds]:.4f}" for ds in names]
                if "pyshoe-style" in med:
                    cells.append(f"{med['pyshoe-style'][k]['pyshoe-vicon']:.4f}")
                cells += [f"{sum(med[sc][k][ds] / med[sc]['default'][ds] for ds in names):.3f}" for sc in scorings]
                every_lines.append(f"| {knob} | {label}{' (current)' if label == DEFAULT[knob] else ''} | "
                                   + " | ".join(cells) + " |")
        # the changed knobs together
        final_settings, final_rule = {}, None
        for knob, (_, k) in changed.items():
            settings, rule = grid[k]
            final_settings.update(settings)
            final_rule = rule or final_rule
        final_key = "final:" + json.dumps({"settings": final_settings, "rule": final_rule}, sort_keys=True)
        if len(changed) > 1:
            run_missing(pool, cache, cache_path,
                        {str(p): {final_key: (final_settings, final_rule)} for ps in sets.values() for p in ps})
        elif changed:
            final_key = next(iter(changed.values()))[1]

    combined = []
    if changed:
        for ds in names:
            for sc, scoring in scorings.items():
                if sc != "ATE" and scoring[ds] == METRIC[ds]:
                    continue
                e0 = errors(cache, {ds: sets[ds]}, "default", scoring)[ds]
                e1 = errors(cache, {ds: sets[ds]}, final_key, scoring)[ds]
                combined.append(f"| {ds} | {LABEL.get(scoring[ds], 'pyshoe-style error')} | {np.median(e0):.4f} | "
                                f"{np.median(e1):.4f} | {np.mean(e0):.4f} | {np.mean(e1):.4f} | "
                                f"{int(np.sum(e1 < e0))} / {int(np.sum(e1 > e0))} of {len(e0)} | in-sample |")
    wanted = {str(p) for ps in sets.values() for p in ps}
    failures = [f"- {Path(p).name} × {k}: {r['error']}" for p, rs in cache.items() if p in wanted
                for k, r in rs.items() if k in grid and "error" in r]
    metrics = "; ".join(f"{ds}: {LABEL[METRIC[ds]]} (m)" for ds in names)
    fold_header = ["| knob | held out | chosen on the others | training score | held-out median of the choice | "
                   "held-out median, current default | in-sample best on the held-out set |",
                   "|---|---|---|---|---|---|---|"]
    text = "\n".join([
        "# Graph smoother defaults: leave-one-dataset-out check", "",
        f"Written by `benchmarks/graph_defaults_cv.py` at commit {stamp}, {when}. Datasets: "
        + ", ".join(f"{ds} ({len(p)} recordings)" for ds, p in sets.items()) + f". Scored by {metrics}; "
        "pyshoe-vicon also by the pyshoe-style error (headline.py reports both).",
        "The knobs issue 15 names as fitted on pyshoe-vicon alone (trust limit, `still_gyro`, adaptive SHOE margin) "
        "and, as for the EKF (docs/results/ekf-defaults.md), the walking threshold and the rejection's sigma, each varied with the others at their defaults "
        "(coordinate-wise). A fold holds one dataset out, chooses the value with the lowest score on the others "
        "(score: the sum over those datasets of the median error divided by the current default's median there; "
        "1 per dataset = no change) and reports the held-out median of that choice beside the held-out dataset's "
        "own best value, which is **in-sample** (chosen and scored on the same recordings). Ties go to the value "
        "listed first: the current default, or for the trust limit the rules that do not know the sensor model. "
        "The 9 rad/s of the trust limit was itself fitted on pyshoe-vicon's 3DM-GX3-25 "
        "(docs/results/graph-smoother.md), so every trust-limit figure on pyshoe-vicon is **in-sample**; the "
        "held-out evidence for it is llio-own and xio-gait-tracking. `zupt_lever` (added later) is the stance-edge "
        "ZUPT sigma, sqrt(zupt_sigma² + (lever × mean |ω|)²), alone and with clipped swings loosened by the EKF's "
        "trust-limit rule (it looked good on llio-own's walks, and on exp 15's closed loop, before this check).",
        f"Knobs in this run: {', '.join(f'`{k}`' for k in KNOBS)}.", "",
        "## Folds, pyshoe-vicon scored by horizontal ATE", "", *fold_header, *fold_lines["ATE"], "",
        *(["## Folds, pyshoe-vicon scored by the pyshoe-style error", "", *fold_header,
           *fold_lines["pyshoe-style"], ""] if "pyshoe-style" in fold_lines else []),
        "## Verdict", "",
        "A value replaces the current default only when every fold, under both scorings of pyshoe-vicon, chooses "
        "it and no held-out median is worse than the current value's (fewer knobs that hold everywhere beat many "
        "that fit one dataset). Two cautions. The requirement to hold under both scorings, and gaitmap-example as a "
        "fourth dataset, were added after a first run (three datasets, pyshoe-vicon by ATE alone), which would have "
        "changed the trust limit to 9 rad/s on every sensor and the margin to 2.4. And the current "
        "values were tuned on pyshoe-vicon by the pyshoe-style error, so on that dataset and metric the current "
        "value's figure is **in-sample** while a fold's choice is held out: that comparison favours the current "
        "value.", "",
        *verdict_lines, "",
        *(["## The changed defaults together", "",
           "The new defaults (" + ", ".join(f"`{k}` {v[0]}" for k, v in changed.items()) + ") against the old, "
           "on every recording; better / worse counts recordings. **In-sample** (the datasets the choice was "
           "made on).", "",
           "| data | metric | old median | new median | old mean | new mean | better / worse | |",
           "|---|---|---|---|---|---|---|---|", *combined, ""] if changed else []),
        "## Every grid point (in-sample; median / mean over recordings, m)", "",
        "| knob | value | " + " | ".join(f"{ds} {LABEL[METRIC[ds]]}" for ds in names)
        + (" | pyshoe-vicon pyshoe-style median" if "pyshoe-style" in med else "")
        + "".join(f" | score ({sc}), all datasets" for sc in scorings) + " |",
        "|---|---|" + "---|" * (len(names) + ("pyshoe-style" in med) + len(scorings)),
        *every_lines, "",
        *(["## Failed runs (scored as infinitely bad)", "", *failures, ""] if failures else []),
    ])
    write(Path(args.out), text)
    print(text)
    print(json.dumps({"changed": {k: v[0] for k, v in changed.items()}}))


if __name__ == "__main__":
    main()
