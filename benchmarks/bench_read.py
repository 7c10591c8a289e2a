"""Reading speed: 1 hour of 200 Hz 9-DOF SensorConnect-style CSV.

Generates the file in a temporary folder (720 000 rows: Time, 3 accel g, 3 gyro
rad/s, 3 mag Gauss, roll/pitch/yaw — the llio-own layout and number format), then
times, best of ``--repeat`` runs each:

* footnav's numba parser on the numeric block (``parse_numeric``), serial and
  threaded (newline-aligned chunks, one thread per core: the default from 8 MiB);
* ``footnav.data.readers.load_recording`` (parse + unit conversion + model +
  validation);
* ``pandas.read_csv`` (C engine) on the same file, and ``.to_numpy()``.

Prints MB/s (wall and CPU time) for each; runs are interleaved and the best of
``--repeat`` kept, and the load average before and after (the machine is shared:
threaded readers only gain wall time on idle cores). Run: ``python benchmarks/bench_read.py [--minutes 60] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from footnav.data.readers import load_recording
from footnav.data.readers._fastcsv import parse_numeric, read_bytes, split_header

PREFIX = "inertial-6253.76535:"
CHANNELS = ["scaledAccelX", "scaledAccelY", "scaledAccelZ", "scaledGyroX", "scaledGyroY", "scaledGyroZ",
            "scaledMagX", "scaledMagY", "scaledMagZ", "roll", "pitch", "yaw"]


def write_file(path: Path, minutes: float, rate: float = 200.0, seed: int = 0) -> int:
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * rate)
    header = "Time," + ",".join(PREFIX + c for c in CHANNELS) + "\n"
    block = 100_000
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(header)
        for a in range(0, n, block):
            m = min(block, n - a)
            k = np.arange(a, a + m)
            t = k / rate + rng.normal(0, 2e-6, m)
            t[0] = max(t[0], 0.0)
            phase = (k / rate) % 1.1
            swing = phase > 0.6
            acc = np.column_stack([0.58 + swing * rng.normal(0, 0.8, m), 0.16 + rng.normal(0, 0.01, m),
                                   -0.80 + swing * rng.normal(0, 0.6, m)])
            gyr = rng.normal(0, 0.004, (m, 3)) + swing[:, None] * rng.normal(0, 3.0, (m, 3))
            mag = np.array([-0.1087, 0.2258, 0.3547]) + rng.normal(0, 0.002, (m, 3))
            att = np.array([-0.1757, 0.6154, -1.2606]) + rng.normal(0, 0.05, (m, 3))
            np.savetxt(fh, np.column_stack([t, acc, gyr, mag, att]), fmt="%.9g", delimiter=",")
    return n


def best_of(fn, repeat: int) -> tuple[float, float, object]:
    """Best wall-clock and best CPU (process, all threads) time over ``repeat`` runs."""
    best, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import pandas as pd

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "SensorConnectData_bench.csv"
        t0 = time.perf_counter()
        n = write_file(path, args.minutes)
        mb = path.stat().st_size / 1e6
        print(f"file: {n} rows × 13 columns, {mb:.1f} MB (generated in {time.perf_counter() - t0:.1f} s)")
        load_recording(path)  # numba compile / cache load outside the timing

        def parse_only(parallel=None):
            data = read_bytes(path)  # footnav's: a memory map from 1 MiB, as load_recording reads
            (header,), body = split_header(data, 1)
            return parse_numeric(body, 13, parallel=parallel)

        print(f"runs interleaved, best of {args.repeat}; {os.cpu_count()} cores; load average before "
              + " ".join(f"{x:.2f}" for x in os.getloadavg()))
        fns = {"serial": lambda: parse_only(False), "parse": parse_only, "load": lambda: load_recording(path), "pandas": lambda: pd.read_csv(path).to_numpy()}
        best = {k: [float("inf"), float("inf"), None] for k in fns}
        for _ in range(args.repeat):  # interleaved, so load drifts on a shared machine hit all alike
            for k, fn in fns.items():
                best[k][2] = None  # keep one result at a time (memory)
                w, c, out = best_of(fn, 1)
                best[k] = [min(best[k][0], w), min(best[k][1], c), out]
        (t_ser, c_ser, ser), (t_parse, c_parse, arr), (t_load, c_load, rec), (t_pd, c_pd, df) = (
            tuple(v) for v in best.values())
        assert rec.primary.n_samples == n == len(df)
        assert arr.tobytes() == ser.tobytes()  # threaded == serial, bit for bit
        np.testing.assert_array_equal(arr, df)  # bit-identical numbers
        print(f"{'':30} {'wall s':>7} {'MB/s':>7}   {'cpu s':>7} {'MB/s':>7}")
        for name, w, c in (("footnav parse_numeric serial", t_ser, c_ser),
                           ("footnav parse_numeric", t_parse, c_parse),
                           ("footnav load_recording", t_load, c_load),
                           ("pandas.read_csv().to_numpy()", t_pd, c_pd)):
            print(f"{name:30} {w:7.2f} {mb / w:7.1f}   {c:7.2f} {mb / c:7.1f}")
        print("(load_recording = parse + g→m/s² + data model + validation); load average after "
              + " ".join(f"{x:.2f}" for x in os.getloadavg()))
        print(f"speed-up over pandas (cpu): parse {c_pd / c_parse:.2f}×, full load {c_pd / c_load:.2f}×; "
              f"(wall): parse {t_pd / t_parse:.2f}×, full load {t_pd / t_load:.2f}×")


if __name__ == "__main__":
    main()
