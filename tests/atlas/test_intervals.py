"""Jeffreys intervals, standard errors, instances to decide and verdicts (wedgemc.atlas.intervals/verdicts).

Coverage is checked on simulated Bernoulli cells against the coverage computed exactly
from the binomial distribution, with a tolerance of five binomial standard deviations of
the simulation size (a seeded run that fails is a real discrepancy, not bad luck).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from wedgemc.atlas.intervals import binomial_interval, instances_to_decide, mean_standard_error
from wedgemc.atlas.verdicts import (
    STUCK_FREE, STUCK_PRONE, UNDETERMINED, cell_verdicts, fewest_to_certify, verdicts_from_counts,
)

CELLS = 200_000  # simulated cells per case


def simulation_tolerance(coverage: float, cells: int = CELLS) -> float:
    """Five standard deviations of an empirical coverage over ``cells`` independent cells."""
    return 5.0 * math.sqrt(coverage * (1.0 - coverage) / cells)


def interval_of_each_cell(k: np.ndarray, n: int, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The interval of every simulated cell (looked up: k takes only n + 1 values)."""
    low, high = binomial_interval(np.arange(n + 1), n, confidence)
    return low[k], high[k]


def exact_coverage(p: float, n: int, confidence: float) -> float:
    """P(low <= p <= high) summed over the binomial distribution of k."""
    k = np.arange(n + 1)
    low, high = binomial_interval(k, n, confidence)
    return float(stats.binom.pmf(k, n, p)[(low <= p) & (p <= high)].sum())


@pytest.mark.parametrize("n", [1, 5, 16, 50, 400])
@pytest.mark.parametrize("confidence", [0.8, 0.95, 0.99])
def test_coverage_averaged_over_the_jeffreys_prior_is_nominal(n, confidence):
    # With p drawn from the Jeffreys prior Beta(1/2, 1/2) the equal-tailed posterior interval
    # covers p with probability `confidence` exactly; the convention low = 0 at k = 0 and
    # high = 1 at k = n adds (1 - confidence)/2 of the prior mass of those two outcomes.
    rng = np.random.default_rng(n * 1000 + int(confidence * 100))
    p = rng.beta(0.5, 0.5, CELLS)
    k = rng.binomial(n, p)
    low, high = interval_of_each_cell(k, n, confidence)
    empirical = float(np.mean((low <= p) & (p <= high)))
    ends = stats.betabinom.pmf(0, n, 0.5, 0.5) + stats.betabinom.pmf(n, n, 0.5, 0.5)
    expected = confidence + (1.0 - confidence) / 2.0 * ends
    assert abs(empirical - expected) < simulation_tolerance(expected), (empirical, expected)


@pytest.mark.parametrize("p, n", [(0.02, 16), (0.05, 16), (0.3, 16), (0.05, 64), (0.5, 64), (0.01, 400)])
def test_simulated_coverage_matches_the_exact_binomial_coverage(p, n):
    rng = np.random.default_rng(int(p * 1000) + n)
    k = rng.binomial(n, p, CELLS)
    low, high = interval_of_each_cell(k, n, 0.95)
    empirical = float(np.mean((low <= p) & (p <= high)))
    exact = exact_coverage(p, n, 0.95)
    assert abs(empirical - exact) < simulation_tolerance(exact)
    # Pointwise coverage oscillates with p (k is discrete) but stays near the nominal level.
    assert exact > 0.87


def test_coverage_averaged_over_p_is_close_to_nominal():
    for n in (5, 16, 64, 256):
        mean = np.mean([exact_coverage(p, n, 0.95) for p in np.linspace(0.005, 0.995, 199)])
        assert abs(mean - 0.95) < 0.01, (n, mean)


def test_closed_form_at_one_instance():
    # Beta(3/2, 1/2) has the CDF (2/pi) (asin(sqrt x) - sqrt(x (1 - x))): the lower bound for
    # 1 of 1 solves CDF = 2.5 %; by symmetry the upper bound for 0 of 1 is 1 minus it.
    def cdf(x: float) -> float:
        return 2.0 / math.pi * (math.asin(math.sqrt(x)) - math.sqrt(x * (1.0 - x)))

    low, high = binomial_interval(1, 1, 0.95)
    assert high == 1.0 and cdf(float(low)) == pytest.approx(0.025, abs=1e-12)
    low0, high0 = binomial_interval(0, 1, 0.95)
    assert low0 == 0.0 and float(high0) == pytest.approx(1.0 - float(low), abs=1e-12)
    assert float(low) == pytest.approx(0.14674632, abs=1e-7)


