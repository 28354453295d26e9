"""Metrics of runs and their confidence intervals across seeds (pure functions)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.stats import binom
from scipy.stats import t as t_distribution

from nnpolicy.errors import NNPolicyError

FINAL_ITERATIONS = 3
"""A run's final value is the mean of its last iterations, which steadies 100-episode noise."""


def final_value(
    rows: Sequence[dict[str, float]], column: str, last: int = FINAL_ITERATIONS
) -> float:
    """Mean of ``column`` over the last ``last`` iterations of one run."""
    if not rows:
        raise NNPolicyError("a run with no finished iteration has no final value")
    return float(np.mean([row[column] for row in rows[-last:]]))


FLAT_WINDOW = 5
FLAT_GAIN = 0.02
"""A curve is flat when the gain of its last ``FLAT_WINDOW`` iterations over the
``FLAT_WINDOW`` before is shown to lie within ``FLAT_GAIN`` of zero: an equivalence test (two
one-sided t-tests at 5%, so the 90% t-interval of the mean gain lies inside the margin), not a
failure to find a gain."""


def flatness(curve: Sequence[float], window: int = FLAT_WINDOW) -> float:
    """Mean of the last ``window`` values minus the mean of the ``window`` before (NaN if short)."""
    if len(curve) < 2 * window:
        return float("nan")
    values = list(curve)
    return float(np.mean(values[-window:]) - np.mean(values[-2 * window : -window]))


def gain_bounds(gains: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """The bounds the per-seed ``gains`` put on the mean gain: the 90% t-interval, each end a
    one-sided 95% bound.
    """
    _, low, high = mean_ci(gains, confidence=0.90)
    return low, high


def is_flat(low: float, high: float, margin: float = FLAT_GAIN) -> bool:
    """Whether ``gain_bounds`` show a curve flat: both within ``margin`` of no gain."""
    return -margin < low and high < margin


FLAT_RULE = (
    f"a curve is *flat* when that gain is shown to lie within {FLAT_GAIN} of zero: both ends of "
    "its 90% t-interval (two one-sided tests at 5%) inside the margin; the column gives those "
    "bounds, and *not shown* when they reach past it"
)
"""The sentence every report gives for its *flat* column."""
INTERVALS = "95% t-interval over seeds"
"""How every report names its per-task intervals."""


def flat_text(low: float, high: float, digits: int = 3) -> str:
    """How every page writes the equivalence test: ``yes [-0.012, +0.015]`` when the bounds lie
    within ``FLAT_GAIN``, ``not shown [-0.017, +0.041]`` when they do not.
    """
    verdict = "yes" if is_flat(low, high) else "not shown"
    return f"{verdict} [{low:+.{digits}f}, {high:+.{digits}f}]"


def first_iteration_reaching(rows: Sequence[dict[str, float]], level: float) -> float:
    """The first iteration whose evaluation success reached ``level``, or NaN if none did."""
    for row in rows:
        if row["eval_success_rate"] >= level:
            return float(row["iteration"])
    return float("nan")


def mean_ci(
    values: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    bounds: tuple[float, float] | None = None,
) -> tuple[float, float, float]:
    """Mean of per-seed ``values`` with its Student-t confidence interval.

    ``values`` must be one number per seed (a 1-D sequence); NaNs are an error, so that a seed
    that never reached a level is counted by the caller rather than silently dropped.
    ``bounds`` clips the interval to the values a metric can take (``RATE`` for a success
    rate), which keeps its coverage. The t-interval is used, not a percentile bootstrap, because
    at the 3 to 5 seeds of a run the bootstrap's interval is too narrow: on 5 normal values it
    covers the mean about 84% of the time, the t-interval 95% (``tests/analysis/test_stats.py``
    simulates both).
    """
    array = _per_seed(values, "mean_ci")
    value = float(np.mean(array))
    if len(array) < 2 or np.all(array == array[0]):
        return value, value, value
    half = float(t_distribution.ppf(0.5 + confidence / 2, len(array) - 1))
    half *= float(np.std(array, ddof=1)) / math.sqrt(len(array))
    low, high = value - half, value + half
    if bounds is not None:
        low, high = max(low, bounds[0]), min(high, bounds[1])
    return value, low, high


RATE = (0.0, 1.0)
"""The bounds of a success rate, for ``mean_ci`` and ``curve_band``."""
NORM = (0.0, math.inf)
"""The bounds of a norm."""


def median_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Median of per-seed ``values`` with its distribution-free order-statistic interval.

    The interval runs from the ``j``-th smallest value to the ``j``-th largest, with the largest
    ``j`` whose binomial coverage is at least ``confidence``; with too few values for that (5 or
    fewer at 95%) it is their whole range, whose coverage is ``1 - 2 / 2**n`` (94% at 5 seeds).
    ``values`` as for ``mean_ci``.
    """
    array = np.sort(_per_seed(values, "median_ci"))
    value = float(np.median(array))
    n = len(array)
    depth = 1
    while depth + 1 <= n // 2 and order_coverage(n, depth + 1) >= confidence:
        depth += 1
    return value, float(array[depth - 1]), float(array[n - depth])


def order_coverage(n: int, depth: int) -> float:
    """The chance that the ``depth``-th smallest and largest of ``n`` values bracket the median."""
    return float(binom.cdf(n - depth, n, 0.5) - binom.cdf(depth - 1, n, 0.5))


def _per_seed(values: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or len(array) == 0:
        raise NNPolicyError(f"expected one value per seed (a 1-D list), got shape {array.shape}")
    if np.isnan(array).any():
        raise NNPolicyError(f"{name} got NaN values; count or drop them before")
    return array


def curve_band(
    curves: Sequence[Sequence[float]],
    confidence: float = 0.95,
    bounds: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-iteration mean and interval (``mean_ci``) of seeds' curves, to the shortest."""
    if not curves:
        raise NNPolicyError("no curves to summarise")
    length = min(len(curve) for curve in curves)
    matrix = np.array([list(curve)[:length] for curve in curves])  # seeds x iterations
    stats = [mean_ci(matrix[:, i], confidence, bounds) for i in range(length)]
    mean, low, high = (np.array(column) for column in zip(*stats, strict=True))
    return mean, low, high


def interval_text(
    mean: float | None, low: float | None, high: float | None, digits: int = 2, signed: bool = False
) -> str:
    """How every page writes a value with its interval: ``0.58 [0.48, 0.67]``.

    ``signed`` writes a sign on each number (a difference: ``+0.120 [+0.050, +0.190]``); a
    number that is None or NaN is written ``-``.
    """

    def number(value: float | None) -> str:
        if value is None or math.isnan(value):
            return "-"
        return f"{value:{'+' if signed else ''}.{digits}f}"

    return f"{number(mean)} [{number(low)}, {number(high)}]"
