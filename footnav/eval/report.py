"""The comparison's outputs: ``metrics.json`` and one self-contained ``report.html``.

The HTML has no external assets: styles are inline and every figure is an
``<img src="data:image/png;base64,...">`` tagged ``data-figure="<kind>"``
(``summary``, ``steps``, ``error``, ``gait``, ``biases``, ``covariance``) and
``data-recording="<name>"``, so it opens offline and tests can find each figure.

:func:`write_outputs` builds both files in a temporary folder beside the target
(each written with :func:`footnav.outputs.atomic_output`) and moves them into place
only when everything succeeded; existing files are kept unless ``force``.
"""

from __future__ import annotations

import base64
import contextlib
import datetime as _dt
import html
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from footnav.errors import FootnavError
from footnav.eval import figures as F
from footnav.eval.compare import Comparison, median_metric, pairwise, verdict
from footnav.outputs import atomic_output, check_writable

OUTPUT_FILES = ("metrics.json", "report.html")

# (key, column title, format)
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
    ("runtime_s", "runtime [s]", "{:.2f}"),
)

_CSS = """
body{font-family:Georgia,'DejaVu Serif',serif;max-width:1300px;margin:24px auto;padding:0 16px;color:#111}
h1{font-size:22px;margin-bottom:4px} h2{font-size:18px;border-bottom:1px solid #999;margin-top:32px}
.meta{color:#555;font-size:13px} .verdict{font-size:16px;background:#f3f3f3;padding:10px 14px;border-left:4px solid #444}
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
            "estimators": {r.estimator: r.to_dict() for r in comp.runs if r.recording == name},
        }
    pairs = [p for a in comp.estimators for b in comp.estimators if a != b
             and (p := pairwise(comp, a, b)) is not None]
    return {
        "footnav_version": version,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "estimators": comp.estimators,
        "recordings": recs,
        "median_ate_m": {e: median_metric(comp, e) for e in comp.estimators},
        "pairwise_ate": pairs,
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


def _table(comp: Comparison) -> str:
    head = "".join(f"<th>{html.escape(t)}</th>" for _, t, _ in TABLE_COLUMNS)
    rows = []
    for rname in comp.recordings:
        for est in comp.estimators:
            run = comp.run(rname, est)
            if run is None:
                continue
            cells = f'<td class="l">{html.escape(rname)}</td><td class="l">{html.escape(est)}</td>'
            if run.status != "ok":
                cells += f'<td class="l {"fail" if run.status == "failed" else "note"}" colspan="{len(TABLE_COLUMNS)}">' \
                         f"{html.escape(run.status)}: {html.escape(run.note)}</td>"
            else:
                cells += "".join(f"<td>{_fmt(run.metrics.get(k), f)}</td>" for k, _, f in TABLE_COLUMNS)
            rows.append(f"<tr>{cells}</tr>")
    return (f'<table><tr><th class="l">recording</th><th class="l">estimator</th>{head}</tr>'
            + "".join(rows) + "</table>")


def _pairwise_table(comp: Comparison) -> str:
    """Each estimator against each other: ATE wins, median per-recording gain with its
    95 % bootstrap interval, and the sign test."""
    rows = []
    for i, a in enumerate(comp.estimators):
        for b in comp.estimators[i + 1:]:
            p = pairwise(comp, a, b)
            if p is not None:
                rows.append(f'<tr><td class="l">{html.escape(a)} vs {html.escape(b)}</td>'
                            f"<td>{p['wins']}/{p['n']}</td><td>{p['median_gain_pct']:+.1f}</td>"
                            f"<td>{p['gain_interval_pct'][0]:+.1f} to {p['gain_interval_pct'][1]:+.1f}</td>"
                            f"<td>{p['sign_test_p']:.2g}</td></tr>")
    if not rows:
        return ""
    return ('<table><tr><th class="l">pair (a vs b)</th><th>a better (ATE)</th>'
            '<th>median gain of a [%]</th><th>95 % interval [%]</th><th>sign test p</th></tr>'
            + "".join(rows) + "</table>")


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
    "gait": "Gait phases: gyro magnitude and each estimator's zero-velocity detector statistic; shaded "
            "spans are detected stances (grey band on top: truth stance labels).",
    "biases": "Estimated accelerometer and gyro biases per sensor, with ±1σ bands where reported.",
    "covariance": "Smoother position marginals at stances, drawn as 2σ ellipses.",
}


def report_html(comp: Comparison) -> str:
    """The whole report as one HTML string."""
    names = comp.estimators
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>footnav comparison: {html.escape(', '.join(comp.recordings))}</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>footnav: estimator comparison</h1>",
        f"<p class='meta'>{len(comp.recordings)} recording(s), estimators: {html.escape(', '.join(names))}; "
        f"created {now}.</p>",
        f"<p class='verdict' id='verdict'>{html.escape(verdict(comp))}</p>",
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
    parts.append("<h2>Metrics</h2>" + _table(comp))
    parts.append(_pairwise_table(comp))
    parts.append("<p class='note'>ATE: horizontal RMSE after the least-squares yaw + translation alignment, "
                 "against truth positions, else measured footprints. pyshoe error: the pyshoe authors' "
                 "evaluation (first-0.8 m heading alignment, mean of per-sample RMS of x and y errors). "
                 "End error: loop closure for closed walks, else the aligned last position against the "
                 "truth's, in % of the distance walked.</p>")
    summary = F.summary_plot(comp)
    if summary is not None:
        parts.append(_img(summary, "summary", "all", "ATE per recording and estimator."))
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
        makers = (("steps", F.step_plot), ("error", F.error_time_plot), ("gait", F.gait_phase_plot),
                  ("biases", F.bias_plot), ("covariance", F.covariance_plot))
        for kind, make in makers:
            fig = make(rec, runs, names)
            if fig is None:
                parts.append(f"<p class='note' data-missing='{kind}'>{kind}: nothing to show "
                             f"({_why_missing(kind)}).</p>")
            else:
                parts.append(_img(fig, kind, rname, _CAPTIONS[kind]))
    parts.append("</body></html>")
    return "\n".join(parts)


def _why_missing(kind: str) -> str:
    return {"error": "the recording has no position or footprint truth",
            "biases": "no estimator reported bias estimates",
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
    return out


def _public(path: Path, mode: int) -> None:
    """Give a temporary file/folder the permissions a normal file would get (umask)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, mode & ~umask)


