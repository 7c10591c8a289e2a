"""A realistic YEI 3-Space data-logging text generator for tests.

Writes what the thesis describes: a stamp ``DD/MM/YY HH:MM:SS.ffffff``, then gyro
(rad/s), accel (g) and compass (Gauss) values 8 characters wide, commas between
some columns and spaces between others; the "automatic" rate clusters at 61.5 and
63.3 Hz with drops to 45 and 25 Hz; optionally running past midnight. The motion
is a level foot at rest with periodic "steps" (gyro bursts). Written in blocks so
that multi-hour files need little memory.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

HEADER = "% YEI 3-Space Sensor data log\n% stamp, gyro rad/s, accel g, compass gauss\n"


def _fmt8(x: np.ndarray) -> np.ndarray:
    """Values as 8-character strings (sign included)."""
    return np.char.mod("%8.5f", np.clip(x, -99.0, 99.0))


def write_yei_log(path: Path, duration_s: float, start: dt.datetime | None = None, seed: int = 0,
                  block: int = 20000) -> dict:
    """Write a synthetic log; returns {n, t (relative, s), rate stats}."""
    rng = np.random.default_rng(seed)
    start = start or dt.datetime(2026, 12, 14, 10, 0, 0)
    # irregular sample intervals
    n_est = int(duration_s * 64) + 10
    rates = rng.choice([61.5, 63.3], size=n_est)
    # drop episodes: every ~30 s the rate falls to 45 or 25 Hz for 0.5-2 s
    for start_i in np.flatnonzero(rng.random(n_est) < 1 / (30 * 62.0)):
        length = int(rng.integers(20, 80))
        rates[start_i:start_i + length] = rng.choice([45.0, 25.0])
    dts = 1.0 / rates
    t = np.concatenate([[0.0], np.cumsum(dts)])
    t = t[t <= duration_s]
    # round to microseconds as the logger prints them
    t = np.round(t, 6)
    n = len(t)
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(HEADER)
        for a in range(0, n, block):
            tt = t[a:a + block]
            m = len(tt)
            phase = (tt % 1.2) / 1.2
            swing = (phase > 0.55).astype(float) * (tt > 3.0)
            gyro = rng.normal(0, 0.004, (m, 3))
            gyro[:, 1] += swing * 4.0 * np.sin(np.pi * (phase - 0.55) / 0.45)
            acc = np.tile([0.0, 0.0, -1.0], (m, 1)) + rng.normal(0, 0.003, (m, 3))
            acc[:, 0] += swing * 0.8 * np.sin(2 * np.pi * (phase - 0.55) / 0.45)
            mag = np.tile([0.21, 0.02, 0.43], (m, 1)) + rng.normal(0, 0.002, (m, 3))
            stamps = [(start + dt.timedelta(seconds=float(s))) for s in tt]
            s = [f"{d:%d/%m/%y %H:%M:}{d.second + d.microsecond / 1e6:09.6f}" for d in stamps]
            g, ac, mg = _fmt8(gyro), _fmt8(acc), _fmt8(mag)
            lines = [
                f"{s[i]},{g[i, 0]},{g[i, 1]},{g[i, 2]}, {ac[i, 0]} {ac[i, 1]} {ac[i, 2]},{mg[i, 0]} {mg[i, 1]},{mg[i, 2]}\n"
                for i in range(m)
            ]
            fh.writelines(lines)
    return {"n": n, "t": t}
