"""Batch runs: every recording of a folder through every estimator, on Dask.

What ``footnav bench`` does. The work is a list of :class:`BenchTask` (one recording
path × one estimator with its full settings); each runs on a Dask worker, which
loads the recording itself (tasks carry paths, never arrays), runs the estimator,
evaluates it with :func:`footnav.eval.metrics.evaluate` and writes one result file
``<out>/tasks/<key>.json`` atomically. Each task is :func:`footnav.pipeline.run_one`
(the runner ``compare`` and tuning use: an IMU array is fused the same way). The key
is a hash of the recording's absolute path and content (size, mtime, SHA-256), the
reader format and options, the estimator name, its complete settings
(:meth:`Algorithm.get_params`), the fusion and the footnav version, so a second run
into the same folder skips every finished task and changing any of those (a
replaced recording, a setting, a default) runs it anew. A task file that is not a
record of its task (damaged, ``[]``) is a miss, with a note. ``results.csv`` (one row per task) and
``summary.md`` (median and interquartile range per estimator per dataset) are then
assembled from the task files.

A task whose estimator fails on the data (a :class:`~footnav.errors.FootnavError`)
is a result too (``status`` ``error`` with the message) and is not retried; an
unexpected exception (a bug) is reported but not stored, so the next run retries it.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import socket
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from footnav.errors import ConfigError, DataError, FootnavError
from footnav.eval.statistics import gain_text, lower_first
from footnav.outputs import atomic_output

TASKS_DIR = "tasks"
MANIFEST = "bench.json"
SUMMARY_METRICS = ("pyshoe_m", "ate_m", "end_error_m", "end_error_pct", "footprint_rmse_m",
                   "step_count_error", "runtime_s")
CSV_FIRST = ("dataset", "recording", "estimator", "status", "runtime_s", "n_samples", "error", "path", "key")


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default, separators=(",", ":"))


@dataclass(frozen=True)
class BenchTask:
    """One unit of work. ``settings`` are the overrides of the run spec;
    ``params`` the estimator's complete resulting parameters and ``source`` the
    recording's fingerprint (:func:`fingerprint`), both part of the key; ``spec``
    the :class:`~footnav.pipeline.RunSpec` the worker runs."""

    path: str
    estimator: str
    dataset: str
    key: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    params: Mapping[str, Any] = field(default_factory=dict)
    format: str | None = None
    spec: Any = None
    source: Mapping[str, Any] = field(default_factory=dict)
    anchor_every: int | None = None

    @property
    def recording(self) -> str:
        return Path(self.path).stem


def fingerprint(path: str | Path) -> dict[str, Any]:
    """What identifies a recording's content: size, modification time (ns) and the
    SHA-256 of its bytes (a file replaced at the same path, or repaired, is a new
    recording); ``{"missing": true}`` when it cannot be read (the task then fails
    with the reader's error)."""
    path = Path(path)
    try:
        st = path.stat()
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return {"missing": True}
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": h.hexdigest()}


def task_key(path: str | Path, estimator: str, params: Mapping[str, Any], *, source: Mapping[str, Any] | None = None,
             fmt: str | None = None, fusion: str | None = None, version: str | None = None) -> str:
    """16 hex digits of SHA-256 over the absolute path, the recording's
    :func:`fingerprint` (``source``), the reader format and options (``fmt``), the
    estimator, its full settings, the fusion and the footnav version (default: this
    one): changing any of them runs the task anew."""
    if version is None:
        from footnav import __version__ as version
    text = canonical_json({"path": str(Path(path).resolve()), "estimator": estimator, "params": params,
                           "source": dict(source or {}), "format": fmt, "fusion": fusion, "footnav": version})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def find_recordings(folder: str | Path, pattern: str = "*", fmt: str | None = None) -> tuple[list[Path], list[str]]:
    """Recording files in ``folder`` matching ``pattern`` (a glob; ``**`` recurses),
    sorted; files no reader recognises are skipped with a note."""
    from footnav.data.native import TRAJECTORY_FORMAT, native_kind
    from footnav.data.readers import detect_format

    folder = Path(folder)
    if not folder.is_dir():
        raise DataError("not a folder", path=folder)
    found, skipped = [], []
    for p in sorted(folder.glob(pattern)):
        if not p.is_file() or p.name.startswith("."):
            continue
        if p.suffix.lower() in (".h5", ".hdf5") and native_kind(p) == TRAJECTORY_FORMAT:
            skipped.append(p.name)  # an estimate footnav wrote, not a recording
            continue
        if fmt is None:
            try:
                detect_format(p)
            except DataError:
                skipped.append(p.name)
                continue
        found.append(p.resolve())
    if not found:
        raise DataError(f"no recordings matching {pattern!r}", path=folder)
    notes = []
    if skipped:
        shown = ", ".join(skipped[:3]) + (", ..." if len(skipped) > 3 else "")
        notes.append(f"skipped {len(skipped)} file(s) that are no recording a reader recognises ({shown})")
    return found, notes


def plan_tasks(paths: Iterable[str | Path], estimators: Iterable[Any],
               settings: Mapping[str, Mapping[str, Any]] | None = None,
               fmt: str | None = None, anchor_every: int | None = None) -> tuple[list[BenchTask], list[str]]:
    """Tasks for every path × estimator; estimators not available in this build are
    left out with a note. ``estimators``: registry names (with ``settings``:
    estimator name → overrides) or :class:`~footnav.pipeline.RunSpec`. Bad settings
    fail here, before any work. ``anchor_every``: every K-th footprint as an anchor
    (:mod:`footnav.eval.constrained`; part of the key)."""
    from footnav.errors import EstimatorUnavailable
    from footnav.pipeline import RunSpec

    settings = settings or {}
    specs, notes, params_of = [], [], {}
    for item in estimators:
        spec = item if isinstance(item, RunSpec) else RunSpec(item, settings=dict(settings.get(item, {})))
        try:
            est = spec.build()
        except EstimatorUnavailable as exc:
            notes.append(f"skipped estimator {spec.name!r}: {exc}")
            continue
        specs.append(spec)
        params_of[spec.name] = json.loads(canonical_json(est.get_params()))
        if anchor_every:
            params_of[spec.name]["anchor_every"] = int(anchor_every)
    tasks = []
    for path in paths:
        path = Path(path).resolve()
        source = fingerprint(path)
        for spec in specs:
            params = params_of[spec.name]
            tasks.append(BenchTask(path=str(path), estimator=spec.name, dataset=path.parent.name,
                                   key=task_key(path, spec.name, params, source=source, fmt=fmt, fusion=spec.fusion),
                                   settings=dict(spec.settings), params=params, format=fmt, spec=spec,
                                   source=source, anchor_every=anchor_every))
    return tasks, notes


def task_file(tasks_dir: str | Path, task: BenchTask) -> Path:
    return Path(tasks_dir) / f"{task.key}.json"


#: warm-ups done in this process (:func:`footnav.eval.timing.warm_up`), by estimator setting
_WARMED: dict[str, dict[str, Any]] = {}


def run_task(task: BenchTask, tasks_dir: str | Path) -> dict[str, Any]:
    """Run one task (on a worker): load, :func:`footnav.pipeline.run_one`,
    evaluate, store. Returns the record.

    ``runtime_s`` is measured after a warm-up: the first task of an estimator
    setting on a worker first runs it on the recording's first seconds
    (:func:`footnav.eval.timing.warm_up`) and keeps those timings, compile time
    included, in the record's ``warmup``."""
    from footnav import __version__
    from footnav.data.readers import load_recording
    from footnav.eval.metrics import evaluate
    from footnav.pipeline import RunSpec, run_one

    record: dict[str, Any] = {
        "key": task.key, "path": task.path, "dataset": task.dataset, "recording": task.recording,
        "estimator": task.estimator, "settings": dict(task.settings), "params": dict(task.params),
        "source": dict(task.source), "format": task.format, "footnav_version": __version__,
        "worker": socket.gethostname(), "status": "ok", "error": None, "runtime_s": None, "metrics": {},
        "notes": [],
    }
    store = True
    try:
        rec = load_recording(task.path, format=task.format)
        spec = task.spec if task.spec is not None else RunSpec(task.estimator, settings=dict(task.settings))
        warm_key = canonical_json({"estimator": task.estimator, "params": task.params})
        if warm_key not in _WARMED:  # once per worker process and estimator setting
            from footnav.eval.timing import warm_up

            _WARMED[warm_key] = warm_up(lambda r: run_one(spec, r), rec)
            record["warmup"] = _WARMED[warm_key]
        used, cnote = None, ""
        if task.anchor_every:
            from footnav.eval.constrained import anchored_spec

            spec, used, cnote = anchored_spec(spec, rec, task.anchor_every)
        run = run_one(spec, rec)
        record["runtime_s"] = run.runtime_s
        record["notes"] = run.notes + ([cnote] if cnote else [])
        record["metrics"] = evaluate(run.trajectory, run.input)
        from footnav.eval.constrained import anchored_metrics

        record["metrics"].update(anchored_metrics(run.trajectory, run.input, used, spec))
    except FootnavError as exc:
        record.update(status="error", error=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # a bug: report, do not store, so a rerun retries it
        record.update(status="error", error=f"unexpected {type(exc).__name__}: {exc} "
                      f"({traceback.extract_tb(exc.__traceback__)[-1].filename.split('/')[-1]})")
        store = False
    if store:
        with atomic_output(task_file(tasks_dir, task), force=True) as fh:
            fh.write(json.dumps(record, default=_json_default, indent=1))
    return record


#: what a stored task record must hold to be reused (name → accepted types)
_RECORD_FIELDS = {"key": str, "path": str, "dataset": str, "recording": str, "estimator": str, "status": str,
                  "metrics": dict}


def load_result(tasks_dir: str | Path, task: BenchTask, notes: list[str] | None = None) -> dict[str, Any] | None:
    """The stored record of ``task``, or None (the task runs again) when there is
    none, or the file is unreadable, not JSON, or not a record of this task (for
    example ``[]`` or ``{"status": "ok"}``): then a note naming the file is added
    to ``notes``."""
    p = task_file(tasks_dir, task)
    if not p.exists():
        return None
    why = None
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        why = f"unreadable ({type(exc).__name__})"
    else:
        if not isinstance(data, dict):
            why = f"holds a JSON {type(data).__name__}, not a task record"
        else:
            missing = [k for k, t in _RECORD_FIELDS.items() if not isinstance(data.get(k), t)]
            if missing:
                why = f"lacks {', '.join(missing)}"
            elif data["key"] != task.key:
                why = f"is the record of task {data['key']}"
            elif data["status"] not in ("ok", "error") or (data["status"] == "error" and not data.get("error")):
                why = f"has status {data['status']!r}"
    if why is not None:
        if notes is not None:
            notes.append(f"{p}: {why}; ran the task again")
        return None
    return data


# ------------------------------------------------------------------ assembling
def flatten(record: Mapping[str, Any]) -> dict[str, Any]:
    """One CSV row: identification columns, then the metrics."""
    row = {k: record.get(k) for k in CSV_FIRST}
    row["n_samples"] = record.get("metrics", {}).get("n_samples")
    if isinstance(record.get("warmup"), dict):
        row["warmup_compile_s"] = record["warmup"].get("compile_s")
    for k, v in record.get("metrics", {}).items():
        if k not in row:
            row[k] = v
    return row


def results_csv_text(records: list[Mapping[str, Any]]) -> str:
    rows = [flatten(r) for r in records]
    columns = list(CSV_FIRST)
    for row in rows:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: _csv_value(row.get(k)) for k in columns})
    return buf.getvalue()


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return v


