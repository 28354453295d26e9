"""Aggregates across tasks, computed by ``rliable`` (Agarwal et al., NeurIPS 2021).

Every function takes scores as rliable does, one matrix per method of ``runs x tasks`` (a run
is a seed), and returns rliable's point estimate with its 95% stratified-bootstrap interval:
seeds are resampled within each task, so a task with more spread widens the interval and no
task is dropped. The interquartile mean (the mean of the middle half of all runs' scores) is
rliable's recommended aggregate: less swayed by one outlying run than the mean, using more of
the runs than the median. The probability of improvement is, averaged over tasks, the chance
that a run of one method scores above a run of the other (ties count half).

The bootstrap draws from a generator seeded here (``SEED``), so a rebuilt report gives the
same numbers byte for byte; rliable's performance profile takes no generator and draws from
numpy's global one, which is seeded for that call and then restored.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import trim_mean

from nnpolicy.errors import NNPolicyError

REPS = 2000
"""Bootstrap resamples per interval (rliable's default for profiles)."""
SEED = 0
EXTRA = "stats"
"""The extra that installs rliable."""


@dataclass(frozen=True)
class Estimate:
    """A point estimate and its 95% stratified-bootstrap interval."""

    value: float
    low: float
    high: float


def rliable() -> tuple[Any, Any]:
    """Rliable's ``library`` and ``metrics`` modules, or one line saying which extra to install."""
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise NNPolicyError(
            f"aggregates across tasks need rliable ({error}); install it with "
            f"pip install 'nnpolicy[{EXTRA}]'"
        ) from None
    return library, metrics


def require() -> None:
    """Refuse, in one line naming the extra, when rliable is missing: called before a command
    runs anything whose report needs it, so that no run is wasted.
    """
    rliable()


def _matrix(name: str, scores: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    array = np.asarray(scores, dtype=np.float64)
    if array.ndim != 2 or 0 in array.shape:
        raise NNPolicyError(f"{name}: expected a runs x tasks matrix, got shape {array.shape}")
    if np.isnan(array).any():
        raise NNPolicyError(f"{name}: a score is NaN; every run needs a score on every task")
    return array


@contextmanager
def _global_seed(seed: int) -> Iterator[None]:
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _estimates(
    scores: Mapping[str, Any], function: Callable[..., Any]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The interval estimates of rliable, each method drawn afresh from ``SEED``, so that a
    method's interval does not depend on which others are in the report.
    """
    library, _ = rliable()
    found = {}
    for name, score in scores.items():
        # arch 7 no longer honours the RandomState rliable hands it and draws from numpy's
        # global generator: seed both, and restore the global one after
        with _global_seed(SEED), warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            values, intervals = library.get_interval_estimates(
                {name: score}, function, reps=REPS, random_state=np.random.RandomState(SEED)
            )
        found[name] = (np.atleast_1d(values[name]), intervals[name])
    return found


def iqm(scores: Mapping[str, np.ndarray]) -> dict[str, Estimate]:
    """The interquartile mean of each method's ``runs x tasks`` scores."""
    _, metrics = rliable()
    matrices = {name: _matrix(name, value) for name, value in scores.items()}
    found = _estimates(matrices, lambda s: np.array([metrics.aggregate_iqm(s)]))
    return {
        name: Estimate(float(value[0]), float(interval[0, 0]), float(interval[1, 0]))
        for name, (value, interval) in found.items()
    }


def improvement(pairs: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, Estimate]:
    """For each named pair ``(x, y)`` of ``runs x tasks`` scores on the same tasks, the
    probability that a run of ``x`` scores above one of ``y``, averaged over tasks.
    """
    checked = {}
    for name, (x, y) in pairs.items():
        x, y = _matrix(name, x), _matrix(name, y)
        if x.shape[1] != y.shape[1]:
            raise NNPolicyError(f"{name}: the two methods' scores cover different task counts")
        checked[name] = (x, y)
    found = _estimates(checked, probability_of_improvement)
    return {
        name: Estimate(float(value[0]), float(interval[0].item()), float(interval[1].item()))
        for name, (value, interval) in found.items()
    }


def iqm_curves(curves: Mapping[str, np.ndarray]) -> dict[str, tuple[np.ndarray, ...]]:
    """Sample efficiency: for each method's ``runs x tasks x points`` scores, the interquartile
    mean at each point with its interval, as ``(value, low, high)`` arrays.
    """
    arrays = {name: np.asarray(value, dtype=np.float64) for name, value in curves.items()}
    for name, array in arrays.items():
        if array.ndim != 3 or 0 in array.shape or np.isnan(array).any():
            raise NNPolicyError(f"{name}: expected runs x tasks x points scores, no NaN")

    found = _estimates(arrays, iqm_per_point)
    return {name: (value, interval[0], interval[1]) for name, (value, interval) in found.items()}


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """Rliable's ``metrics.probability_of_improvement`` (the Mann-Whitney U statistic over the
    run pairs of each task, averaged over tasks), computed on all tasks at once: rliable's own
    calls SciPy once per task and resample, 15 s for 5 tasks at 2,000 resamples on 2 cores.
    ``tests/analysis/test_aggregates.py`` checks the two agree.
    """
    above = x[:, None, :] > y[None, :, :]
    tied = x[:, None, :] == y[None, :, :]
    return float(np.mean(above.mean(axis=(0, 1)) + 0.5 * tied.mean(axis=(0, 1))))


def iqm_per_point(scores: np.ndarray) -> np.ndarray:
    """Rliable's ``metrics.aggregate_iqm`` (a 25% trimmed mean of every run and task) at each
    point of ``runs x tasks x points`` scores, in one call rather than one per point.
    """
    flat = np.moveaxis(scores, -1, 0).reshape(scores.shape[-1], -1)
    return np.asarray(trim_mean(flat, proportiontocut=0.25, axis=1))


def profiles(
    scores: Mapping[str, np.ndarray], taus: np.ndarray
) -> dict[str, tuple[np.ndarray, ...]]:
    """Performance profiles: for each method, the share of its runs (over every task) scoring
    above each of ``taus``, with its interval, as ``(share, low, high)`` arrays.
    """
    library, _ = rliable()
    matrices = {name: _matrix(name, value) for name, value in scores.items()}
    found: dict[str, tuple[np.ndarray, ...]] = {}
    for name, matrix in matrices.items():
        with _global_seed(SEED), warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            shares, intervals = library.create_performance_profile({name: matrix}, taus, reps=REPS)
        found[name] = (shares[name], intervals[name][0], intervals[name][1])
    return found


def points_of(curve: Sequence[float], fractions: Sequence[float] | np.ndarray) -> list[float]:
    """A run's curve read at ``fractions`` of its length (the iteration at or after each), so
    that tasks of different budgets line up on one axis.
    """
    values = list(curve)
    if not values:
        raise NNPolicyError("a run with no iteration has no curve to read")
    return [values[max(0, int(np.ceil(f * len(values))) - 1)] for f in fractions]
