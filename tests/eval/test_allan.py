"""Allan deviation: against a direct implementation of the definition and against
noise processes whose curves are known in closed form (see tests/eval/noise_synth)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from footnav.errors import DataError
from footnav.eval.allan import BIAS_INSTABILITY_FACTOR, allan_deviation, default_taus, fit_noise_terms
from tests.eval.noise_synth import flicker_noise, rate_random_walk, white_noise


def _adev_by_definition(x: np.ndarray, fs: float, m: int) -> float:
    """Overlapping ADEV as written in textbooks: averages of m samples starting at
    every k, half the mean squared difference of averages m samples apart."""
    n = len(x)
    means = np.array([x[k : k + m].mean() for k in range(n - m + 1)])
    diffs = means[m:] - means[:-m]
    return math.sqrt(0.5 * np.mean(diffs**2))


def test_matches_the_definition_on_random_data():
    rng = np.random.default_rng(3)
    x = rng.normal(size=600) + np.cumsum(rng.normal(size=600)) * 0.05
    fs = 50.0
    ms = [1, 2, 3, 7, 20, 99, 250, 299]
    taus, adev = allan_deviation(x, fs, taus=np.array(ms) / fs)
    np.testing.assert_array_equal(np.round(taus * fs).astype(int), ms)
    expected = [_adev_by_definition(x, fs, m) for m in ms]
    np.testing.assert_allclose(adev, expected, rtol=1e-9)


def test_columns_are_independent_and_offset_and_scale_behave():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(5000, 3))
    taus, adev = allan_deviation(x, 100.0)
    for j in range(3):
        _, one = allan_deviation(x[:, j], 100.0)
        np.testing.assert_allclose(adev[:, j], one)
    _, shifted = allan_deviation(3.0 * x + 42.0, 100.0)
    np.testing.assert_allclose(shifted, 3.0 * adev, rtol=1e-9)


def test_default_taus_span_one_sample_to_half_the_record():
    taus = default_taus(10_001, 100.0)
    assert taus[0] == pytest.approx(0.01)
    assert taus[-1] == pytest.approx(50.0)
    assert np.all(np.diff(taus) > 0)
    assert 60 <= taus.size <= 80  # ~20 per decade over 3.7 decades


def test_white_noise_follows_minus_half_slope():
    rng = np.random.default_rng(5)
    fs, n, density = 200.0, 400_000, 2e-3
    x = white_noise(rng, n, fs, density)
    taus, adev = allan_deviation(x, fs)
    # Overlapping ADEV of white noise has about 1.5·N/m degrees of freedom, so a
    # relative standard deviation of 1/√(3 N/m); allow 4 of those per point.
    reliable = taus < n / fs / 100
    tol = 4.0 / np.sqrt(3.0 * n / (taus[reliable] * fs))
    ratio = adev[reliable] * np.sqrt(taus[reliable]) / density
    assert np.all(np.abs(ratio - 1.0) < tol), ratio
    for method in ("lsq", "slope"):
        terms = fit_noise_terms(taus, adev, n_samples=n, fs=fs, method=method)
        assert terms.white == pytest.approx(density, rel=0.04), method


def test_flicker_floor_integral_is_ln2():
    """The closed form used by noise_synth.flicker_noise: ∫₀^∞ sin⁴x/x³ dx = ln 2."""
    parts = [quad(lambda x: np.sin(x) ** 4 / x**3, a, a + np.pi, limit=200)[0]
             for a in np.arange(0.0, 2000 * np.pi, np.pi)]
    assert sum(parts) == pytest.approx(math.log(2.0), rel=1e-6)
    assert BIAS_INSTABILITY_FACTOR == pytest.approx(math.sqrt(2 * math.log(2) / math.pi))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_white_plus_bias_instability_recovered_within_10_percent(seed):
    rng = np.random.default_rng(seed)
    fs, n = 100.0, 2**19  # 87 min
    density, bias = 1e-3, 1.5e-3
    x = white_noise(rng, n, fs, density) + flicker_noise(rng, n, fs, bias)
    taus, adev = allan_deviation(x, fs)
    terms = fit_noise_terms(taus, adev, n_samples=n, fs=fs)
    assert terms.white == pytest.approx(density, rel=0.10)
    assert terms.bias_instability == pytest.approx(bias, rel=0.10)
    # The floor itself sits near 0.664 B where white noise has faded.
    flat = (taus > 30) & (taus < 60)
    assert np.median(adev[flat]) == pytest.approx(BIAS_INSTABILITY_FACTOR * bias, rel=0.15)


def test_rate_random_walk_plus_half_slope():
    rng = np.random.default_rng(7)
    fs, n = 100.0, 2**19
    density, k = 1e-3, 1e-4
    x = white_noise(rng, n, fs, density) + rate_random_walk(rng, n, fs, k)
    taus, adev = allan_deviation(x, fs)
    terms = fit_noise_terms(taus, adev, n_samples=n, fs=fs)
    assert terms.white == pytest.approx(density, rel=0.05)
    # A random walk's ADEV at long τ scatters (few clusters): 35 % is its spread
    # over seeds on 87 min of data.
    assert terms.rate_random_walk == pytest.approx(k, rel=0.35)
    assert terms.tau_min == pytest.approx(math.sqrt(3) * density / k, rel=0.5)
    slope_terms = fit_noise_terms(taus, adev, n_samples=n, fs=fs, method="slope")
    assert slope_terms.rate_random_walk == pytest.approx(k, rel=0.5)


def test_model_curve_matches_fitted_data():
    rng = np.random.default_rng(8)
    fs, n = 100.0, 2**18
    x = white_noise(rng, n, fs, 1e-3) + flicker_noise(rng, n, fs, 2e-3)
    taus, adev = allan_deviation(x, fs)
    terms = fit_noise_terms(taus, adev, n_samples=n, fs=fs)
    use = taus < n / fs / 200
    np.testing.assert_allclose(terms.model_adev(taus[use]), adev[use], rtol=0.08)


def test_bad_input_is_a_data_error():
    x = np.ones(100)
    x[37] = np.nan
    with pytest.raises(DataError, match="sample 37"):
        allan_deviation(x, 100.0)
    with pytest.raises(DataError, match="at least 3"):
        allan_deviation(np.ones(2), 100.0)
    with pytest.raises(DataError, match="sample rate"):
        allan_deviation(np.ones(10), 0.0)
    with pytest.raises(DataError, match="too few"):
        fit_noise_terms(np.array([0.1, 0.2]), np.array([1.0, 0.5]))
