"""Search designs for NN-2's queries at a million Half-Cheetah tuples: recall against time a
query, every design on the same buffer and the same histories, in one run.

Usage: python benchmarks/search_designs.py [--tuples 1000000] [--episodes 20] [--json]

One NN-2 buffer on Sparse Half-Cheetah is filled with real random-action episodes of 200
steps; then the state histories NN-2 meets acting on it with exact search are recorded,
``--episodes`` episodes side by side, in two sets: ``evaluating`` (noise off) and
``collecting`` (the exploration noise on). Each design answers each set's steps in order, one
batch of histories a step on one thread, as one stream of NN-2 asks them:
  recall     the share of steps answered at the exact nearest distance
  us_per_query   a step's time over its histories (the design's bookkeeping included)
  searched_share the share of histories that reached a graph (below 1 when the successors
             answer some steps alone)
The designs: the graph NN-2 uses (``--index hnsw``, 32 links) searched from its top keeping 32 or 48
candidates; its search begun at the successors of the previous step's 8 nearest keeping 16 or
24 (``--guide-tolerance -1 --guide-ef E``); the successors taken at tolerance -0.1, the other
steps begun there with 24; the nearest successor taken where the next nearest lies at least 2
or 2.5 times as far (``--guide-tolerance 100 --guide-gap G``), the other steps begun there
with 24; a graph of 16 links, from its top (48, 64) and begun (24, 32); and a
graph of the keys' 24 leading principal components, from its top (32, 48), its 16 nearest
re-ranked in the full keys. Each graph is built from the buffer's keys on one thread, as a
policy builds its own.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import faiss
import numpy as np

from buffers import ExactTally, cheetah_nn2, fill, show_row
from nnpolicy import threads
from nnpolicy.index import HNSWIndex
from nnpolicy.policies import NN2, guided_search, state_histories
from nnpolicy.rollout.episodes import EVALUATE

CANDIDATES = 8
"""Nearest keys a step keeps, whose successors begin the next step's search."""
COMPONENTS = 24
RERANKED = 16

Step = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, int]]
"""A design's answer to one step: (weighted queries, previous candidates or -1, previous nearest
distances) -> (candidates nearest first, their distances, histories that reached a graph)."""


def acting_sets(policy: NN2, episodes: int) -> dict[str, list[np.ndarray]]:
    """Each set's weighted state histories, one array (steps, key) an episode."""
    sets = {}
    for name, explore in (("evaluating", False), ("collecting", True)):
        acting = policy.run_episodes(episodes, EVALUATE, 998, explore=explore)
        sets[name] = [
            policy.weighted(state_histories(e.observations, policy.config.history)) for e in acting
        ]
    return sets


def from_top(graph: HNSWIndex, ef: int) -> Step:
    """The graph searched from its top keeping ``ef`` candidates."""

    def step(queries: np.ndarray, previous: np.ndarray, distances: np.ndarray) -> Any:
        squared, found = graph.knn(queries, CANDIDATES, ef)
        return found, np.sqrt(np.maximum(squared, 0.0)), len(queries)

    return step


def begun(
    policy: NN2, graph: HNSWIndex, keys: np.ndarray, ef: int, tolerance: float, gap: float = 0.0
) -> Step:
    """Successor-guided: the successors taken where they fit (``tolerance`` above -1, and with
    ``gap`` the next nearest successor at least ``gap`` times as far), the other histories'
    search begun at them keeping ``ef`` candidates.
    """
    ends = np.cumsum(policy.buffer.lengths)
    top = from_top(graph, 32)

    def step(queries: np.ndarray, previous: np.ndarray, distances: np.ndarray) -> Any:
        if previous[0, 0] < 0:
            return top(queries, previous, distances)
        starts = guided_search.successors(policy, previous.ravel(), ends).reshape(previous.shape)
        near = np.sqrt(((keys[starts] - queries[:, None, :]) ** 2).sum(axis=2))
        order = np.argsort(near, axis=1, kind="stable")
        found = np.take_along_axis(starts, order, axis=1)
        found_d = np.take_along_axis(near, order, axis=1)
        missed = found_d[:, 0] > (1.0 + tolerance) * distances
        if gap > 0:
            missed |= found_d[:, 1] < gap * found_d[:, 0]
        search = np.flatnonzero(missed)
        if len(search):
            squared, rows = graph.knn_from(queries[search], CANDIDATES, starts[search], ef)
            found[search], found_d[search] = rows, np.sqrt(np.maximum(squared, 0.0))
        return found, found_d, len(search)

    return step


def reduced(keys: np.ndarray, ef: int, graph: HNSWIndex, pca: Any) -> Step:
    """A graph of the keys' principal components, its ``RERANKED`` nearest re-ranked."""

    def step(queries: np.ndarray, previous: np.ndarray, distances: np.ndarray) -> Any:
        _, rows = graph.knn(pca.apply(queries.astype(np.float32)), RERANKED, ef)
        near = np.sqrt(((keys[rows] - queries[:, None, :]) ** 2).sum(axis=2))
        order = np.argsort(near, axis=1, kind="stable")[:, :CANDIDATES]
        found = np.take_along_axis(rows, order, axis=1)
        return found, np.take_along_axis(near, order, axis=1), len(queries)

    return step


