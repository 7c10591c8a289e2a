"""The comparison report's figures (matplotlib, no pyplot state).

Every function takes a recording and its runs (or the whole comparison) and returns
a :class:`matplotlib.figure.Figure`, or None when the runs carry nothing to show
(no truth, no bias estimates, no smoother covariance). :func:`png_bytes` renders a
figure.

Plan views are drawn as seen from above: for the z-down frames used here (NED and
the truth frames) that puts y (east) on the horizontal axis and x (north) on the
vertical one. Estimates are drawn in the truth frame after the same yaw +
translation alignment the ATE uses; without truth they are drawn as estimated.
Gyro rates and biases are shown in deg/s, accelerometer biases in m/s².
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from footnav.data.model import Recording, intervals
from footnav.eval.alignment import YawTransform, align_yaw_translation
from footnav.eval.compare import Comparison, Run
from footnav.eval.metrics import error_over_time, estimate_at_truth, preferred_label, stance_positions_at

_FIXED_COLOURS = {"pns": "C0", "ekf": "C1", "ekf-rts": "C2", "graph": "C3"}
_STYLE = {"font.size": 9, "axes.titlesize": 10, "axes.grid": True, "grid.alpha": 0.3}
ELLIPSE_SIGMA = 2.0


def colour(name: str, names: list[str] | None = None) -> str:
    if name in _FIXED_COLOURS:
        return _FIXED_COLOURS[name]
    k = (names or []).index(name) if names and name in names else abs(hash(name))
    return f"C{4 + k % 6}"


def _figure(width: float, height: float) -> Figure:
    import matplotlib

    matplotlib.rcParams.update(_STYLE)
    return Figure(figsize=(width, height), layout="constrained")


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _input(run: Run, rec: Recording) -> Recording:
    """The recording a run's estimator actually saw (fused arrays differ from ``rec``)."""
    return run.input if run.input is not None else rec


def alignment_to_truth(run: Run, rec: Recording) -> YawTransform | None:
    """The ATE alignment of a run's trajectory onto the truth frame (None without truth)."""
    rec = _input(run, rec)
    truth, traj = rec.truth, run.trajectory
    if truth is None or traj is None:
        return None
    if truth.position is not None:
        _, est, true = estimate_at_truth(traj, truth)
        return align_yaw_translation(est, true)
    if truth.footprints is not None and len(truth.footprints) >= 2:
        est = stance_positions_at(traj, truth.footprint_indices)
        return align_yaw_translation(est[:, :2], truth.footprints[:, :2])
    return None


def _plan(ax, xy: np.ndarray, **kw):
    """Plot (N, 2) x-y points as a top view (y right, x up)."""
    return ax.plot(xy[:, 1], xy[:, 0], **kw)


def _plan_axes(ax, has_truth: bool) -> None:
    frame = "truth frame" if has_truth else "NED"
    ax.set_xlabel(f"y [m] ({frame}{'' if has_truth else ', east'})")
    ax.set_ylabel(f"x [m] ({frame}{'' if has_truth else ', north'})")
    ax.set_aspect("equal", adjustable="datalim")


def _draw_truth(ax, rec: Recording) -> bool:
    truth = rec.truth
    drawn = False
    if truth is not None and truth.position is not None:
        fin = np.all(np.isfinite(truth.position), axis=1)
        _plan(ax, truth.position[fin, :2], color="k", lw=1.0, alpha=0.6, label="truth")
        drawn = True
    if truth is not None and truth.footprints is not None:
        ax.plot(truth.footprints[:, 1], truth.footprints[:, 0], "ks", mfc="none", ms=6, mew=1.2,
                label="measured footprints", zorder=5)
        drawn = True
    return drawn


