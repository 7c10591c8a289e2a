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
GAIT_WINDOW_S = 12.0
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
    ax.set_xlabel("time [s]")
    ax.set_ylabel("horizontal error [m]")
    ax.set_title(f"{rec.name}: error over time (against {src}, after alignment)")
    ax.legend(fontsize=8)
    return fig


def _shade(ax, t: np.ndarray, flags: np.ndarray, colour_: str, alpha: float, label: str | None) -> None:
    for k, (a, b) in enumerate(intervals(flags)):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour_, alpha=alpha, lw=0, label=label if k == 0 else None)


def _gait_window(t: np.ndarray, stance: np.ndarray) -> tuple[int, int]:
    iv = intervals(stance)
    start = t[iv[0, 1]] - 2.0 if len(iv) else t[0]
    start = max(start, t[0])
    a = int(np.searchsorted(t, start))
    b = int(np.searchsorted(t, start + GAIT_WINDOW_S))
    return a, max(b, a + 2)


def gait_phase_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure:
    """Gyro magnitude and each estimator's detector statistic with its stance flags
    (shaded), over a window of ``GAIT_WINDOW_S`` seconds from the end of the first
    stance; truth zero-velocity labels as a band when present."""
    s = rec.primary
    runs = [r for r in runs if r.trajectory.n_samples == s.n_samples]  # fused inputs resample
    with_metric = [r for r in runs if "metric" in r.trajectory.extras]
    rows = 1 + len(with_metric)
    fig = _figure(7.0, 1.6 + 1.5 * rows)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    t = s.t - s.t[0]
    ref = runs[0].trajectory.stance if runs else np.zeros(s.n_samples, bool)
    a, b = _gait_window(t, ref)
    sl = slice(a, b)
    ax = axes[0]
    ax.plot(t[sl], np.degrees(np.linalg.norm(s.gyro[sl], axis=1)), "k-", lw=0.8)
    ax.set_ylabel("|gyro| [deg/s]")
    truth = rec.truth
    if truth is not None and truth.zero_velocity:
        label = preferred_label(truth)
        _shade(ax, t[sl], truth.zero_velocity[label][sl], "0.5", 0.25, f"truth stance ({label})")
    for run in runs[:1] if not with_metric else []:
        _shade(ax, t[sl], run.trajectory.stance[sl], colour(run.estimator, names), 0.25, f"{run.estimator} stance")
    ax.set_title(f"{rec.name}: gait phases")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper right")
    for ax, run in zip(axes[1:], with_metric):
        m = np.asarray(run.trajectory.extras["metric"], float)
        c = colour(run.estimator, names)
        pos = m[sl] > 0
        ax.plot(t[sl], m[sl], "-", color=c, lw=0.9)
        if np.all(pos):
            ax.set_yscale("log")
        _shade(ax, t[sl], run.trajectory.stance[sl], c, 0.2, "stance")
        thr = _threshold(run)
        if thr is not None:
            ax.axhline(thr, color="k", ls="--", lw=0.8, label=f"threshold {thr:.3g}")
        ax.set_ylabel(f"{run.estimator}\ndetector statistic")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    return fig


def _threshold(run: Run) -> float | None:
    settings = run.trajectory.settings if run.trajectory else {}
    det = settings.get("detector") or (settings.get("stance") or {}).get("detector")  # the graph's is in its pipeline
    thr = det.get("threshold") if isinstance(det, dict) else None
    return float(thr) if isinstance(thr, (int, float)) else None


def _bias_series(run: Run):
    """[(stream, kind, t, value (K,3), sigma (K,3) | None)] of a run's bias extras."""
    ex = run.trajectory.extras
    out = []
    for key in sorted(ex):
        kind, _, stream = key.partition("/")
        if kind not in ("accel_bias", "gyro_bias") or not stream:
            continue
        val = np.asarray(ex[key], float).reshape(-1, 3)
        sig = ex.get(f"{kind}_sigma/{stream}")
        sig = None if sig is None else np.asarray(sig, float).reshape(-1, 3)
        t = ex.get(f"bias_t/{stream}")
        t = run.trajectory.t if t is None or len(t) != len(val) else np.asarray(t, float)
        if len(t) != len(val):
            t = np.linspace(run.trajectory.t[0], run.trajectory.t[-1], len(val))
        out.append((stream, kind, t, val, sig if sig is not None and sig.shape == val.shape else None))
    return out


def bias_plot(rec: Recording, runs: list[Run], names: list[str]) -> Figure | None:
    """Estimated accelerometer and gyro biases per estimator and sensor, ±1σ bands."""
    rows = []
    for run in runs:
        series = _bias_series(run)
        for stream in sorted({s[0] for s in series}):
            rows.append((run, stream, {k: (t, v, sg) for st, k, t, v, sg in series if st == stream}))
    if not rows:
        return None
    fig = _figure(8.0, 0.8 + 2.0 * len(rows))
    axes = fig.subplots(len(rows), 2, squeeze=False, sharex=True)
    t0 = rec.primary.t[0]
    for (run, stream, kinds), (ax_a, ax_g) in zip(rows, axes):
        for ax, kind, scale, unit in ((ax_a, "accel_bias", 1.0, "m/s²"), (ax_g, "gyro_bias", np.degrees(1.0), "deg/s")):
            if kind not in kinds:
                ax.text(0.5, 0.5, "not estimated", ha="center", va="center", transform=ax.transAxes)
                continue
            t, v, sg = kinds[kind]
            for k, axis in enumerate("xyz"):
                ax.plot(t - t0, v[:, k] * scale, color=f"C{k}", lw=1.0, label=axis)
                if sg is not None:
                    ax.fill_between(t - t0, (v[:, k] - sg[:, k]) * scale, (v[:, k] + sg[:, k]) * scale,
                                    color=f"C{k}", alpha=0.2, lw=0)
            ax.set_ylabel(f"{kind.split('_')[0]} bias [{unit}]")
            ax.set_title(f"{run.estimator}, {stream}" + (" (±1σ)" if sg is not None else ""), fontsize=9)
            ax.legend(fontsize=7, ncol=3, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{rec.name}: estimated sensor biases")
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


def summary_plot(comp: Comparison, key: str = "ate_m") -> Figure | None:
    """Grouped bars of ``key`` per recording and estimator."""
    recs = list(comp.recordings)
    ests = comp.estimators
    vals = np.full((len(recs), len(ests)), np.nan)
    for i, r in enumerate(recs):
        for j, e in enumerate(ests):
            run = comp.run(r, e)
            if run and run.status == "ok" and run.metrics.get(key) is not None:
                vals[i, j] = run.metrics[key]
    if np.all(np.isnan(vals)):
        return None
    fig = _figure(max(5.0, 1.2 + 0.9 * len(recs) * max(1, len(ests)) * 0.5), 3.2)
    ax = fig.add_subplot()
    w = 0.8 / len(ests)
    x = np.arange(len(recs))
    for j, e in enumerate(ests):
        ax.bar(x + (j - (len(ests) - 1) / 2) * w, vals[:, j], w, color=colour(e, ests), label=e)
    ax.set_xticks(x, recs, rotation=20 if len(recs) > 3 else 0, fontsize=8)
    ax.set_ylabel({"ate_m": "ATE [m]"}.get(key, key))
    ax.set_title("horizontal ATE after yaw + translation alignment")
    ax.legend(fontsize=8)
    return fig


__all__ = ["step_plot", "error_time_plot", "gait_phase_plot", "bias_plot", "covariance_plot",
           "summary_plot", "alignment_to_truth", "png_bytes", "colour"]