def measure(
    step: Step, keys: np.ndarray, histories: list[np.ndarray], best: list[np.ndarray]
) -> dict[str, float]:
    """One design over one set: recall, microseconds a query, share searched."""
    longest = max(len(h) for h in histories)
    previous = np.full((len(histories), CANDIDATES), -1, dtype=np.int64)
    distances = np.full(len(histories), np.inf)
    hits = queries = searched = 0
    seconds = 0.0
    for t in range(longest):
        rows = np.array([i for i, h in enumerate(histories) if len(h) > t])
        batch = np.stack([histories[i][t] for i in rows])
        started = time.perf_counter()
        found, found_d, reached = step(batch, previous[rows], distances[rows])
        seconds += time.perf_counter() - started
        previous[rows], distances[rows] = found, found_d[:, 0]
        exact = np.array([best[i][t] for i in rows])
        answered = ((keys[found[:, 0]] - batch) ** 2).sum(axis=1)
        hits += int((answered <= exact * (1 + 1e-6)).sum())
        queries += len(rows)
        searched += reached
    return {
        "recall": hits / queries,
        "us_per_query": seconds / queries * 1e6,
        "searched_share": searched / queries,
    }


def designs(policy: NN2, keys: np.ndarray) -> list[tuple[str, Callable[[], Step]]]:
    """(name, a maker of its step), the extra graphs built when first asked for."""
    made: dict[Any, Any] = {}

    def graph(links: int) -> HNSWIndex:
        if links not in made:
            made[links] = HNSWIndex.from_keys(keys, links=links)
        return made[links]

    def components() -> tuple[HNSWIndex, Any]:
        if "pca" not in made:
            pca = faiss.PCAMatrix(keys.shape[1], COMPONENTS)
            pca.train(np.ascontiguousarray(keys[::10], dtype=np.float32))
            made["pca"] = HNSWIndex.from_keys(pca.apply(keys.astype(np.float32))), pca
        return made["pca"]

    return [
        ("32 links, from the top, 32 candidates", lambda: from_top(graph(32), 32)),
        ("32 links, from the top, 48 candidates", lambda: from_top(graph(32), 48)),
        ("32 links, begun at the successors, 16", lambda: begun(policy, graph(32), keys, 16, -1.0)),
        ("32 links, begun at the successors, 24", lambda: begun(policy, graph(32), keys, 24, -1.0)),
        (
            "32 links, successors at -0.1, else begun with 24",
            lambda: begun(policy, graph(32), keys, 24, -0.1),
        ),
        (
            "32 links, successors at gap 2, else begun with 24",
            lambda: begun(policy, graph(32), keys, 24, 100.0, 2.0),
        ),
        (
            "32 links, successors at gap 2.5, else begun with 24",
            lambda: begun(policy, graph(32), keys, 24, 100.0, 2.5),
        ),
        ("16 links, from the top, 48", lambda: from_top(graph(16), 48)),
        ("16 links, from the top, 64", lambda: from_top(graph(16), 64)),
        ("16 links, begun at the successors, 24", lambda: begun(policy, graph(16), keys, 24, -1)),
        ("16 links, begun at the successors, 32", lambda: begun(policy, graph(16), keys, 32, -1)),
        (f"{COMPONENTS} components, from the top, 32", lambda: reduced(keys, 32, *components())),
        (f"{COMPONENTS} components, from the top, 48", lambda: reduced(keys, 48, *components())),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--tuples", type=int, default=1_000_000, help="buffer size")
    parser.add_argument("--episodes", type=int, default=20, help="episodes a set")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if args.tuples < 10_000:
        parser.error("--tuples: at least 10,000")
    if not 1 <= args.episodes <= 1_000:
        parser.error("--episodes: from 1 to 1,000")
    policy = cheetah_nn2("exact")
    fill(policy, args.tuples)
    sets = acting_sets(policy, args.episodes)
    # the keys after both sets: an exploring set may have stored an episode
    tally = ExactTally(policy, 0.0)
    keys = tally.keys
    best = {name: [tally.nearest_squared(h) for h in histories] for name, histories in sets.items()}
    rows: list[dict[str, Any]] = []
    with threads.pinned(1):
        for name, make in designs(policy, keys):
            step = make()
            row: dict[str, Any] = {"tuples": len(keys), "design": name}
            for set_name, histories in sets.items():
                for measured, value in measure(step, keys, histories, best[set_name]).items():
                    row[f"{measured}_{set_name}"] = value
            show_row(row, rows, args.json)
    if args.json:
        print(json.dumps({"rows": rows}, indent=1))


if __name__ == "__main__":
    main()