def step_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure:
    """Overlaid step-plots: each estimate's path and stance positions (dots), truth."""
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot()
    has_truth = _draw_truth(ax, rec)
    for run in runs:
        T = alignment_to_truth(run, rec)
        pos = run.trajectory.position if T is None else T.apply(run.trajectory.position)
        steps = run.trajectory.step_positions()
        steps = steps if T is None or len(steps) == 0 else T.apply(steps)
        c = colour(run.estimator, names)
        _plan(ax, pos[:, :2], color=c, lw=0.7, alpha=0.8)
        if len(steps):
            ax.plot(steps[:, 1], steps[:, 0], "o", color=c, ms=3, label=f"{run.estimator} steps")
    start = rec.truth.footprints[0] if has_truth and rec.truth.footprints is not None else None
    if start is not None:
        ax.plot(start[1], start[0], "k*", ms=12, label="start")
    _plan_axes(ax, has_truth)
    ax.set_title(f"{rec.name}: step-plot" + (" (aligned to truth)" if has_truth else ""))
    ax.legend(loc="best", fontsize=8)
    return fig


def error_time_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure | None:
    """Horizontal error against time after alignment; None without truth."""
    curves = [(r, error_over_time(r.trajectory, _input(r, rec))) for r in runs]
    curves = [(r, c) for r, c in curves if c is not None]
    if not curves:
        return None
    fig = _figure(7.0, 3.2)
    ax = fig.add_subplot()
    t0 = rec.primary.t[0]
    sparse = curves[0][1][0].size < 200
    for run, (t, err) in curves:
        ax.plot(t - t0, err, "o-" if sparse else "-", ms=3, lw=1.0, color=colour(run.estimator, names),
                label=run.estimator)
    src = "footprints" if rec.truth.position is None else "truth positions"
    log = log_if_decades(ax, np.concatenate([c[1] for _, c in curves]), decades=2.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("horizontal error [m]" + (" (log)" if log else ""))
    ax.set_title(f"{rec.name}: error over time (against {src}, after alignment)")
    ax.legend(fontsize=8)
    return fig


def _shade(ax, t: np.ndarray, flags: np.ndarray, colour_: str, alpha: float, label: str | None) -> None:
    """Shade the spans where ``flags`` is set (one artist, however many spans)."""
    flags = np.asarray(flags, bool)
    if flags.size and flags.any():
        ax.fill_between(t, 0, 1, where=flags, step="post", color=colour_, alpha=alpha, lw=0, label=label,
                        transform=ax.get_xaxis_transform())


#: most points a gait-phase line is drawn with; longer windows are drawn as their
#: per-bin minimum-maximum envelope (looks the same, renders a 2-hour walk in a second)
GAIT_MAX_POINTS = 6000


def _line_or_envelope(ax, t: np.ndarray, y: np.ndarray, **kw) -> None:
    n = len(t)
    if n <= GAIT_MAX_POINTS:
        ax.plot(t, y, "-", **kw)
        return
    k = int(np.ceil(n / (GAIT_MAX_POINTS // 2)))
    m = n // k * k
    tb = t[:m].reshape(-1, k)[:, 0]
    yb = y[:m].reshape(-1, k)
    ax.fill_between(tb, np.nanmin(yb, axis=1), np.nanmax(yb, axis=1), color=kw.get("color", "k"), lw=0.4,
                    alpha=0.8)


def _window(t: np.ndarray, window: tuple[float, float] | None) -> slice:
    if window is None:
        return slice(0, len(t))
    a, b = np.searchsorted(t, [window[0], window[1]])
    return slice(int(a), max(int(b), int(a) + 2))


def gait_phase_plot(rec: Recording, runs: list[Run], names: list[str],
                    window: tuple[float, float] | None = None) -> Figure:
    """Gait phases over the whole recording, or over ``window`` = (start, end) in
    seconds from the recording's first sample: the gyro magnitude; one strip per
    estimator with the stances it used (the graph's after its stance selection and
    rejection), truth stance labels above them when present; each detector
    statistic (log axis when it spans decades) with its threshold."""
    s = rec.primary
    t0 = s.t[0]
    t = s.t - t0
    sl = _window(t, window)
    with_metric = [r for r in runs if "metric" in r.trajectory.extras
                   and len(r.trajectory.extras["metric"]) == r.trajectory.n_samples]
    truth = rec.truth
    label = preferred_label(truth) if truth is not None and truth.zero_velocity else None
    strips = [(f"truth ({label})", t, truth.zero_velocity[label], "0.3")] if label else []
    strips += [(r.estimator, r.trajectory.t - t0, r.trajectory.stance, colour(r.estimator, names)) for r in runs]
    rows = 2 + len(with_metric)
    fig = _figure(10.0, 1.2 + 1.5 * (rows - 1) + 0.25 * len(strips))
    ratios = [2.0, max(0.6, 0.3 * len(strips))] + [1.6] * len(with_metric)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False, height_ratios=ratios)[:, 0]
    ax = axes[0]
    _line_or_envelope(ax, t[sl], np.degrees(np.linalg.norm(s.gyro[sl], axis=1)), color="k", lw=0.6)
    ax.set_ylabel("|gyro| [deg/s]")
    if label:
        _shade(ax, t[sl], truth.zero_velocity[label][sl], "0.5", 0.25, f"truth stance ({label})")
        ax.legend(fontsize=7, loc="upper right")
    span = (t[sl][0], t[sl][-1])
    what = "whole recording" if window is None else f"{span[0]:.1f}-{span[1]:.1f} s"
    ax.set_title(f"{rec.name}: gait phases ({what})")
    ax = axes[1]
    for k, (name, tt, flags, c) in enumerate(strips):
        iv = intervals(np.asarray(flags, bool))
        if len(iv):
            starts, ends = tt[iv[:, 0]], tt[np.minimum(iv[:, 1], len(tt) - 1)]
            keep = (ends >= span[0]) & (starts <= span[1])
            ax.broken_barh(list(zip(starts[keep], (ends - starts)[keep])), (k - 0.4, 0.8), color=c, lw=0)
    ax.set_yticks(range(len(strips)), [n for n, *_ in strips], fontsize=7)
    ax.set_ylim(len(strips) - 0.5, -0.5)
    ax.grid(False)
    ax.set_ylabel("stances")
    for ax, run in zip(axes[2:], with_metric):
        tt = run.trajectory.t - t0
        rs = _window(tt, span)
        m = np.asarray(run.trajectory.extras["metric"], float)[rs]
        c = colour(run.estimator, names)
        _line_or_envelope(ax, tt[rs], m, color=c, lw=0.8)
        log_if_decades(ax, m)
        _shade(ax, tt[rs], run.trajectory.stance[rs], c, 0.2, "stance")
        thr = _threshold(run)
        if thr is not None:
            ax.axhline(thr, color="k", ls="--", lw=0.8, label=f"threshold {thr:.3g}")
        ax.set_ylabel(f"{run.estimator}\ndetector statistic")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s] from the recording's first sample")
    axes[-1].set_xlim(*span)
    return fig


def _threshold(run: Run) -> float | None:
    settings = run.trajectory.settings if run.trajectory else {}
    det = settings.get("detector") or (settings.get("stance") or {}).get("detector")  # the graph's is in its pipeline
    thr = det.get("threshold") if isinstance(det, dict) else None
    return float(thr) if isinstance(thr, (int, float)) else None


def _bias_series(run: Run):
    """[(stream, kind, t, value (K,3), sigma (K,3) | None)] of a run's bias extras.
    A series that is zero throughout is left out: an estimator without bias states
    (or with them switched off) reports nothing to plot."""
    ex = run.trajectory.extras
    out = []
    for key in sorted(ex):
        kind, _, stream = key.partition("/")
        if kind not in ("accel_bias", "gyro_bias") or not stream:
            continue
        val = np.asarray(ex[key], float).reshape(-1, 3)
        if val.size == 0 or not np.any(val):
            continue
        sig = ex.get(f"{kind}_sigma/{stream}")
        sig = None if sig is None else np.asarray(sig, float).reshape(-1, 3)
        t = ex.get(f"bias_t/{stream}")
        t = run.trajectory.t if t is None or len(t) != len(val) else np.asarray(t, float)
        if len(t) != len(val):
            t = np.linspace(run.trajectory.t[0], run.trajectory.t[-1], len(val))
        out.append((stream, kind, t, val, sig if sig is not None and sig.shape == val.shape else None))
    return out


def true_bias(rec: Recording, run: Run | None, kind: str, stream: str):
    """(t | None, (K, 3) value, source) of the true ``kind`` (``accel_bias`` or
    ``gyro_bias``) of ``stream``, or None. Looked up as ``true_<kind>/<stream>`` in
    the truth's extras, then the trajectory's (times: ``true_bias_t/<stream>``, else
    the primary stream's for a series of its length, else the unit's own; t None
    for a constant), then the
    simulator's per-unit mean bias in ``recording.metadata["units"]``."""
    key = f"true_{kind}/{stream}"
    for extras in (getattr(rec.truth, "extras", None) or {}, run.trajectory.extras if run else {}):
        if key in extras:
            val = np.asarray(extras[key], float).reshape(-1, 3)
            if len(val) == 1:
                return None, val, "truth"
            tt = extras.get(f"true_bias_t/{stream}")
            if tt is None and len(val) == rec.primary.n_samples:
                tt = rec.primary.t  # truth series live on the primary stream's samples
            if tt is None:
                st = next((x for x in rec.streams if x.name == stream), None)
                tt = st.t if st is not None and st.n_samples == len(val) else None
            if tt is None or len(tt) != len(val):
                tt = np.linspace(rec.primary.t[0], rec.primary.t[-1], len(val))
            return np.asarray(tt, float), val, "truth"
    for unit in rec.metadata.get("units", []) if isinstance(rec.metadata, dict) else []:
        facts = unit.get(kind.split("_")[0]) if isinstance(unit, dict) and unit.get("name") == stream else None
        if isinstance(facts, dict) and facts.get("bias_mean") is not None:
            return None, np.asarray(facts["bias_mean"], float).reshape(1, 3), "simulator mean"
    return None


def bias_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure | None:
    """Estimated accelerometer and gyro biases per estimator and sensor, ±1σ bands,
    the true bias dashed where the recording has one. Estimators without bias
    states get no panel."""
    rows = []
    for run in runs:
        series = _bias_series(run)
        for stream in sorted({s[0] for s in series}):
            rows.append((run, stream, {k: (t, v, sg) for st, k, t, v, sg in series if st == stream}))
    if not rows:
        return None
    fig = _figure(9.0, 0.8 + 2.0 * len(rows))
    axes = fig.subplots(len(rows), 2, squeeze=False, sharex=True)
    t0 = rec.primary.t[0]
    for (run, stream, kinds), (ax_a, ax_g) in zip(rows, axes):
        for ax, kind, scale, unit in ((ax_a, "accel_bias", 1.0, "m/s²"), (ax_g, "gyro_bias", np.degrees(1.0), "deg/s")):
            if kind not in kinds:
                ax.set_axis_off()
                ax.text(0.5, 0.5, f"{run.estimator}, {stream}: no {kind.split('_')[0]} bias state",
                        ha="center", va="center", transform=ax.transAxes, color="0.4")
                continue
            t, v, sg = kinds[kind]
            for k, axis in enumerate("xyz"):
                ax.plot(t - t0, v[:, k] * scale, color=f"C{k}", lw=1.0, label=axis)
                if sg is not None:
                    ax.fill_between(t - t0, (v[:, k] - sg[:, k]) * scale, (v[:, k] + sg[:, k]) * scale,
                                    color=f"C{k}", alpha=0.2, lw=0)
            tb = true_bias(rec, run, kind, stream)
            if tb is not None:
                tt, tv, src = tb
                for k in range(3):
                    if tt is None:
                        ax.axhline(tv[0, k] * scale, color=f"C{k}", ls="--", lw=0.9,
                                   label=src if k == 0 else None)
                    else:
                        ax.plot(tt - t0, tv[:, k] * scale, color=f"C{k}", ls="--", lw=0.9,
                                label=src if k == 0 else None)
            ax.set_ylabel(f"{kind.split('_')[0]} bias [{unit}]")
            ax.set_title(f"{run.estimator}, {stream}" + (" (±1σ)" if sg is not None else "")
                         + (", dashed: true" if tb is not None else ""), fontsize=9)
            ax.legend(fontsize=7, ncol=4, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{rec.name}: estimated sensor biases")
    return fig


def array_values(run: Run, key: str) -> dict[str, np.ndarray]:
    """stream → the run's ``<key>/<stream>`` extra (``unit_weight``, ``noise_scale``)."""
    out = {}
    for k, v in run.trajectory.extras.items():
        kind, _, stream = k.partition("/")
        if kind == key and stream:
            out[stream] = np.asarray(v, float).ravel()
    return out


def _components(v: np.ndarray, key: str) -> list[tuple[str, float]]:
    """(label, value) of a per-unit extra: a scalar, (accel, gyro), or the time mean
    of a longer series."""
    v = v[np.isfinite(v)]
    if v.size == 0:
        return []
    if v.size == 1:
        return [("", float(v[0]))]
    if v.size == 2:
        return [("accel", float(v[0])), ("gyro", float(v[1]))]
    if key == "noise_scale" and v.size % 2 == 0:
        v2 = v.reshape(-1, 2).mean(axis=0)
        return [("accel, mean", float(v2[0])), ("gyro, mean", float(v2[1]))]
    return [("mean", float(v.mean()))]


def array_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure | None:
    """Per unit of an IMU array: the weight and the accel/gyro noise scales each
    estimator (the smoother, the fusion in front of a filter) estimated; None when
    no run reports them."""
    panels = []
    for key, title in (("unit_weight", "unit weight"), ("noise_scale", "noise scale (× nominal)")):
        data = [(r, array_values(r, key)) for r in runs]
        data = [(r, d) for r, d in data if d]
        if data:
            panels.append((key, title, data))
    if not panels:
        return None
    fig = _figure(5.0 * len(panels) + 1.0, 3.4)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (key, title, data) in zip(axes, panels):
        streams = sorted({s for _, d in data for s in d})
        bars = [(r, d, comp_label) for r, d in data
                for comp_label in dict.fromkeys(lbl for v in d.values() for lbl, _ in _components(v, key))]
        w = 0.8 / max(len(bars), 1)
        x = np.arange(len(streams))
        vals_all = []
        for j, (run, d, lbl) in enumerate(bars):
            vals = [dict(_components(d[s], key)).get(lbl, np.nan) if s in d else np.nan for s in streams]
            vals_all += vals
            ax.bar(x + (j - (len(bars) - 1) / 2) * w, vals, w, color=colour(run.estimator, names),
                   alpha=1.0 if lbl in ("", "accel", "accel, mean", "mean") else 0.5,
                   hatch="" if lbl in ("", "accel", "accel, mean", "mean") else "//",
                   label=f"{run.estimator}" + (f" ({lbl})" if lbl else ""))
        ax.set_xticks(x, streams, fontsize=8)
        if key == "noise_scale":
            ax.axhline(1.0, color="k", lw=0.6, ls=":")
        log = log_if_decades(ax, vals_all, decades=1.0)
        ax.set_ylabel(title + (" (log)" if log else ""))
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.suptitle(f"{rec.name}: IMU array, per unit")
    return fig


def _covariances(run: Run) -> tuple[np.ndarray, np.ndarray] | None:
    traj = run.trajectory
    idx = traj.extras.get("stance_cov_index")
    if traj.position_cov is None or idx is None or len(idx) == 0:
        return None
    idx = np.asarray(idx, dtype=np.int64)
    idx = idx[(idx >= 0) & (idx < traj.n_samples)]
    return idx, traj.position_cov[idx][:, :2, :2]


def covariance_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure | None:
    """Smoother position marginals at stances as ``ELLIPSE_SIGMA``-σ ellipses on the
    step-plot (magnified when too small to see; the factor is in the title)."""
    with_cov = [(r, c) for r in runs if (c := _covariances(r)) is not None]
    if not with_cov:
        return None
    fig = _figure(6.0 * len(with_cov), 5.5)
    axes = fig.subplots(1, len(with_cov), squeeze=False)[0]
    for ax, (run, (idx, cov)) in zip(axes, with_cov):
        has_truth = _draw_truth(ax, rec)
        T = alignment_to_truth(run, rec) or YawTransform(0.0, np.zeros(3))
        pos = T.apply(run.trajectory.position)
        R = T.matrix[:2, :2]
        cov = R @ cov @ R.T
        c = colour(run.estimator, names)
        _plan(ax, pos[:, :2], color=c, lw=0.6, alpha=0.7)
        centres = pos[idx, :2]
        vals, vecs = np.linalg.eigh(cov)
        radii = ELLIPSE_SIGMA * np.sqrt(np.clip(vals, 0, None))
        extent = max(np.ptp(pos[:, 0]), np.ptp(pos[:, 1]), 1e-3)
        biggest = float(radii.max()) if radii.size else 0.0
        mag = 1.0 if biggest == 0 or biggest > 0.02 * extent else float(np.ceil(0.02 * extent / biggest))
        for (cx, cy), (r1, r2), v in zip(centres, radii, vecs):
            major = v[:, 1]  # largest eigenvalue's vector, (x, y) → plot coords (y, x)
            angle = np.degrees(np.arctan2(major[0], major[1]))
            ax.add_patch(Ellipse((cy, cx), 2 * mag * r2, 2 * mag * r1, angle=angle, fill=False, color=c, lw=0.8))
        ax.plot(centres[:, 1], centres[:, 0], ".", color=c, ms=2)
        _plan_axes(ax, has_truth)
        ax.set_title(f"{run.estimator}: {ELLIPSE_SIGMA:g}σ position ellipses" + (f" (×{mag:g})" if mag > 1 else ""))
    fig.suptitle(f"{rec.name}: smoother covariance at stances")
    return fig


def log_if_decades(ax, values, axis: str = "y", decades: float = 1.5) -> bool:
    """Put ``axis`` on a log scale when the positive finite ``values`` span more than
    ``decades`` decades (a linear axis would flatten the small ones to zero); returns
    whether it did. Robust to outliers: the 2nd to 98th percentile is what counts."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size < 2:
        return False
    lo, hi = np.percentile(v, [2, 98]) if v.size > 50 else (v.min(), v.max())
    if lo <= 0 or np.log10(hi / lo) <= decades:
        return False
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    return True


_SUMMARY_TITLES = {"ate_m": "horizontal ATE against truth positions", "footprint_rmse_m": "footprint RMSE against "
                   "measured footprints"}


def summary_plot(comp: Comparison, keys=("ate_m", "footprint_rmse_m")) -> Figure | None:
    """Grouped bars of each error in ``keys`` per recording and estimator: one panel
    per key (trajectory and footprint errors are never put on one axis), a log axis
    when the bars span decades."""
    from footnav.eval.compare import PRIMARY_METRICS, truth_kind

    truth_of = {v: k for k, v in PRIMARY_METRICS.items()}
    panels = []
    for key in keys:
        # a key that is a kind of truth's primary error: only recordings of that kind
        recs = [r for r in comp.recordings
                if any(run.metrics.get(key) is not None for run in comp.ok_runs(r))
                and (key not in truth_of or truth_kind(comp, r) == truth_of[key])]
        if recs:
            panels.append((key, recs))
    if not panels:
        return None
    ests = comp.estimators
    widths = [max(3.0, 1.0 + 0.45 * len(recs) * max(1, len(ests))) for _, recs in panels]
    fig = _figure(max(6.0, sum(widths)), 3.4)
    axes = fig.subplots(1, len(panels), squeeze=False, width_ratios=widths)[0]
    for ax, (key, recs) in zip(axes, panels):
        vals = np.full((len(recs), len(ests)), np.nan)
        for i, r in enumerate(recs):
            for j, e in enumerate(ests):
                run = comp.run(r, e)
                if run and run.status == "ok" and run.metrics.get(key) is not None:
                    vals[i, j] = run.metrics[key]
        w = 0.8 / len(ests)
        x = np.arange(len(recs))
        for j, e in enumerate(ests):
            ax.bar(x + (j - (len(ests) - 1) / 2) * w, vals[:, j], w, color=colour(e, ests), label=e)
        ax.set_xticks(x, recs, rotation=20 if len(recs) > 3 else 0, fontsize=8)
        log = log_if_decades(ax, vals)
        ax.set_ylabel({"ate_m": "ATE [m]", "footprint_rmse_m": "footprint RMSE [m]"}.get(key, key)
                      + (" (log)" if log else ""))
        ax.set_title(_SUMMARY_TITLES.get(key, key))
        ax.legend(fontsize=8)
    return fig


__all__ = ["log_if_decades", "step_plot", "error_time_plot", "gait_phase_plot", "bias_plot", "covariance_plot",
           "array_plot", "array_values", "true_bias",
           "summary_plot", "alignment_to_truth", "png_bytes", "colour"]