def spread(values: Iterable[float | None]) -> tuple[float, float, float, int] | None:
    """(median, 25th, 75th percentile, count) of the finite values, None if none."""
    vals = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if vals.size == 0:
        return None
    q25, med, q75 = np.percentile(vals, [25, 50, 75])
    return float(med), float(q25), float(q75), int(vals.size)


def _metric_value(record, metric):
    if metric == "runtime_s":
        return record.get("runtime_s")
    v = record.get("metrics", {}).get(metric)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


#: the errors a bench's pairwise table compares estimators on (those that every
#: estimator has on some recording of the dataset)
PAIRWISE_METRICS = ("pyshoe_m", "ate_m", "footprint_rmse_m", "end_error_m")


def _pairwise_lines(records: list[Mapping[str, Any]]) -> list[str]:
    """Markdown lines: each estimator against each other on each of the dataset's
    :data:`PAIRWISE_METRICS`, recording by recording, the lower one first and every
    gain worded "A is X % lower than B" (X = median over recordings of (B - A)/B;
    :func:`footnav.eval.statistics.lower_first`); none for a single estimator."""
    ests = sorted({r["estimator"] for r in records})
    ok = [r for r in records if r["status"] == "ok"]
    metrics = [m for m in PAIRWISE_METRICS
               if all(any(r["estimator"] == e and _metric_value(r, m) is not None for r in ok) for e in ests)]
    if len(ests) < 2 or not metrics:
        return []
    recs = sorted({r["recording"] for r in ok})
    lines = ["", "Pairwise, recording by recording: \"A is X % lower than B\" with X the median over recordings "
             "of (B - A)/B, its 95 % bootstrap interval, on how many recordings A is lower, and the sign test.", "",
             "| metric | A is X % lower than B | A lower on | 95 % interval of X [%] | sign test p |",
             "|---|---|---|---|---|"]
    seen = []
    for metric in metrics:
        by = {(r["recording"], r["estimator"]): _metric_value(r, metric) for r in ok}
        if by in seen:  # the same numbers under another name
            continue
        seen.append(by)
        ranked = sorted(ests, key=lambda e: spread(by.get((n, e)) for n in recs)[0])
        for i, a in enumerate(ranked):
            for b in ranked[i + 1:]:
                p = lower_first(a, [by.get((n, a)) for n in recs], b, [by.get((n, b)) for n in recs])
                if p is not None:
                    lo, hi = p["gain_interval_pct"]
                    lines.append(f"| {metric} | {gain_text(p)} | {p['wins']}/{p['n']} | "
                                 f"{lo:+.1f} to {hi:+.1f} | {p['sign_test_p']:.2g} |")
    return lines


