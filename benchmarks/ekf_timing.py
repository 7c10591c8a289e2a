"""The EKF on simulated error-free walks with regular and irregular stamps; writes
docs/results/ekf-timing.md.

Run: python benchmarks/ekf_timing.py [--out docs/results/ekf-timing.md]  (about 4 min)

Error-free IMU (``simulate(..., ideal=True)``), the true stance labels as the
detector, the EKF at its defaults otherwise. Two kinds of samples: point samples
(rate and specific force at each stamp, the simulator's default; the EKF's
default ``integration="auto"`` takes its quadratic rule) and interval means
(``sampling="interval"``: Δθ/Δt, Δv/Δt over each sample's own interval, what an
IMU that integrates internally delivers; the EKF reads that from the stream and
takes its increment rule with coning and sculling terms). Irregular: stamps in clusters of the
given rates switching every 5 s on average, 0.5 ms jitter, and two gaps (0.12 and
0.2 s) cut into stances (the test's walk, tests/estimators/test_ekf_timing.py).
Error: RMS and largest horizontal error against the truth after yaw + translation
alignment, per 100 m walked (issue 15 asks for at most 1 cm per 100 m). Gaits:
the simulator's normal gait (``Gait()``) and the test's gentle one.
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

import numpy as np
from _stamp import commit, write

from footnav.data.simulate import Gait, simulate
from footnav.data.simulate.gaps import gaps_in_stance
from footnav.data.simulate.sensors import SampleTiming
from footnav.detectors import make_detector
from footnav.estimators.ekf import ZuptEKF
from footnav.eval.metrics import horizontal_errors

GENTLE = Gait(heel_strike_peak_g=0.0, step_frequency_hz=0.8, toe_off_pitch_deg=-15.0,
              heel_strike_pitch_deg=8.0, stride_length_m=1.0)
GAITS = {"normal": Gait(), "gentle": GENTLE}


def errors(rec) -> tuple[float, float]:
    est = ZuptEKF(detector=make_detector("labels", label="truth"))
    traj = est.estimate(rec)
    assert est.integration_ == ("increment" if rec.primary.sampling == "interval" else "quadratic")
    err = horizontal_errors(traj.position, rec.truth.position)
    per = 100.0 / rec.truth.path_length_m
    return float(np.sqrt(np.mean(err**2)) * per * 100), float(err.max() * per * 100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/ekf-timing.md")
    args = ap.parse_args()
    rows = []
    for sampling, label in (("point", "point samples"), ("interval", "interval means")):
        for gname, gait in GAITS.items():
            for rate in (60.0, 100.0, 150.0, 400.0):
                rec = simulate("track", ideal=True, timing=None, rate_hz=rate, seed=1, gait=gait, sampling=sampling)
                rows.append((label, gname, f"regular {rate:g} Hz", *errors(rec)))
            for rates in ((150.0, 400.0), (60.0, 150.0, 400.0)):
                timing = SampleTiming(rates_hz=rates, dwell_s=5.0, drop_rates_hz=(), drops_per_min=0.0, jitter_s=5e-4)
                rec = gaps_in_stance(simulate("track", ideal=True, timing=timing, seed=1, gait=gait, sampling=sampling))
                rows.append((label, gname, "irregular " + "/".join(f"{r:g}" for r in rates) + " Hz, jitter, 2 gaps",
                             *errors(rec)))
    when = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# EKF timing on simulated error-free walks", "",
             f"Written by `benchmarks/ekf_timing.py` at commit {commit()}, {when}. Simulated track walk (404.6 m), "
             "error-free IMU, true stance labels; cm per 100 m walked. Point samples: rate and specific "
             "force at each stamp (the EKF's quadratic rule); interval means: their means over each sample's "
             "own interval, as an integrating IMU delivers (the EKF's increment rule, chosen from the "
             "stream's `sampling`).", "",
             "| samples | gait | stamps | RMS (cm/100 m) | largest (cm/100 m) |", "|---|---|---|---|---|"]
    lines += [f"| {k} | {g} | {s} | {r:.2f} | {m:.2f} |" for k, g, s, r, m in rows]
    lines.append("")
    write(Path(args.out), "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
