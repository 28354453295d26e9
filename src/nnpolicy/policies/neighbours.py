"""Actions from several neighbours, NN-1's choice among candidates, and its drift test.

Both are small pure functions of arrays, so that each rule can be checked on its own.
"""

from __future__ import annotations

import numpy as np


def combined_actions(
    actions: np.ndarray, squared_distances: np.ndarray, weighting: str
) -> np.ndarray:
    """One action per query from its neighbours' actions (b, k, act), nearest first.

    ``squared_distances`` (b, k) are the index's. uniform: the plain mean. inverse-distance:
    weights 1 / distance (Euclidean, the square root of the index's squared distances),
    normalised to sum to 1; when any neighbour of a query is at distance 0, those at
    distance 0 share the weight equally and the others get none. A weighted mean of actions
    inside the action space stays inside it.
    """
    count = actions.shape[1]
    if weighting == "uniform":
        weights = np.full(squared_distances.shape, 1.0 / count)
    else:
        distances = np.sqrt(np.maximum(np.asarray(squared_distances, dtype=np.float64), 0.0))
        exact = distances == 0.0
        inverse = 1.0 / np.where(exact, 1.0, distances)
        raw = np.where(exact.any(axis=1, keepdims=True), exact.astype(np.float64), inverse)
        weights = raw / raw.sum(axis=1, keepdims=True)
    return np.einsum("bk,bka->ba", weights, actions)


def drifted(
    observations: np.ndarray, stored: np.ndarray, inside: np.ndarray, threshold: float
) -> np.ndarray:
    """Which rows must re-retrieve: past their episode's end, or further than ``threshold``.

    ``observations`` and ``stored`` (b, obs) are already in the key space (key_scale);
    ``inside`` (b,) says whether the followed episode still has a stored step here. A row
    re-retrieves when the Euclidean distance is above ``threshold`` (0: whenever it is not
    exactly on the stored state).
    """
    squared = ((observations - stored) ** 2).sum(axis=1)
    return ~inside | (squared > threshold * threshold)


def chosen_candidates(nearest: np.ndarray, merit: np.ndarray) -> np.ndarray:
    """Per query, the candidate of highest ``merit``; of equal merit, the nearer.

    ``nearest`` (b, k) holds each query's candidate numbers, nearest first; ``merit`` one
    number per candidate number.
    """
    best = np.argmax(merit[nearest], axis=1)  # the first of equal maxima: the nearest
    return nearest[np.arange(len(nearest)), best]
