"""Effect of the magnetometer-heading factor on the llio-own walks (exps 31-38).

Run: python benchmarks/eval_llio_heading.py [--walks 31 32 ...] [--detector shoe --threshold 1e8]

For each walk with a magnetometer, the graph smoother (``footnav.estimators.graph``,
its default configuration, the same for every walk) is run without and with
``use_magnetometer``; the table gives the footprint RMSE against the measured
footprints (``GCP_meters``, yaw + translation aligned, ``footnav.eval.metrics``)
in metres and % of the walked distance, and how many stances passed the magnetic
disturbance gate.

To explain the effect it also measures the quality of the heading sources against
the truth: on straight strides (direction change below 10° on both sides) the
true stride direction is the bearing from one measured footprint to the next; the
median absolute error of (a) the tilt-compensated magnetic heading of the stance
and (b) the smoother's own yaw, after removing each source's constant offset
(foot-to-walking-direction angle and the truth frame's rotation).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from footnav.data import load_recording
from footnav.data.datasets import dataset_dir
from footnav.data.model import Recording, Trajectory
from footnav.estimators.graph import GraphSmoother
from footnav.eval.metrics import footprint_rmse
from footnav.factors import stream_headings, wrap_angle
from footnav.pipeline import RunSpec, run_one
from footnav.rotations import quat_to_matrix

WALKS = (31, 32, 33, 34, 35, 36, 37, 38)
STRAIGHT_DEG = 10.0


def _offset_removed(d: np.ndarray) -> np.ndarray:
    off = math.atan2(float(np.median(np.sin(d))), float(np.median(np.cos(d))))
    return wrap_angle(d - off)


def heading_quality(recording: Recording, traj: Trajectory) -> dict[str, float]:
    """Median |error| (deg) on straight strides of the magnetic heading (all stances,
    gate-accepted stances) and of the smoother's yaw, against the true stride
    direction; offsets removed (see module docstring)."""
    truth = recording.truth
    fi = np.asarray(truth.footprint_indices)
    fp = np.asarray(truth.footprints)[:, :2]
    nan = float("nan")
    if len(fi) < 4:
        return {"mag_deg": nan, "mag_accepted_deg": nan, "smoother_deg": nan, "n_straight": 0}
    bearing = np.arctan2(np.diff(fp[:, 1]), np.diff(fp[:, 0]))
    turn = np.abs(wrap_angle(np.diff(bearing)))
    lim = math.radians(STRAIGHT_DEG)
    straight = np.r_[False, (turn[:-1] < lim) & (turn[1:] < lim), False]
    # the stance each footprint ends (footprint indices fall at a stance's end)
    iv = traj.stance_intervals()
    k = np.clip(np.searchsorted(iv[:, 0], fi[:-1], side="right") - 1, 0, len(iv) - 1)
    stances = iv[k]
    h = stream_headings(recording.primary, stances, reference="north")
    R = quat_to_matrix(traj.attitude[(stances[:, 0] + stances[:, 1]) // 2])
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    m = straight
    ma = straight & h.accepted
    e_mag = np.abs(_offset_removed(wrap_angle(h.heading - bearing)[m])) if m.any() else np.zeros(0)
    e_acc = np.abs(_offset_removed(wrap_angle(h.heading - bearing)[ma])) if ma.sum() >= 2 else np.zeros(0)
    e_yaw = np.abs(_offset_removed(wrap_angle(yaw - bearing)[m])) if m.any() else np.zeros(0)
    med = lambda e: float(np.degrees(np.median(e))) if len(e) else nan  # noqa: E731
    return {"mag_deg": med(e_mag), "mag_accepted_deg": med(e_acc), "smoother_deg": med(e_yaw), "n_straight": int(m.sum())}


def evaluate_walk(recording: Recording, **settings) -> dict[str, float]:
    """Footprint RMSE (m, %) without and with the heading factor, same settings."""
    dist = float(recording.truth.path_length_m)
    out: dict[str, float] = {"distance_m": dist}
    for tag, use in (("off", False), ("on", True)):
        t0 = time.perf_counter()
        run = run_one(RunSpec(GraphSmoother(compute_covariance=False, use_magnetometer=use), settings=dict(settings)),
                      recording)
        est, traj = run.estimator, run.trajectory
        rmse = footprint_rmse(traj, recording.truth)
        out[f"rmse_{tag}_m"] = float(rmse)
        out[f"pct_{tag}"] = 100.0 * float(rmse) / dist
        out[f"time_{tag}_s"] = time.perf_counter() - t0
        if use:
            out["heading_factors"] = int(getattr(est, "heading_factors_", 0))
            out["stances"] = int(len(est.keyframes_.stances))
        else:
            out.update(heading_quality(recording, traj))
    return out


def llio_walk_paths(walks=WALKS) -> list[Path]:
    d = dataset_dir("llio-own")
    if d is None:
        return []
    return [d / f"SensorConnectData_{w}.csv" for w in walks if (d / f"SensorConnectData_{w}.csv").exists()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walks", type=int, nargs="*", default=list(WALKS))
    ap.add_argument("--detector", default=None, help="detector name (default: the smoother's default)")
    ap.add_argument("--threshold", type=float, default=None, help="detector threshold (with --detector)")
    args = ap.parse_args(argv)
    settings = {}
    if args.detector is not None:
        from footnav.detectors import make_detector

        settings["stance__detector"] = make_detector(args.detector, **({} if args.threshold is None else {"threshold": args.threshold}))
    elif args.threshold is not None:
        settings["stance__detector__threshold"] = args.threshold
    paths = llio_walk_paths(args.walks)
    if not paths:
        print("llio-own walks not found (set FOOTNAV_DATASETS)", file=sys.stderr)
        return 1
    det = settings.get("stance__detector", GraphSmoother().stance.detector)
    if "stance__detector__threshold" in settings:
        det = det.clone().set_params(threshold=settings["stance__detector__threshold"])
    print(f"graph smoother, default settings; detector {det.name} threshold {getattr(det, 'threshold', '?'):g}")
    hdr = (
        f"{'walk':>4} {'dist m':>7} | {'no heading factor':>17} | {'with heading factor':>19} | {'yaw fac':>8} |"
        f" {'|mag-true|°':>11} {'(accepted)':>10} {'|smoother-true|°':>16} {'n':>3}"
    )
    print(hdr)
    print("-" * len(hdr))
    rows = []
    for p in paths:
        rec = load_recording(p)
        if not rec.primary.has_mag or rec.truth is None or rec.truth.footprints is None:
            continue
        r = evaluate_walk(rec, **settings)
        rows.append(r)
        walk = p.stem.split("_")[-1]
        print(
            f"{walk:>4} {r['distance_m']:7.1f} | {r['rmse_off_m']:6.2f} m {r['pct_off']:5.2f} % | "
            f"{r['rmse_on_m']:8.2f} m {r['pct_on']:5.2f} % | {r['heading_factors']:3d}/{r['stances']:<4d} |"
            f" {r['mag_deg']:11.1f} {r['mag_accepted_deg']:10.1f} {r['smoother_deg']:16.1f} {r['n_straight']:3d}",
            flush=True,
        )
    if rows:
        off = np.array([r["pct_off"] for r in rows])
        on = np.array([r["pct_on"] for r in rows])
        print("-" * len(hdr))
        d = np.array([r["rmse_on_m"] - r["rmse_off_m"] for r in rows])
        print(
            f"median % of distance: without {np.median(off):.2f} %, with {np.median(on):.2f} %; "
            f"RMSE change with the factor: {', '.join(f'{x:+.3f}' for x in d)} m "
            f"(better by > 1 cm on {int(np.sum(d < -0.01))}/{len(rows)}, worse by > 1 cm on {int(np.sum(d > 0.01))}); "
            f"≤ 1 %: without {int(np.sum(off <= 1))}, with {int(np.sum(on <= 1))}"
        )
        print(f"smoother time per walk: {np.mean([r['time_off_s'] for r in rows]):.2f} s without, {np.mean([r['time_on_s'] for r in rows]):.2f} s with")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