def summary_markdown(records: list[Mapping[str, Any]], notes: Iterable[str] = (),
                     metrics: Iterable[str] = SUMMARY_METRICS) -> str:
    """Markdown table per dataset: per estimator, ``median [p25, p75]`` of each metric
    over its recordings (n = finite values), failures counted; then each pair of
    estimators compared recording by recording (:func:`_pairwise_lines`)."""
    lines = ["# footnav bench", ""]
    metrics = [m for m in metrics if any(_metric_value(r, m) is not None for r in records)]
    for dataset in sorted({r["dataset"] for r in records}):
        rs = [r for r in records if r["dataset"] == dataset]
        lines += [f"## {dataset}", "", "median [25th, 75th percentile] over recordings (n)", ""]
        lines.append("| estimator | ok/tasks | " + " | ".join(metrics) + " |")
        lines.append("|---" * (len(metrics) + 2) + "|")
        for est in sorted({r["estimator"] for r in rs}):
            er = [r for r in rs if r["estimator"] == est]
            ok = [r for r in er if r["status"] == "ok"]
            cells = []
            for m in metrics:
                s = spread(_metric_value(r, m) for r in ok)
                cells.append("–" if s is None else f"{s[0]:.3g} [{s[1]:.3g}, {s[2]:.3g}] ({s[3]})")
            lines.append(f"| {est} | {len(ok)}/{len(er)} | " + " | ".join(cells) + " |")
        warm = {}
        for r in rs:
            if isinstance(r.get("warmup"), dict) and r["warmup"].get("compile_s") is not None:
                warm.setdefault(r["estimator"], []).append(r["warmup"]["compile_s"])
        if warm:
            lines += ["", "runtime_s is measured after a warm-up on each worker; the warm-up's compilation "
                      "and import time, per worker: " + "; ".join(
                          f"{e} {', '.join(f'{v:.2f}' for v in vs)} s" for e, vs in sorted(warm.items()))]
        lines += _pairwise_lines(rs)
        failures = [r for r in rs if r["status"] != "ok"]
        if failures:
            lines += ["", "Failures:", ""]
            lines += [f"- {r['recording']} × {r['estimator']}: {r['error']}" for r in failures]
        lines.append("")
    notes = list(notes)
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    return "\n".join(lines)


