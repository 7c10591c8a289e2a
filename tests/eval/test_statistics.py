"""Bootstrap intervals and the sign test: known answers and invariants."""

import numpy as np
import pytest
from scipy.stats import norm

from footnav.errors import DataError
from footnav.eval.statistics import bootstrap_interval, sign_test


def test_sign_test_known_answers():
    # 9 wins of 10: P(X >= 9) + P(X <= 1) = 22 / 1024
    assert sign_test(9, 1) == pytest.approx(22 / 1024)
    assert sign_test(6, 0) == pytest.approx(2 / 64)
    assert sign_test(5, 5) == pytest.approx(1.0)
    assert sign_test(0, 0) == 1.0
    assert sign_test(3, 7) == pytest.approx(sign_test(7, 3))
    with pytest.raises(DataError, match="counts"):
        sign_test(-1, 2)


def test_bootstrap_median_interval_matches_the_normal_theory_width():
    # the median of n normal samples has σ ≈ 1.2533 σ_x / √n; the 95 % percentile
    # interval is then ≈ ±1.96 of that around the sample median
    x = np.random.default_rng(1).normal(2.0, 1.0, 400)
    lo, hi = bootstrap_interval(x, resamples=4000)
    assert lo < np.median(x) < hi
    width = 2 * norm.ppf(0.975) * 1.2533 / np.sqrt(len(x))
    assert hi - lo == pytest.approx(width, rel=0.25)


def test_bootstrap_is_deterministic_and_bounded_by_the_data():
    x = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0])
    a = bootstrap_interval(x, seed=3)
    assert a == bootstrap_interval(x, seed=3)
    assert x.min() <= a[0] <= a[1] <= x.max()
    assert bootstrap_interval(np.full(5, 0.25)) == (0.25, 0.25)


def test_bootstrap_keeps_rows_paired():
    # b is a + 1 on every recording: a paired difference never varies
    a = np.random.default_rng(2).normal(size=30)
    pair = np.column_stack([a, a + 1.0])
    lo, hi = bootstrap_interval(pair, lambda s: np.median(s[..., 1] - s[..., 0], axis=-1))
    assert lo == pytest.approx(1.0) and hi == pytest.approx(1.0)


@pytest.mark.parametrize("bad, match", [(np.array([]), "non-empty"), (np.array([1.0, np.nan]), "finite"),
                                        (np.zeros((2, 2, 2)), "non-empty")])
def test_bootstrap_rejects_bad_input(bad, match):
    with pytest.raises(DataError, match=match):
        bootstrap_interval(bad)
    with pytest.raises(DataError, match="level"):
        bootstrap_interval(np.ones(3), level=1.5)


def test_paired_gain_known_answer_and_dropped_pairs():
    from footnav.eval.statistics import paired_gain

    # gains 50, 0, -100 %; the None pair and the pair with b = 0 are dropped
    p = paired_gain([1.0, 2.0, 4.0, None, 1.0], [2.0, 2.0, 2.0, 1.0, 0.0])
    assert (p["wins"], p["losses"], p["n"]) == (1, 1, 3)
    assert p["median_gain_pct"] == pytest.approx(0.0)
    assert p["sign_test_p"] == pytest.approx(1.0)
    assert -100.0 <= p["gain_interval_pct"][0] <= 0.0 <= p["gain_interval_pct"][1] <= 50.0
    assert paired_gain([None], [1.0]) is None


def test_lower_first_puts_the_lower_errors_first_and_divides_by_the_worse():
    from footnav.eval.statistics import gain_text, lower_first

    p = lower_first("graph", [2.0, 4.0, 3.0], "ekf", [1.0, 2.0, 1.0])
    assert (p["a"], p["b"], p["wins"], p["losses"]) == ("ekf", "graph", 3, 0)
    assert p["median_gain_pct"] == pytest.approx(50.0)  # (2-1)/2, (4-2)/4, (3-1)/3 → median 50
    assert gain_text(p) == "ekf is 50.0 % lower than graph"
    assert lower_first("a", [None], "b", [1.0]) is None


def test_errors_that_swap_order_are_written_as_neither_lower():
    """Before: "pns is -10.0 % lower than ekf". (B - A)/B over 0.27 and 1.93: +73 and
    -93 % (median -10 %); the other way, -270 and +48 % (median -111 %)."""
    from footnav.eval.statistics import gain_text, lower_first

    p = lower_first("pns", [0.27, 1.93], "ekf", [1.0, 1.0])
    assert p["undecided"] and p["median_gain_pct"] < 0
    assert gain_text(p) == "neither pns nor ekf is lower (the median of (B - A)/B is negative both ways)"
    assert "undecided" not in lower_first("pns", [0.5, 0.9], "ekf", [1.0, 1.0])
