"""Successor-guided search for NN-2 (``Engine.guidance``): search the index only when needed.

While NN-2 acts, the next step's nearest history is usually the successor (the next tuple of
the same stored episode) of this step's: on evaluation episodes with exact search, 97% of
Sparse Reacher's steps and 89% of Sparse Double Pendulum's. So a guided step first scores, in
the key space, the successors of the previous step's ``guidance`` nearest histories, and
takes the nearest of them when its distance is at most ``1 + guide_tolerance`` times the
previous step's nearest distance and, with ``guide_gap``, the next nearest successor lies at
least ``guide_gap`` times as far; any other row searches the index, and its ``guidance``
nearest become the next step's candidates. The test is a bet, not a bound: how often its
answer is the exact nearest history is measured (``benchmarks/guided_search.py``,
``benchmarks/started_search.py``). With
``guide_ef``, a row that searches begins the graph's search at its successors
(``knn_from``), which needs fewer candidates for the same recall
(``benchmarks/started_search.py``). ``guidance`` left unset (the default) is ``ON_THE_GRAPH``:
guided while the index searches the graph, every step searching exact search and the inverted
file (``guide_of``).

Each row's guidance state travels in NN-2's retrieval state after its history: the candidate
rows (as numbers, -1 for none) and the previous nearest distance, so that a state returned by
``predict`` carries it as it carries the history.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from nnpolicy.policies.config import NNConfig
    from nnpolicy.policies.nn2 import NN2


@dataclass(frozen=True)
class Guide:
    """One setting of successor-guided search (``Engine.guidance`` and its ``guide_*``)."""

    k: int
    tolerance: float
    gap: float
    ef: int
    graph_only: bool = False
    """Only while the index searches the graph (``hnsw``, or ``auto`` once it has chosen it);
    every step searches the index before that."""


ON_THE_GRAPH = Guide(k=8, tolerance=100.0, gap=2.5, ef=24, graph_only=True)
"""What ``guidance`` left unset means: on the graph, the setting that of those measured at a
million Sparse Half-Cheetah tuples is the fastest at recall 0.99 on the histories NN-2 meets
(``benchmarks/started_search.py``), inside +-0.03 of exact search's success on ten trained
policies (``benchmarks/search_success.py``); on exact search and the inverted file, none."""


GRAPH_INDEXES = ("auto", "hnsw")
"""The indexes that search the graph, from the first key on or once chosen."""


def guide_of(config: NNConfig) -> Guide | None:
    """The guided search NN-2 runs under ``config``: None where every step searches the index."""
    engine = config.engine
    if engine.guidance is None:
        alone = config.nn2 is None or config.nn2.neighbours == 1
        return ON_THE_GRAPH if alone and engine.index in GRAPH_INDEXES else None
    if engine.guidance == 0:
        return None
    return Guide(engine.guidance, engine.guide_tolerance, engine.guide_gap, engine.guide_ef)


def fresh_state(rows: int, guidance: int) -> np.ndarray:
    """(rows, guidance + 1): no candidates yet (-1), previous distance infinite."""
    state = np.full((rows, guidance + 1), -1.0)
    state[:, guidance] = np.inf
    return state


def successors(policy: NN2, tuples: np.ndarray, ends: np.ndarray | None = None) -> np.ndarray:
    """The next tuple of the same stored episode (the tuple itself at its episode's end).

    ``ends``: the stored episodes' ends (``np.cumsum`` of their lengths), if already at hand.
    """
    ends = np.cumsum(policy.buffer.lengths) if ends is None else ends
    end = ends[np.searchsorted(ends, tuples, side="right")]
    return np.where(tuples + 1 < end, tuples + 1, tuples)


def tuple_keys(policy: NN2, tuples: np.ndarray, ends: np.ndarray | None = None) -> np.ndarray:
    """(len(tuples), key) the keys of stored tuples, weighted as the index holds them."""
    b, history = policy.buffer, policy.config.history
    ends = np.cumsum(b.lengths) if ends is None else ends
    episode = np.searchsorted(ends, tuples, side="right")
    start = ends[episode] - b.lengths[episode]
    rows = np.maximum(tuples[:, None] + np.arange(1 - history, 1)[None, :], start[:, None])
    return policy.weighted(b.observations[rows].reshape(len(tuples), -1))


def nearest(policy: NN2, queries: np.ndarray, guide: np.ndarray, setting: Guide) -> np.ndarray:
    """The stored tuple each query's action is taken from; updates ``guide`` in place.

    ``queries`` (b, key) are unweighted histories, ``guide`` (b, setting.k + 1) their rows'
    guidance state.
    """
    k = guide.shape[1] - 1
    weighted = policy.weighted(queries)
    answer = np.empty(len(queries), dtype=np.int64)
    taken = np.zeros(len(queries), dtype=bool)
    have = np.flatnonzero(guide[:, 0] >= 0)
    if len(have):
        ends = np.cumsum(policy.buffer.lengths)  # once a step, for both look-ups
        candidates = successors(policy, guide[have, :k].astype(np.int64).ravel(), ends)
        keys = tuple_keys(policy, candidates, ends).reshape(len(have), k, -1)
        distances = np.sqrt(((keys - weighted[have, None, :]) ** 2).sum(axis=2))
        candidates = candidates.reshape(len(have), k)
        order = np.argsort(distances, axis=1, kind="stable")
        best = np.take_along_axis(distances, order[:, :1], axis=1)[:, 0]
        ok = best <= (1.0 + setting.tolerance) * guide[have, k]
        if setting.gap > 0:
            # the nearest successor must stand out from the next nearest
            second = np.take_along_axis(distances, order[:, 1:2], axis=1)[:, 0]
            ok &= second >= setting.gap * best
        if ok.any():
            rows = have[ok]
            answer[rows] = np.take_along_axis(candidates[ok], order[ok, :1], axis=1)[:, 0]
            guide[rows, :k] = np.take_along_axis(candidates[ok], order[ok], axis=1)
            guide[rows, k] = best[ok]
            taken[rows] = True
    searched = np.flatnonzero(~taken)
    if len(searched):
        count = min(k, len(policy.index))
        ef = setting.ef
        if ef > 0 and len(have):
            # the rows with successors begin the graph's search at them
            starts = np.full((len(guide), k), -1, dtype=np.int64)
            starts[have] = candidates
            squared, found = policy.index.knn_from(weighted[searched], count, starts[searched], ef)
        else:
            squared, found = policy.index.knn(weighted[searched], count)
        answer[searched] = found[:, 0]
        guide[searched, :count] = found
        # fewer stored than k: the missing candidates repeat the nearest
        if count < k:
            guide[searched, count:k] = found[:, :1]
        guide[searched, k] = np.sqrt(np.maximum(squared[:, 0], 0.0))
    return answer
