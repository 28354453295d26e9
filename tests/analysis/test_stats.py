import math

import numpy as np
import pytest

from nnpolicy.analysis.stats import (
    curve_band,
    final_value,
    first_iteration_reaching,
    mean_ci,
    median_ci,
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
