"""Speed of footnav.eval.allan.allan_deviation: vectorised cumulative-sum version
against a direct per-cluster loop of the definition, and on a thesis-length static run.

    python benchmarks/bench_allan.py
"""

from __future__ import annotations

import time

import numpy as np

from footnav.eval.allan import allan_deviation


def naive_adev(x: np.ndarray, fs: float, m: int) -> float:
    """Overlapping ADEV written out: every start sample, explicit cluster means."""
    n = x.size
    means = np.array([x[k : k + m].mean() for k in range(n - m + 1)])
    d = means[m:] - means[:-m]
    return float(np.sqrt(0.5 * np.mean(d * d)))


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    fs = 200.0
    small = rng.normal(size=20_000)
    ms = np.array([1, 10, 100, 1000])
    t_naive = best_of(lambda: [naive_adev(small, fs, int(m)) for m in ms], repeat=1)
    t_fast = best_of(lambda: allan_deviation(small, fs, taus=ms / fs))
    _, fast = allan_deviation(small, fs, taus=ms / fs)
    ref = np.array([naive_adev(small, fs, int(m)) for m in ms])
    print(f"20k samples, 4 cluster times: direct loop {t_naive * 1e3:.1f} ms, vectorised {t_fast * 1e3:.2f} ms "
          f"(×{t_naive / t_fast:.0f}); max relative difference {np.max(np.abs(fast / ref - 1)):.1e}")

    # The thesis's static runs: 1 h 40 min; at 200 Hz that is 1.2 M samples × 6 channels.
    n = int(100 * 60 * fs)
    x = rng.normal(size=(n, 6))
    t_full = best_of(lambda: allan_deviation(x, fs), repeat=2)
    taus, _ = allan_deviation(x, fs)
    print(f"1 h 40 min at 200 Hz × 6 channels ({n:,} samples), {taus.size} cluster times: {t_full:.2f} s "
          f"({n * 6 * taus.size / t_full / 1e6:.0f} M sample-τ/s)")


if __name__ == "__main__":
    main()
