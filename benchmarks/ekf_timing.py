"""The EKF on simulated error-free walks with regular and irregular stamps; writes
docs/results/ekf-timing.md.

Run: python benchmarks/ekf_timing.py [--out docs/results/ekf-timing.md]  (about 20 s)

Error-free IMU (``simulate(..., ideal=True)``), the true stance labels as the
detector, the EKF at its defaults otherwise. Irregular: stamps in clusters of the
given rates switching every 5 s on average, 0.5 ms jitter, and two gaps (0.12 and
0.2 s) cut into stances (the test's walk, tests/estimators/test_ekf_timing.py).
Error: RMS and largest horizontal error against the truth after yaw + translation
alignment, per 100 m walked (issue 15 asks for at most 1 cm per 100 m). Gaits:
the simulator's normal gait (``Gait()``) and the test's gentle one.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
from pathlib import Path

import numpy as np

from footnav.data.model import intervals
from footnav.data.simulate import Gait, simulate
from footnav.data.simulate.sensors import SampleTiming
from footnav.detectors import make_detector
from footnav.estimators.ekf import ZuptEKF
from footnav.eval.metrics import horizontal_errors

from _stamp import commit, write

GENTLE = Gait(heel_strike_peak_g=0.0, step_frequency_hz=0.8, toe_off_pitch_deg=-15.0,
              heel_strike_pitch_deg=8.0, stride_length_m=1.0)
GAITS = {"normal": Gait(), "gentle": GENTLE}


def drop_in_stance(rec, seconds=(0.12, 0.2)):
    """Two gaps cut into long true stances (as the test does)."""
    zv = rec.truth.zero_velocity["truth"]
    t = rec.primary.t
    keep = np.ones(len(t), bool)
    long = [a for a, b in intervals(zv)[1:-1] if t[b - 1] - t[a] > max(seconds) + 0.2]
    for a, dur in zip((long[len(long) // 3], long[2 * len(long) // 3]), seconds):
        keep &= ~((t > t[a] + 0.1) & (t < t[a] + 0.1 + dur))
    s = rec.primary
    stream = dataclasses.replace(s, t=s.t[keep], gyro=s.gyro[keep], accel=s.accel[keep],
                                 mag=None if s.mag is None else s.mag[keep])
    truth = dataclasses.replace(rec.truth, position=rec.truth.position[keep], position_t=rec.truth.position_t[keep],
                                zero_velocity={"truth": zv[keep]}, step_events=None)
    return dataclasses.replace(rec, streams=(stream,), truth=truth)


def errors(rec) -> tuple[float, float]:
    traj = ZuptEKF(detector=make_detector("labels", label="truth")).estimate(rec)
    err = horizontal_errors(traj.position, rec.truth.position)
    per = 100.0 / rec.truth.path_length_m
    return float(np.sqrt(np.mean(err**2)) * per * 100), float(err.max() * per * 100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/ekf-timing.md")
    args = ap.parse_args()
    rows = []
    for gname, gait in GAITS.items():
        for rate in (60.0, 100.0, 150.0, 400.0):
            rec = simulate("track", ideal=True, timing=None, rate_hz=rate, seed=1, gait=gait)
            rows.append((gname, f"regular {rate:g} Hz", *errors(rec)))
        for rates in ((150.0, 400.0), (60.0, 150.0, 400.0)):
            timing = SampleTiming(rates_hz=rates, dwell_s=5.0, drop_rates_hz=(), drops_per_min=0.0, jitter_s=5e-4)
            rec = drop_in_stance(simulate("track", ideal=True, timing=timing, seed=1, gait=gait))
            rows.append((gname, "irregular " + "/".join(f"{r:g}" for r in rates) + " Hz, jitter, 2 gaps", *errors(rec)))
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# EKF timing on simulated error-free walks", "",
             f"Written by `benchmarks/ekf_timing.py` at commit {commit()}, {when}. Simulated track walk (404.6 m), "
             "error-free IMU, true stance labels; cm per 100 m walked.", "",
             "| gait | stamps | RMS (cm/100 m) | largest (cm/100 m) |", "|---|---|---|---|"]
    lines += [f"| {g} | {s} | {r:.2f} | {m:.2f} |" for g, s, r, m in rows]
    lines.append("")
    write(Path(args.out), "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
