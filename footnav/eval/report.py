"""The comparison's outputs: ``metrics.json`` and one self-contained ``report.html``.

The HTML has no external assets: styles are inline and every figure is an
``<img src="data:image/png;base64,...">`` tagged ``data-figure="<kind>"``
(``summary``, ``steps``, ``error``, ``gait``, ``biases``, ``covariance``, ``array``) and
``data-recording="<name>"``, so it opens offline and tests can find each figure.

Layout: the verdict (:func:`footnav.eval.compare.verdict_parts`, one paragraph per
kind of truth); per kind of truth a metrics table, the medians with each
estimator's kind (filter or smoother) and the pair table ("A is X % lower than
B"), so trajectory errors and footprint errors never share a table or a median;
the warm-up table (runtimes exclude compilation); then per recording its figures
and, for an IMU array, the per-unit table (weights, noise scales, mean biases
against the truth).

:func:`write_outputs` builds both files in a temporary folder beside the target
(each written with :func:`footnav.outputs.atomic_output`) and moves them into place
only when everything succeeded; existing files are kept unless ``force``.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from footnav.eval import figures as F
from footnav.eval.compare import (METRIC_LABELS, PRIMARY_METRICS, Comparison, by_truth, median_metric, pairwise,
                                  truth_kind, verdict, verdict_parts)
from footnav.eval.statistics import gain_text
from footnav.outputs import atomic_output, check_folder, check_writable

OUTPUT_FILES = ("metrics.json", "report.html")

# (key, column title, format); a table shows only the columns some run has a value for
TABLE_COLUMNS = (
    ("ate_m", "ATE [m]", "{:.3f}"),
    ("pyshoe_m", "pyshoe err. [m]", "{:.3f}"),
    ("footprint_rmse_m", "footprint RMSE [m]", "{:.3f}"),
    ("rpe_5m_m", "rel. err. /5 m [m]", "{:.3f}"),
    ("end_error_m", "end err. [m]", "{:.3f}"),
    ("end_error_pct", "end err. [%]", "{:.2f}"),
    ("distance_m", "distance [m]", "{:.1f}"),
    ("steps", "steps", "{:d}"),
    ("steps_true", "true steps", "{:d}"),
    ("heading_drift_deg_per_min", "heading drift [°/min]", "{:+.2f}"),
    ("runtime_s", "runtime after warm-up [s]", "{:.2f}"),
)
#: the metrics table per kind of truth: a recording's runs go to the table of its truth kind
TRUTH_TITLES = {"trajectory": "Trajectory errors (against dense truth positions)",
                "footprints": "Footprint errors (against measured footprints)",
                None: "Recordings without position or footprint truth"}

_CSS = """
body{font-family:Georgia,'DejaVu Serif',serif;max-width:1300px;margin:24px auto;padding:0 16px;color:#111}
h1{font-size:22px;margin-bottom:4px} h2{font-size:18px;border-bottom:1px solid #999;margin-top:32px}
.meta{color:#555;font-size:13px} .verdict{font-size:16px;background:#f3f3f3;padding:2px 14px;border-left:4px solid #444}
table{border-collapse:collapse;font-size:13px;margin:10px 0} th,td{border:1px solid #bbb;padding:3px 7px;text-align:right}
th{background:#eee} td.l,th.l{text-align:left} .fail{color:#a00} .note{color:#555;font-size:13px}
figure{margin:14px 0;display:inline-block;vertical-align:top} figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:13px;color:#333;max-width:900px}
"""


def metrics_document(comp: Comparison) -> dict[str, Any]:
    """The JSON document: per recording its source and per estimator the metrics."""
    from footnav import __version__ as version

    recs: dict[str, Any] = {}
    for name, rec in comp.recordings.items():
        recs[name] = {
            "source": rec.source.path,
            "format": rec.source.format,
            "licence": rec.source.licence,
            "attribution": rec.source.attribution,
            "n_samples": rec.primary.n_samples,
            "duration_s": rec.primary.duration_s,
            "truth": rec.truth.kinds if rec.truth is not None else [],
            "truth_kind": truth_kind(comp, name),
            "estimators": {r.estimator: r.to_dict() for r in comp.runs if r.recording == name},
        }
    pairs = [p for truth, key in PRIMARY_METRICS.items() for i, a in enumerate(comp.estimators)
             for b in comp.estimators[i + 1:] if (p := pairwise(by_truth(comp, truth), a, b, key)) is not None]
    return {
        "footnav_version": version,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "estimators": comp.estimators,
        "estimator_kinds": dict(comp.kinds),
        "recordings": recs,
        # per kind of truth, the median of its error over the recordings of that kind:
        # trajectory ATE and footprint RMSE are never pooled
        "medians": {key: {e: median_metric(by_truth(comp, truth), e, key) for e in comp.estimators}
                    for truth, key in PRIMARY_METRICS.items()},
        "pairwise": pairs,
        # runtime_s of every run is measured after this warm-up; compile_s is the one-off cost
        "warmup": {e: dict(w) for e, w in comp.warmup.items()},
        "verdict": verdict(comp),
        "notes": comp.notes,
    }


def _clean(value: Any) -> Any:
    """NaN/inf → None so the JSON stays standard."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def _fmt(value: Any, fmt: str) -> str:
    if value is None:
        return "–"
    try:
        return fmt.format(int(value) if fmt == "{:d}" else value)
    except (TypeError, ValueError):
        return html.escape(str(value))


def _table(comp: Comparison, rnames: list[str]) -> str:
    runs = [r for n in rnames for r in comp.runs if r.recording == n]
    cols = [c for c in TABLE_COLUMNS if any(r.metrics.get(c[0]) is not None for r in runs)]
    head = "".join(f"<th>{html.escape(t)}</th>" for _, t, _ in cols)
    rows = []
    for rname in rnames:
        for est in comp.estimators:
            run = comp.run(rname, est)
            if run is None:
                continue
            cells = f'<td class="l">{html.escape(rname)}</td><td class="l">{html.escape(est)}</td>'
            if run.status != "ok":
                cells += f'<td class="l {"fail" if run.status == "failed" else "note"}" colspan="{max(len(cols), 1)}">' \
                         f"{html.escape(run.status)}: {html.escape(run.note)}</td>"
            else:
                cells += "".join(f"<td>{_fmt(run.metrics.get(k), f)}</td>" for k, _, f in cols)
            rows.append(f"<tr>{cells}</tr>")
    return (f'<table><tr><th class="l">recording</th><th class="l">estimator</th>{head}</tr>'
            + "".join(rows) + "</table>")


def _medians_table(comp: Comparison, key: str) -> str:
    """Per estimator: its kind, the median of ``key`` and over how many recordings."""
    rows = []
    for est in comp.estimators:
        vals = [r.metrics.get(key) for r in comp.runs if r.estimator == est and r.status == "ok"]
        vals = [v for v in vals if v is not None]
        if vals:
            rows.append(f'<tr><td class="l">{html.escape(est)}</td>'
                        f'<td class="l">{html.escape(comp.kinds.get(est) or "?")}</td>'
                        f"<td>{median_metric(comp, est, key):.3f}</td><td>{len(vals)}</td></tr>")
    if not rows:
        return ""
    return (f'<table data-medians="{key}"><tr><th class="l">estimator</th><th class="l">kind</th>'
            f"<th>median {html.escape(METRIC_LABELS.get(key, key))} [m]</th><th>recordings</th></tr>"
            + "".join(rows) + "</table>")


def _pairwise_table(comp: Comparison, key: str = "ate_m") -> str:
    """Each estimator against each other on ``key``, the lower one first: "A is X %
    lower than B" (X = median over recordings of (B - A)/B) with its 95 % bootstrap
    interval, on how many recordings A is lower, and the sign test."""
    rows = []
    for i, a in enumerate(comp.estimators):
        for b in comp.estimators[i + 1:]:
            p = pairwise(comp, a, b, key)
            if p is not None:
                lo, hi = p["gain_interval_pct"]
                one = p["n"] < 2  # no interval or test from a single recording
                rows.append(f'<tr><td class="l">{html.escape(gain_text(p))}</td>'
                            f"<td>{p['wins']}/{p['n']}</td>"
                            f"<td>{'–' if one else f'{lo:+.1f} to {hi:+.1f}'}</td>"
                            f"<td>{'–' if one else format(p['sign_test_p'], '.2g')}</td></tr>")
    if not rows:
        return ""
    return (f'<table data-pairs="{key}"><tr><th class="l">{html.escape(METRIC_LABELS.get(key, key))}: '
            f"A is X % lower than B</th><th>A lower on</th><th>95 % interval of X [%]</th><th>sign test p</th></tr>"
            + "".join(rows) + "</table>")


def _warmup_table(comp: Comparison) -> str:
    """Per estimator the one-off warm-up (:mod:`footnav.eval.timing`), which the
    runtimes in the metrics tables exclude."""
    rows = []
    for est, w in comp.warmup.items():
        if w.get("warmup_error"):
            rows.append(f'<tr><td class="l">{html.escape(est)}</td><td class="l fail" colspan="3">warm-up failed, '
                        f"so its first runtime includes compilation: {html.escape(w['warmup_error'])}</td></tr>")
            continue
        rows.append(f'<tr><td class="l">{html.escape(est)}</td><td>{_fmt(w.get("warmup_s"), "{:.2f}")}</td>'
                    f'<td>{_fmt(w.get("compile_s"), "{:.2f}")}</td>'
                    f'<td class="l">first {w.get("warmup_samples")} samples of {html.escape(str(w.get("recording")))}'
                    f"</td></tr>")
    if not rows:
        return ""
    return ('<table data-table="warmup"><tr><th class="l">estimator</th><th>warm-up run [s]</th>'
            '<th>compilation etc. ≈ [s]</th><th class="l">warm-up on</th></tr>' + "".join(rows) + "</table>"
            "<p class='note'>Runtimes are wall-clock after this warm-up; compilation ≈ the warm-up run minus the "
            "same short run repeated warm.</p>")


def _img(fig, kind: str, recording: str, caption: str) -> str:
    data = base64.b64encode(F.png_bytes(fig)).decode("ascii")
    fig.clear()
    return (f'<figure><img data-figure="{kind}" data-recording="{html.escape(recording)}" '
            f'alt="{html.escape(kind)} figure of {html.escape(recording)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{caption}</figcaption></figure>")


_CAPTIONS = {
    "steps": "Step-plot: each estimator's path (line) and stance positions (dots), aligned to the truth "
             "by a rotation about the vertical plus a translation (least squares); truth in black.",
    "error": "Horizontal position error against time after the same alignment.",
    "gait": "Gait phases: gyro magnitude (grey: truth stance labels), the stances each estimator used "
            "(one strip per estimator; the graph's after its stance selection and rejection) and each "
            "zero-velocity detector statistic with its threshold.",
    "biases": "Estimated accelerometer and gyro biases per estimator and sensor, with ±1σ bands where "
              "reported and the true bias dashed where the recording has one; estimators without bias "
              "states have no panel.",
    "array": "IMU array: the weight and accel/gyro noise scale each estimator gave every unit.",
    "covariance": "Smoother position marginals at stances, drawn as 2σ ellipses.",
}


def report_html(comp: Comparison, gait_window: tuple[float, float] | None = None) -> str:
    """The whole report as one HTML string. ``gait_window``: (start, end) s from each
    recording's first sample for the gait-phase figure (default: the whole recording)."""
    names = comp.estimators
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>footnav comparison: {html.escape(', '.join(comp.recordings))}</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>footnav: estimator comparison</h1>",
        f"<p class='meta'>{len(comp.recordings)} recording(s), estimators: {html.escape(', '.join(names))}; "
        f"created {now}.</p>",
        "<div class='verdict' id='verdict'>" + "".join(f"<p>{html.escape(v)}</p>" for v in verdict_parts(comp))
        + "</div>",
    ]
    for note in comp.notes:
        parts.append(f"<p class='note'>{html.escape(note)}</p>")
    for run in comp.failed:
        parts.append(f"<p class='fail'>failed: {html.escape(run.note)}</p>")
    for rname in comp.recordings:
        warned = [r for r in comp.ok_runs(rname) if r.metrics.get("frame_warning")]
        if warned:
            parts.append(f"<p class='fail' data-warning='frame'>warning ({html.escape(rname)}; "
                         f"{html.escape(', '.join(r.estimator for r in warned))}): "
                         f"{html.escape(warned[0].metrics['frame_warning'])}</p>")
    parts.append("<h2>Metrics</h2>")
    groups: dict[str | None, list[str]] = {}
    for rname in comp.recordings:
        groups.setdefault(truth_kind(comp, rname), []).append(rname)
    for kind in ("trajectory", "footprints", None):
        if kind not in groups:
            continue
        parts.append(f"<h3 data-truth='{kind or 'none'}'>{html.escape(TRUTH_TITLES[kind])}</h3>")
        parts.append(_table(comp, groups[kind]))
        if kind is not None:
            sub = by_truth(comp, kind)
            parts.append(_medians_table(sub, PRIMARY_METRICS[kind]) + _pairwise_table(sub, PRIMARY_METRICS[kind]))
    parts.append("<p class='note'>ATE: horizontal RMSE against dense truth positions (motion capture, "
                 "simulation) after the least-squares yaw + translation alignment. Footprint RMSE: the same "
                 "against sparse measured footprints; the two are never pooled into one median. pyshoe error: "
                 "the pyshoe authors' evaluation (first-0.8 m heading alignment, mean of per-sample RMS of x "
                 "and y errors). End error: loop closure for closed walks, else the aligned last position "
                 "against the truth's, in % of the distance walked. Filters (estimate at a sample from the "
                 "samples up to it): " + html.escape(", ".join(e for e in names if comp.kinds.get(e) == "filter")
                                                    or "none") + "; smoothers (whole recording): "
                 + html.escape(", ".join(e for e in names if comp.kinds.get(e) == "smoother") or "none") + ".</p>")
    parts.append(_warmup_table(comp))
    summary = F.summary_plot(comp)
    if summary is not None:
        parts.append(_img(summary, "summary", "all", "Primary error per recording and estimator, one panel "
                          "per kind of truth."))
    for rname, rec in comp.recordings.items():
        runs = comp.ok_runs(rname)
        src = html.escape(rec.source.path or "(in memory)")
        lic = f"; licence: {html.escape(rec.source.licence)}" if rec.source.licence else ""
        att = f"; data: {html.escape(rec.source.attribution)}" if rec.source.attribution else ""
        parts.append(f"<h2>{html.escape(rname)}</h2><p class='meta'>{src}{att}{lic}; "
                     f"{rec.primary.n_samples} samples, {rec.primary.duration_s:.1f} s; truth: "
                     f"{html.escape(', '.join(rec.truth.kinds) if rec.truth else 'none')}</p>")
        if not runs:
            parts.append("<p class='note'>no estimator produced a trajectory for this recording.</p>")
            continue
        makers = (("steps", F.step_plot), ("error", F.error_time_plot),
                  ("gait", lambda r, rs, n: F.gait_phase_plot(r, rs, n, window=gait_window)),
                  ("biases", F.bias_plot), ("covariance", F.covariance_plot), ("array", F.array_plot))
        for kind, make in makers:
            if kind == "array" and len(rec.streams) < 2 and not any(F.array_values(r, "unit_weight")
                                                                    for r in runs):
                continue  # a single IMU: nothing to say about an array
            fig = make(rec, runs, names)
            if kind == "array":
                parts.append(_array_table(rec, runs))
            if fig is None:
                parts.append(f"<p class='note' data-missing='{kind}'>{kind}: nothing to show "
                             f"({_why_missing(kind)}).</p>")
            else:
                parts.append(_img(fig, kind, rname, _CAPTIONS[kind]))
    parts.append("</body></html>")
    return "\n".join(parts)


def _vec(v) -> str:
    return "–" if v is None else "[" + ", ".join(f"{x:+.4f}" for x in np.asarray(v, float).ravel()) + "]"


def _array_table(rec, runs) -> str:
    """Per estimator and unit: weight, noise scales, time-mean bias estimates and, where
    the recording has them, the true biases and the estimate's error."""
    rows = []
    for run in runs:
        weights, scales = F.array_values(run, "unit_weight"), F.array_values(run, "noise_scale")
        series = {(st, k): v for st, k, _, v, _ in F._bias_series(run)}
        streams = sorted(set(weights) | set(scales) | {st for st, _ in series})
        if len(streams) < 2 and not weights and not scales:
            continue
        for st in streams:
            cells = [f'<td class="l">{html.escape(run.estimator)}</td><td class="l">{html.escape(st)}</td>']
            for d, key in ((weights, "unit_weight"), (scales, "noise_scale")):
                comps = F._components(d[st], key) if st in d else []
                cells.append(f"<td>{html.escape(', '.join(f'{v:.3g}' + (f' ({lbl})' if lbl else '') for lbl, v in comps) or '–')}</td>")
            for kind, scale in (("accel_bias", 1.0), ("gyro_bias", np.degrees(1.0))):
                est = series.get((st, kind))
                est_mean = None if est is None else est.mean(axis=0) * scale
                tb = F.true_bias(rec, run, kind, st) if est is not None else None
                true_mean = None if tb is None else tb[1].mean(axis=0) * scale
                err = (None if est_mean is None or true_mean is None
                       else float(np.linalg.norm(est_mean - true_mean)))
                cells.append(f"<td>{_vec(est_mean)}</td><td>{_vec(true_mean)}</td><td>{_fmt(err, '{:.4f}')}</td>")
            rows.append("<tr>" + "".join(cells) + "</tr>")
    if not rows:
        return ""
    return ('<table data-table="array"><tr><th class="l">estimator</th><th class="l">unit</th><th>weight</th>'
            "<th>noise scale</th><th>accel bias, mean [m/s²]</th><th>true</th><th>|error|</th>"
            "<th>gyro bias, mean [deg/s]</th><th>true</th><th>|error|</th></tr>" + "".join(rows) + "</table>")


def _why_missing(kind: str) -> str:
    return {"error": "the recording has no position or footprint truth",
            "array": "no estimator reported per-unit weights or noise scales",
            "biases": "no estimator with bias states reported bias estimates",
            "covariance": "no estimator reported smoother covariances"}.get(kind, "no data")


def expected_figures(comp: Comparison) -> list[tuple[str, str]]:
    """(kind, recording) pairs the report contains as images (for checks)."""
    out = [("summary", "all")] if F.summary_plot(comp) is not None else []
    for rname, rec in comp.recordings.items():
        runs = comp.ok_runs(rname)
        if runs:
            out += [("steps", rname), ("gait", rname)]
            if F.error_time_plot(rec, runs, comp.estimators) is not None:
                out.append(("error", rname))
            if any(F._bias_series(r) for r in runs):
                out.append(("biases", rname))
            if any(F._covariances(r) is not None for r in runs):
                out.append(("covariance", rname))
            if any(F.array_values(r, k) for r in runs for k in ("unit_weight", "noise_scale")):
                out.append(("array", rname))
    return out


def _public(path: Path, mode: int) -> None:
    """Give a temporary file/folder the permissions a normal file would get (umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, mode & ~umask)


def write_outputs(comp: Comparison, out_dir: str | Path, force: bool = False,
                  gait_window: tuple[float, float] | None = None) -> list[Path]:
    """Write ``metrics.json`` and ``report.html`` into ``out_dir`` (created when
    missing); refuses to replace existing files unless ``force``. ``gait_window``:
    see :func:`report_html`."""
    out_dir = Path(out_dir)
    targets = [out_dir / f for f in OUTPUT_FILES]
    check_folder(out_dir, OUTPUT_FILES, force)
    doc = _clean(metrics_document(comp))
    page = report_html(comp, gait_window=gait_window)
    out_dir.mkdir(exist_ok=True)
    # staged inside the destination (a writable folder may sit in a read-only parent),
    # every file checked before the first is moved, so the folder is never half-updated
    tmp = Path(tempfile.mkdtemp(prefix=".footnav-report.", dir=out_dir))
    try:
        with atomic_output(tmp / "metrics.json") as fh:
            json.dump(doc, fh, indent=2, allow_nan=False)
            fh.write("\n")
        with atomic_output(tmp / "report.html") as fh:
            fh.write(page)
        for name in OUTPUT_FILES:
            _public(tmp / name, 0o666)
        for name in OUTPUT_FILES:
            check_writable(out_dir / name, force)
        for name in OUTPUT_FILES:
            os.replace(tmp / name, out_dir / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return targets


__all__ = ["write_outputs", "report_html", "metrics_document", "expected_figures", "OUTPUT_FILES",
           "TABLE_COLUMNS"]