def test_edges_symmetry_and_nesting():
    n = np.array([1, 2, 16, 16, 16, 1000])
    k = np.array([0, 2, 0, 7, 16, 500])
    low, high = binomial_interval(k, n, 0.95)
    assert low[0] == 0 and low[2] == 0 and high[1] == 1 and high[4] == 1
    assert np.all((0 <= low) & (low <= k / n) & (k / n <= high) & (high <= 1))
    low_m, high_m = binomial_interval(n - k, n, 0.95)
    np.testing.assert_allclose(low, 1 - high_m, atol=1e-12)
    wide_low, wide_high = binomial_interval(k, n, 0.99)
    narrow_low, narrow_high = binomial_interval(k, n, 0.5)
    assert np.all(wide_low <= low) and np.all(low <= narrow_low)
    assert np.all(narrow_high <= high) and np.all(high <= wide_high)
    # Large n: the normal approximation p +- z sqrt(p (1 - p) / n).
    z = stats.norm.ppf(0.975)
    assert float(high[-1] - low[-1]) == pytest.approx(2 * z * math.sqrt(0.25 / 1000), rel=2e-3)


def test_empty_cells_and_bad_confidence():
    low, high = binomial_interval(np.array([0, 0]), np.array([0, 3]), 0.95)
    assert np.isnan(low[0]) and np.isnan(high[0]) and low[1] == 0
    for bad in (0.0, 1.0, -0.5, 95):
        with pytest.raises(ValueError, match="confidence"):
            binomial_interval(1, 2, bad)


def test_standard_error_of_the_mean():
    rng = np.random.default_rng(5)
    values = rng.normal(3.0, 2.0, 37)
    se = mean_standard_error(values.sum(), (values**2).sum(), len(values))
    assert float(se) == pytest.approx(values.std(ddof=1) / math.sqrt(len(values)), rel=1e-10)
    assert np.isnan(mean_standard_error(4.0, 16.0, 1)) and np.isnan(mean_standard_error(0.0, 0.0, 0))
    assert float(mean_standard_error(6.0, 12.0, 3)) == 0.0  # three equal values, rounding clipped


@pytest.mark.parametrize("share, threshold", [(0.0, 0.05), (0.2, 0.05), (0.03, 0.05), (0.07, 0.05), (1.0, 0.5)])
def test_instances_to_decide_is_the_smallest_deciding_size(share, threshold):
    n = instances_to_decide(share, threshold, 0.95)
    assert n is not None

    def decided(m: int) -> bool:
        low, high = binomial_interval(share * m, m, 0.95)
        return bool(high < threshold or low > threshold)

    assert decided(n) and not decided(n - 1)


def test_instances_to_decide_gives_up_on_the_threshold():
    assert instances_to_decide(0.05, 0.05) is None
    assert instances_to_decide(0.0, 0.0) is None  # low is 0 at k = 0: never above 0
    assert instances_to_decide(0.0500001, 0.05) is None  # beyond the search limit
    assert fewest_to_certify(0.05, 0.95) == 49  # 0 of 49 has a Jeffreys upper bound below 5 %
    assert fewest_to_certify(0.0) is None


def test_verdict_rule():
    low = np.array([0.0, 0.01, 0.06, 0.04, np.nan])
    high = np.array([0.04, 0.2, 0.3, 0.05, np.nan])
    count = np.array([60, 10, 10, 500, 0])
    assert cell_verdicts(low, high, count, 0.05).tolist() == [STUCK_FREE, UNDETERMINED, STUCK_PRONE,
                                                               UNDETERMINED, None]
    # 0 of 16 reaches 14 %: not stuck-free at 5 %; 0 of 64 is.
    assert verdicts_from_counts(np.array([0, 0, 16, 3]), np.array([16, 64, 16, 64]), 0.05).tolist() == [
        UNDETERMINED, STUCK_FREE, STUCK_PRONE, UNDETERMINED]