# ---------------------------------------------------------------------- running
@dataclass
class BenchReport:
    """What a bench run did: records of every planned task, how many ran now."""

    records: list[dict[str, Any]]
    ran: int
    reused: int
    notes: list[str]
    outputs: list[Path]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["outputs"] = [str(p) for p in self.outputs]
        return d


def _check_reachable(address: str) -> None:
    """Fail fast (instead of Dask's connect timeout) when nothing listens at a
    ``tcp://host:port`` scheduler address."""
    if "://" not in address:  # Dask reads a bare host:port as tcp
        address = "tcp://" + address
    if not address.startswith("tcp://"):
        return
    host, _, port = address[len("tcp://"):].rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"--scheduler {address!r}: expected a Dask scheduler address such as tcp://host:8786")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=5):
            pass
    except (OSError, ValueError) as exc:
        raise FootnavError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


#: local worker processes per core at most: each holds a recording and a solver, and
#: more than a few per core only thrash memory
MAX_WORKERS_PER_CORE = 4


def check_workers(workers: int) -> None:
    """:class:`ConfigError` unless 1 <= ``workers`` <= :data:`MAX_WORKERS_PER_CORE` × cores."""
    most = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if not 1 <= workers <= most:
        raise ConfigError(f"--workers must be between 1 and {most} ({MAX_WORKERS_PER_CORE} per core here), got {workers}")


