"""Metrics of runs and their confidence intervals across seeds (pure functions)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.stats import bootstrap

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
"""A curve is flat when its last ``FLAT_WINDOW`` iterations gain less than ``FLAT_GAIN`` over the
``FLAT_WINDOW`` before them (mean over seeds, with the interval including no gain)."""
FLAT_GAIN = 0.02


def flatness(curve: Sequence[float], window: int = FLAT_WINDOW) -> float:
    """Mean of the last ``window`` values minus the mean of the ``window`` before (NaN if short)."""
    if len(curve) < 2 * window:
        return float("nan")
    values = list(curve)
    return float(np.mean(values[-window:]) - np.mean(values[-2 * window : -window]))


def is_flat(mean: float, low: float, high: float) -> bool:
    """Whether a gain (mean over seeds and its interval) counts as a flat curve."""
    return abs(mean) < FLAT_GAIN and low <= 0.0 <= high


def first_iteration_reaching(rows: Sequence[dict[str, float]], level: float) -> float:
    """The first iteration whose evaluation success reached ``level``, or NaN if none did."""
    for row in rows:
        if row["eval_success_rate"] >= level:
            return float(row["iteration"])
    return float("nan")


def mean_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Mean of per-seed ``values`` with a percentile-bootstrap confidence interval.

    ``values`` must be one number per seed (a 1-D sequence); NaNs are an error, so that a seed
    that never reached a level is counted by the caller rather than silently dropped.
    """
    return _bootstrap_ci(values, np.mean, "mean_ci", confidence)


def median_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Median of per-seed ``values`` with a percentile-bootstrap confidence interval.

    ``values`` as for ``mean_ci``.
    """
    return _bootstrap_ci(values, np.median, "median_ci", confidence)


def _bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[..., Any],
    name: str,
    confidence: float,
) -> tuple[float, float, float]:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or len(array) == 0:
        raise NNPolicyError(f"expected one value per seed (a 1-D list), got shape {array.shape}")
    if np.isnan(array).any():
        raise NNPolicyError(f"{name} got NaN values; count or drop them before")
    value = float(statistic(array))
    if len(array) < 2 or np.all(array == array[0]):
        return value, value, value
    result = bootstrap(
        (array,),
        statistic,
        confidence_level=confidence,
        n_resamples=2000,
        method="percentile",
        random_state=np.random.default_rng(0),
    )
    return value, float(result.confidence_interval.low), float(result.confidence_interval.high)


def curve_band(
    curves: Sequence[Sequence[float]], confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-iteration mean and interval of seeds' curves (truncated to the shortest)."""
    if not curves:
        raise NNPolicyError("no curves to summarise")
    length = min(len(curve) for curve in curves)
    matrix = np.array([list(curve)[:length] for curve in curves])  # seeds x iterations
    stats = [mean_ci(matrix[:, i], confidence) for i in range(length)]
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