def write_outputs(comp: Comparison, out_dir: str | Path, force: bool = False) -> list[Path]:
    """Write ``metrics.json`` and ``report.html`` into ``out_dir`` (created when
    missing); refuses to replace existing files unless ``force``."""
    out_dir = Path(out_dir)
    targets = [out_dir / f for f in OUTPUT_FILES]
    if out_dir.exists():
        if not out_dir.is_dir():
            raise FootnavError(f"{out_dir}: exists and is not a folder")
        for t in targets:
            check_writable(t, force)
    parent = out_dir.parent if str(out_dir.parent) else Path(".")
    if not parent.exists():
        raise FootnavError(f"{out_dir}: folder {parent} does not exist")
    doc = _clean(metrics_document(comp))
    page = report_html(comp)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        with atomic_output(tmp / "metrics.json") as fh:
            json.dump(doc, fh, indent=2, allow_nan=False)
            fh.write("\n")
        with atomic_output(tmp / "report.html") as fh:
            fh.write(page)
        _public(tmp, 0o777)
        for name in OUTPUT_FILES:
            _public(tmp / name, 0o666)
        if not out_dir.exists():
            with contextlib.suppress(OSError):
                os.rename(tmp, out_dir)  # whole folder in one step
        if tmp.exists():
            out_dir.mkdir(exist_ok=True)
            for name in OUTPUT_FILES:
                check_writable(out_dir / name, force)
                os.replace(tmp / name, out_dir / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return targets


__all__ = ["write_outputs", "report_html", "metrics_document", "expected_figures", "OUTPUT_FILES", "TABLE_COLUMNS"]