@contextlib.contextmanager
def dask_client(workers: int = 2, scheduler: str | None = None):
    """A Dask client: to ``scheduler`` when given, else to a fresh LocalCluster of
    ``workers`` single-threaded worker processes (closed afterwards)."""
    from distributed import Client, LocalCluster

    if scheduler:
        _check_reachable(scheduler)
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, TimeoutError) as exc:
            raise FootnavError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        except ValueError as exc:  # Dask's own address parsing: an unknown scheme
            raise ConfigError(f"--scheduler {scheduler!r}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    check_workers(workers)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def check_out_dir(out: str | Path, force: bool = False) -> Path:
    """Refuse (without side effects) an ``out`` that is a file, or a folder holding
    files but no earlier bench run, unless ``force``: nothing there is overwritten."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FootnavError(f"{out}: exists and is not a folder")
    is_bench = (out / MANIFEST).exists() or (out / TASKS_DIR).is_dir()
    if out.is_dir() and any(out.iterdir()) and not is_bench and not force:
        raise FootnavError(f"{out}: folder is not empty and holds no earlier bench run; pass --force to use it")
    return out


def prepare_out_dir(out: str | Path, force: bool = False) -> Path:
    """:func:`check_out_dir`, then create ``out``/tasks."""
    out = check_out_dir(out, force)
    (out / TASKS_DIR).mkdir(parents=True, exist_ok=True)
    return out


def run_bench(tasks: list[BenchTask], out: str | Path, workers: int = 2, scheduler: str | None = None,
              notes: Iterable[str] = (), progress: bool = True, force: bool = False,
              ablation: Any = None) -> BenchReport:
    """Run the unfinished ``tasks`` on Dask and write results.csv and summary.md.

    ``force`` reruns finished tasks too. Outputs go to ``out`` (see
    :func:`prepare_out_dir`); results.csv/summary.md are an index of the task files
    and are rewritten by every run into the same bench folder. ``ablation``: an
    :class:`~footnav.eval.ablation.AblationPlan` whose variants are among the tasks;
    summary.md's tables then keep the defaults and end with the ablation table.
    """
    from tqdm import tqdm

    out = prepare_out_dir(out, force)
    tasks_dir = out / TASKS_DIR
    notes = list(notes)
    done: dict[str, dict[str, Any]] = {}
    todo = []
    for task in tasks:
        rec = None if force else load_result(tasks_dir, task, notes)
        if rec is not None:
            done[task.key] = rec
        else:
            todo.append(task)
    reused = len(done)
    with atomic_output(out / MANIFEST, force=True) as fh:
        json.dump({"tasks": len(tasks), "estimators": sorted({t.estimator for t in tasks}),
                   "datasets": sorted({t.dataset for t in tasks})}, fh, indent=1)
    unstored = []
    if todo:
        from distributed import as_completed

        with dask_client(workers, scheduler) as client:
            futures = [client.submit(run_task, t, str(tasks_dir), key=f"footnav-bench-{t.key}", pure=False)
                       for t in todo]
            bar = tqdm(total=len(futures), desc="bench", unit="task", disable=not progress, file=None)
            for fut in as_completed(futures):
                rec = fut.result()
                done[rec["key"]] = rec
                if rec["status"] != "ok" and rec["error"].startswith("unexpected"):
                    unstored.append(rec["key"])
                bar.update(1)
            bar.close()
    records = [done[t.key] for t in tasks]
    for r in records:  # what the runner did to the input (an IMU array fused, ...)
        extra = r.get("notes")
        notes += [n for n in (extra if isinstance(extra, list) else []) if isinstance(n, str) and n not in notes]
    if unstored:
        notes.append(f"{len(unstored)} task(s) failed unexpectedly and will be retried by the next run")
    outputs = [out / "results.csv", out / "summary.md"]
    with atomic_output(outputs[0], force=True) as fh:
        fh.write(results_csv_text(records))
    with atomic_output(outputs[1], force=True) as fh:
        if ablation is None:
            fh.write(summary_markdown(records, notes))
        else:
            from footnav.eval.ablation import bench_ablation_markdown

            ablated = {v.name for v in ablation.ablated}
            fh.write(summary_markdown([r for r in records if r["estimator"] not in ablated], notes)
                     + "\n## Ablation\n\n" + bench_ablation_markdown(records, ablation))
    return BenchReport(records=records, ran=len(todo), reused=reused, notes=notes, outputs=outputs)


__all__ = ["BenchReport", "BenchTask", "check_out_dir", "dask_client", "find_recordings", "fingerprint", "load_result",
           "plan_tasks", "prepare_out_dir",
           "results_csv_text", "run_bench", "run_task", "spread", "summary_markdown", "task_key"]
