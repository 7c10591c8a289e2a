"""How sure a comparison over a set of recordings is: bootstrap intervals and the sign test.

A median over tens of walks moves by several millimetres when one walk is swapped
for another (``benchmarks/sensitivity_pyshoe.py``; the interval measured there is in
docs/results/graph-smoother.md). So a comparison reports, beside its median:

* :func:`bootstrap_interval`: the percentile interval of a statistic over
  recordings resampled with replacement (Efron's percentile bootstrap; paired
  when the rows hold several estimators' values for the same recording);
* :func:`paired_gain`: both, for one estimator's errors against another's;
* :func:`sign_test`: the exact two-sided binomial test of "a is better on as
  many recordings as b" from the wins and losses (ties dropped), which assumes
  nothing about the size of the differences.

Both are deterministic: the bootstrap draws from a seeded generator.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.stats import binomtest

from footnav.errors import DataError

#: resamples of :func:`bootstrap_interval` unless told
BOOTSTRAP_RESAMPLES = 4000


def bootstrap_interval(
    values,
    statistic: Callable[[np.ndarray], np.ndarray] = lambda x: np.median(x, axis=-1),
    level: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> tuple[float, float]:
    """(low, high): the central ``level`` percentile interval of ``statistic`` over
    bootstrap resamples of ``values``.

    ``values`` is (n,) or (n, m): rows are recordings and are resampled whole, so
    an (n, m) array keeps each recording's m values paired. ``statistic`` maps a
    (resamples, n[, m]) array to (resamples,) values (the default: the median of
    an (n,) sample along its last axis).
    """
    x = np.asarray(values, float)
    if x.ndim not in (1, 2) or len(x) == 0:
        raise DataError(f"bootstrap: need a non-empty (n,) or (n, m) array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise DataError("bootstrap: the values must be finite (drop the recordings without a score first)")
    if not 0 < level < 1:
        raise DataError(f"bootstrap: level must be in (0, 1), got {level!r}")
    idx = np.random.default_rng(seed).integers(0, len(x), size=(int(resamples), len(x)))
    s = np.asarray(statistic(x[idx]), float)
    tail = 50.0 * (1.0 - level)
    return float(np.percentile(s, tail)), float(np.percentile(s, 100.0 - tail))


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value of ``wins`` against ``losses`` (ties
    excluded beforehand); 1.0 when there is nothing to test."""
    if wins < 0 or losses < 0:
        raise DataError(f"sign test: counts must be >= 0, got {wins}, {losses}")
    n = int(wins) + int(losses)
    if n == 0:
        return 1.0
    return float(binomtest(int(wins), n, 0.5).pvalue)


def paired_gain(a, b) -> dict | None:
    """How error values ``a`` fare against ``b`` on the same recordings (pairs with
    a missing value or ``b <= 0`` dropped): ``wins`` (a lower), ``losses``, ``n``,
    ``median_gain_pct`` = median of ``100 (1 - a/b)``, ``gain_interval_pct`` its
    95 % bootstrap interval and ``sign_test_p``; None without a usable pair."""
    pairs = [(float(x), float(y)) for x, y in zip(a, b)
             if x is not None and y is not None and np.isfinite(x) and np.isfinite(y) and y > 0]
    if not pairs:
        return None
    va, vb = np.array(pairs).T
    gains = 100.0 * (1.0 - va / vb)
    wins, losses = int(np.sum(va < vb)), int(np.sum(va > vb))
    return {"wins": wins, "losses": losses, "n": len(gains), "median_gain_pct": float(np.median(gains)),
            "gain_interval_pct": bootstrap_interval(gains), "sign_test_p": sign_test(wins, losses)}


def lower_first(a: str, va, b: str, vb) -> dict | None:
    """:func:`paired_gain` of two named estimators, ordered so that ``"a"`` is the
    one with the lower errors (its median gain ``median_gain_pct`` = median over
    recordings of ``100 (b - a) / b`` is >= 0): every gain then reads one way,
    :func:`gain_text`. Adds ``"a"`` and ``"b"`` (and ``"undecided"`` when the median
    is negative both ways); None without a usable pair."""
    p = paired_gain(va, vb)
    if p is not None and p["median_gain_pct"] < 0:
        q = paired_gain(vb, va)
        if q is not None and q["median_gain_pct"] >= 0:
            return {"a": b, "b": a, **q}
        # (B - A)/B has a negative median both ways (errors that swap order between
        # recordings): neither is lower, and gain_text says so
        return {"a": a, "b": b, **p, "undecided": True}
    return None if p is None else {"a": a, "b": b, **p}


def gain_text(p: dict) -> str:
    """``"A is X % lower than B"`` for a :func:`lower_first` result (X = the median
    over recordings of (B - A)/B, in %). The one wording of a gain in the verdict,
    the report's pair table and the bench summary."""
    if p.get("undecided"):
        return f"neither {p['a']} nor {p['b']} is lower (the median of (B - A)/B is negative both ways)"
    return f"{p['a']} is {p['median_gain_pct']:.1f} % lower than {p['b']}"


__all__ = ["BOOTSTRAP_RESAMPLES", "bootstrap_interval", "gain_text", "lower_first", "paired_gain", "sign_test"]
