"""PNS figures (matplotlib, Agg backend), written atomically via footnav.outputs.

* :func:`step_plot`: one dot per stance (the mean stance position), start and
  finish marked, start-to-finish distance and path length annotated (Johnson 2016
  Figs. 24-31).
* :func:`gait_phase_plot`: the detector metric with the detected phase drawn as a
  line at the threshold in swing and at 0 in stance (Figs. 17-18), stances shaded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from footnav.data.model import Trajectory, intervals
from footnav.outputs import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def step_plot(traj: Trajectory, path: str | Path, title: str = "PNS step-plot",
              closed_loop: bool = True, truth_xy: np.ndarray | None = None, force: bool = False) -> Path:
    """Stance positions, east on the horizontal axis and north on the vertical,
    start (green) and finish (red) marked; the start-to-finish distance is labelled
    "error" for a closed loop, "start-finish" otherwise. ``truth_xy`` (K, 2) NED
    north/east points are drawn as a grey line when given."""
    plt = _pyplot()
    steps = traj.step_positions()
    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    if truth_xy is not None and len(truth_xy):
        ax.plot(truth_xy[:, 1], truth_xy[:, 0], color="0.6", lw=1.0, label="truth")
    if len(steps):
        ax.plot(steps[:, 1], steps[:, 0], ".", color="tab:blue", ms=4, label=f"steps ({len(steps)})")
        ax.plot(steps[0, 1], steps[0, 0], "o", color="tab:green", ms=9, label="start")
        ax.plot(steps[-1, 1], steps[-1, 0], "s", color="tab:red", ms=9, label="finish")
        gap = float(np.linalg.norm(steps[-1, :2] - steps[0, :2]))
        label = "error" if closed_loop else "start-finish"
        ax.annotate(f"{label} {gap:.2f} m\npath {traj.path_length():.1f} m",
                    xy=(steps[-1, 1], steps[-1, 0]), xytext=(0.03, 0.97), textcoords="axes fraction",
                    va="top", fontsize=10, bbox=dict(boxstyle="round", fc="white", alpha=0.8),
                    arrowprops=dict(arrowstyle="->", color="tab:red", lw=0.8))
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    return _save(plt, fig, path, force)


def gait_phase_plot(t: np.ndarray, metric: np.ndarray, stance: np.ndarray, threshold: float | None,
                    path: str | Path, title: str = "Gait phase", window_s: float | None = 4.0,
                    ylabel: str = "metric", force: bool = False) -> Path:
    """The metric (blue) and the detected phase (red: ``threshold`` in swing, 0 in
    stance) over the first ``window_s`` seconds after the first swing begins (the
    whole recording when None)."""
    plt = _pyplot()
    t = np.asarray(t, float)
    metric = np.asarray(metric, float)
    stance = np.asarray(stance, bool)
    sel = slice(None)
    if window_s is not None and (~stance).any():
        start = max(int(np.flatnonzero(~stance)[0]) - 20, 0)
        stop = int(np.searchsorted(t, t[start] + window_s))
        sel = slice(start, max(stop, start + 2))
    level = threshold if threshold is not None else float(np.nanmax(metric[sel]))
    fig, ax = plt.subplots(figsize=(8.0, 3.5))
    ax.plot(t[sel] - t[0], metric[sel], color="tab:blue", lw=1.0, label="metric")
    ax.step(t[sel] - t[0], np.where(stance[sel], 0.0, level), where="post", color="tab:red", lw=1.2,
            label="detected phase (swing high)")
    for a, b in intervals(stance[sel]):
        tb = t[sel]
        ax.axvspan(tb[a] - t[0], tb[min(b, len(tb) - 1)] - t[0], color="tab:green", alpha=0.12, lw=0)
    ax.plot([], [], color="tab:green", alpha=0.3, lw=6, label="stance")
    if threshold is not None:
        ax.axhline(threshold, color="tab:red", ls=":", lw=0.8, label=f"threshold {threshold:g}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    return _save(plt, fig, path, force)


def _save(plt, fig, path: str | Path, force: bool) -> Path:
    """Lay out ``fig``, write it atomically as PNG to ``path`` and close it."""
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, force=force, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path
