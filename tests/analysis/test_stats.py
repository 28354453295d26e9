import math

import numpy as np
import pytest

from nnpolicy.analysis.stats import (
    FLAT_GAIN,
    RATE,
    curve_band,
    final_value,
    first_iteration_reaching,
    flat_text,
    gain_bounds,
    is_flat,
    mean_ci,
    median_ci,
    order_coverage,
)
from nnpolicy.errors import NNPolicyError


def rows(values):
    return [{"iteration": i + 1, "eval_success_rate": v} for i, v in enumerate(values)]


def test_final_value_and_first_iteration_reaching():
    run = rows([0.1, 0.6, 0.95, 0.8, 0.9])
    assert final_value(run, "eval_success_rate") == pytest.approx((0.95 + 0.8 + 0.9) / 3)
    assert first_iteration_reaching(run, 0.5) == 2
    assert first_iteration_reaching(run, 0.9) == 3
    assert math.isnan(first_iteration_reaching(run, 0.99))


def test_mean_ci_brackets_the_mean_and_shrinks_with_agreement():
    mean, low, high = mean_ci([0.2, 0.4, 0.6, 0.8, 1.0])
    assert low < mean < high and mean == pytest.approx(0.6)
    assert mean_ci([0.5, 0.5, 0.5]) == (0.5, 0.5, 0.5)
    narrow = mean_ci([0.59, 0.6, 0.61, 0.6, 0.6])
    assert narrow[2] - narrow[1] < high - low


def test_median_ci_brackets_the_median():
    median, low, high = median_ci([1.0, 1.0, 4.0, 4.0, 5.0])
    assert median == 4.0 and low <= median <= high
    assert median_ci([4.0, 4.0]) == (4.0, 4.0, 4.0)
    with pytest.raises(NNPolicyError, match="NaN"):
        median_ci([1.0, float("nan")])


def test_mean_ci_validates_its_axis():
    with pytest.raises(NNPolicyError, match="one value per seed"):
        mean_ci(np.zeros((3, 4)))
    with pytest.raises(NNPolicyError, match="NaN"):
        mean_ci([0.1, float("nan")])


def test_curve_band_is_per_iteration_over_seeds():
    mean, low, high = curve_band([[0.0, 0.5, 1.0], [0.0, 0.7, 1.0, 1.0]])
    assert mean.tolist() == pytest.approx([0.0, 0.6, 1.0])
    assert np.all(low <= mean) and np.all(mean <= high)


def coverage(interval, draws: np.ndarray, truth: float) -> float:
    """The share of ``draws`` (one row of per-seed values each) whose interval holds ``truth``."""
    hits = 0
    for row in draws:
        _, low, high = interval(row)
        hits += low <= truth <= high
    return hits / len(draws)


def percentile_bootstrap(row: np.ndarray):
    """The interval the reports used before: a 2,000-resample percentile bootstrap of the mean
    (the same resamples for every row, which leaves the rows' coverage independent)."""
    rng = np.random.default_rng(1)
    means = row[rng.integers(0, len(row), (2000, len(row)))].mean(axis=1)
    return row.mean(), *np.quantile(means, [0.025, 0.975])


@pytest.mark.parametrize("seeds", [3, 5])
def test_the_t_interval_covers_the_mean_95_percent_of_the_time_at_our_seed_counts(seeds):
    draws = np.random.default_rng(seeds).normal(0.6, 0.05, (4000, seeds))
    assert 0.935 <= coverage(mean_ci, draws, 0.6) <= 0.965  # 3 standard errors of 4,000 draws


def test_the_percentile_bootstrap_it_replaced_covers_too_little_at_five_seeds():
    draws = np.random.default_rng(7).normal(0.6, 0.05, (1000, 5))
    assert coverage(percentile_bootstrap, draws, 0.6) < 0.90  # about 0.84


@pytest.mark.parametrize(
    ("a", "b", "least"),
    [(12, 8, 0.935), (18, 2, 0.91)],  # measured 0.950 and 0.923 (docs/results.md)
)
def test_the_t_interval_holds_on_success_rates_of_100_episodes_and_bounded(a, b, least):
    """Seeds whose own success chance varies (beta) and is measured on 100 episodes each; at
    a mean of 0.9 the skew near the bound costs the t-interval some coverage."""
    rng = np.random.default_rng(11)
    chances = rng.beta(a, b, (4000, 5))
    draws = rng.binomial(100, chances) / 100
    rates = lambda row: mean_ci(row, bounds=RATE)  # noqa: E731
    assert coverage(rates, draws, a / (a + b)) >= least
    assert coverage(percentile_bootstrap, draws[:1000], a / (a + b)) < 0.87  # 0.84, 0.82
    assert all(0.0 <= rates(row)[1] <= rates(row)[2] <= 1.0 for row in draws[:200])


def test_the_median_interval_is_the_range_at_five_seeds_and_covers_as_it_says():
    assert order_coverage(5, 1) == pytest.approx(1 - 2 / 32)
    rng = np.random.default_rng(3)
    assert median_ci([3.0, 1.0, 9.0, 4.0, 2.0]) == (3.0, 1.0, 9.0)
    draws = rng.exponential(1.0, (4000, 5))  # skewed, as iterations to a level are
    assert abs(coverage(median_ci, draws, math.log(2)) - 0.9375) <= 0.012
    ten = rng.exponential(1.0, (4000, 10))
    assert coverage(median_ci, ten, math.log(2)) >= 0.95 - 0.011
    assert median_ci(np.arange(10.0))[1:] == (1.0, 8.0)  # the 2nd from each end


def test_flat_is_an_equivalence_test_that_rarely_calls_a_real_gain_flat():
    rng = np.random.default_rng(5)
    at_margin = rng.normal(FLAT_GAIN, 0.01, (4000, 5))  # a gain as large as the margin
    called = np.mean([is_flat(*gain_bounds(row)) for row in at_margin])
    assert called <= 0.05 + 0.011
    steady = rng.normal(0.0, 0.004, (500, 5))  # a curve that truly stopped, seeds agreeing
    assert np.mean([is_flat(*gain_bounds(row)) for row in steady]) > 0.9
    noisy = [0.0, 0.03, -0.02, 0.04, -0.03]  # no gain found, but none ruled out either
    low, high = gain_bounds(noisy)
    assert low < 0.0 < high and not is_flat(low, high)
    assert flat_text(low, high).startswith("not shown [")
    assert flat_text(-0.01, 0.015) == "yes [-0.010, +0.015]"
