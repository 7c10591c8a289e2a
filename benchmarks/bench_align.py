"""Speed and accuracy of time alignment on simulated arrays.

``python benchmarks/bench_align.py [--seeds 5] [--imus 4]``: for each seed a
5-minute track lap of N units on independent clocks (offset ≤ 2 s, drift ≤
200 ppm, 61.5/63.3 Hz with drops), then prints the time to fit the clock models,
the time to resample the array, and the largest clock-model error in samples
against the simulator's true clocks.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--imus", type=int, default=4)
    p.add_argument("--segment", type=float, default=None, help="piecewise clock knots every S seconds")
    args = p.parse_args(argv)

    from footnav.arrays.align import TimeAligner
    from footnav.data.simulate import simulate

    fit_t, res_t, worst = [], [], []
    for seed in range(args.seeds):
        rec = simulate("track", args.imus, seed=seed)
        al = TimeAligner(segment_s=args.segment)
        t0 = time.perf_counter()
        al.fit(rec.streams)
        t1 = time.perf_counter()
        al.transform(rec)
        t2 = time.perf_counter()
        t = rec.primary.t
        rate = rec.primary.measured_rate_hz
        err = max(
            float(np.max(np.abs(c.unit_time(t) - ((1 + u["clock_drift_ppm"] * 1e-6) * t + u["clock_offset_s"])))) * rate
            for c, u in zip(al.clocks_[1:], rec.metadata["units"][1:])
        )
        fit_t.append(t1 - t0)
        res_t.append(t2 - t1)
        worst.append(err)
        print(f"seed {seed}: {rec.primary.n_samples} samples x {args.imus} units, fit {t1 - t0:.3f} s, "
              f"resample {t2 - t1:.3f} s, worst clock error {err:.4f} samples")
    print(f"median fit {np.median(fit_t):.3f} s, median resample {np.median(res_t):.3f} s, "
          f"worst clock error over all seeds {max(worst):.4f} samples")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
