"""NN-2's retrieval beside its nearest relatives' designs, on the same workload, in one run.

Usage: python benchmarks/relatives.py [--json] [--sizes 10000,100000,1000000] [--seconds S]
                                      [--index KIND]

One NN-2 buffer on Sparse Half-Cheetah (state histories of 4 observations, 68 numbers) is filled
with real random-action episodes of 200 steps (``buffers.fill``). At each size, NN-2 acts on
the buffer for 100 evaluation episodes side by side, and the state histories it meets, step by
step (a batch of 100 a step), are the workload every design answers:

  kd-tree-per-episode  a KD-tree rebuilt after every episode, as Continuous Episodic Control
                       rebuilds scikit-learn's (scipy's cKDTree here, queried with both
                       cores); its rebuild is paid once a 1,000-step episode (the task's
                       horizon), so per step it costs a thousandth of a build
  brute-force          exact search by brute force with faiss (IndexFlatL2), as MFEC and NEC do,
                       on every core
  ours-default         the index --index names (default ``auto``: exact below 10,000 keys,
                       the inverted file above, the graph once its recall is below 0.99;
                       ``auto-ivf`` keeps the inverted file), as the policy grew it, every
                       step searching it (``--guidance 0``; the workload is met so too)
  ours-hnsw            ``--index hnsw``, the graph
  ours-hnsw-guided     the graph under successor-guided search (``--guidance 8
                       --guide-tolerance 0.1``), the steps answered in order so that each
                       step's candidates are the previous step's successors
  ours-hnsw-begun      the graph's search begun at the successors at every step (``--guidance
                       8 --guide-tolerance -1 --guide-ef 16``: no step is left to the
                       successors alone; an episode's first step searches from the top)
  ours-hnsw-taken-or-begun
                       the successors taken within 10% below the previous step's distance,
                       the other steps' search begun at them with 24 candidates (``--guidance 8
                       --guide-tolerance -0.1 --guide-ef 24``: the fastest setting measured at
                       recall 0.99 at a million tuples, ``started_search.py``)
  ours-hnsw-gap        the nearest successor taken where the next nearest lies at least 2.5
                       times as far, the other steps' search begun at the successors with 24
                       candidates (``--guidance 8 --guide-tolerance 100 --guide-gap 2.5
                       --guide-ef 24``: NN-2's default on the graph)

For each: microseconds of search per step (a batch's time over its 100 queries, over as many
steps as fit in --seconds, at least 2), microseconds of insertion per stored tuple (adding
the last 1,000 keys to an index of the rest; the KD-tree's rebuild over 1,000 steps), their
sum as the cost of a step that stores its tuple, and the share of steps answered at the exact
nearest distance (recall). ``ratio_over_best_relative`` is the cheaper relative's cost a step
over ours, measured in the same run; ``search_ratio_over_best_relative`` the same for search
alone.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import faiss
import numpy as np
from scipy.spatial import cKDTree

from buffers import EPISODE_STEPS as EPISODE_STEPS_FILLED
from buffers import cheetah_nn2, fill, guided, random_episodes, whole_numbers
from nnpolicy import threads
from nnpolicy.index import INDEX_KINDS, HNSWIndex
from nnpolicy.policies import NN2, guided_search, state_histories
from nnpolicy.rollout.episodes import EVALUATE

SIDE_BY_SIDE = 100
"""Episodes acting together: one batched query of this many histories a step."""
EPISODE_STEPS = 1000
"""Sparse Half-Cheetah's horizon: the steps a per-episode rebuild is paid over."""
INSERTED = 1000
"""Keys whose insertion is timed (the last ones of the buffer)."""
GUIDANCE, TOLERANCE = 8, 0.1
BEGUN_TOLERANCE, BEGUN_EF = -1.0, 16
TAKEN_TOLERANCE, TAKEN_EF = -0.1, 24
GAP_TOLERANCE, GAP_EF, GAP = 100.0, 24, 2.5
RELATIVES = ("kd-tree-per-episode", "brute-force")
OURS = (
    "ours-default",
    "ours-hnsw",
    "ours-hnsw-guided",
    "ours-hnsw-begun",
    "ours-hnsw-taken-or-begun",
    "ours-hnsw-gap",
)

Answer = Callable[[np.ndarray], np.ndarray]


def workload(policy: NN2) -> np.ndarray:
    """(steps, 100, key) the histories NN-2 meets acting on its buffer, step by step."""
    episodes = policy.run_episodes(SIDE_BY_SIDE, EVALUATE, 998, explore=False)
    steps = min(len(e.actions) for e in episodes)
    histories = [state_histories(e.observations, policy.config.history)[:steps] for e in episodes]
    assert policy.key_multipliers() is None  # the paper's keys: queries as the index holds them
    return np.stack(histories, axis=1).astype(np.float64)


def exact_distances(keys: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """(steps, 100) the squared distance to each query's exact nearest key, in float64."""
    flat = faiss.IndexFlatL2(keys.shape[1])
    flat.add(keys.astype(np.float32))
    flat_queries = queries.reshape(-1, keys.shape[1])
    _, near = flat.search(flat_queries.astype(np.float32), 10)  # then re-ranked in float64
    best = ((keys[near] - flat_queries[:, None, :]) ** 2).sum(axis=2).min(axis=1)
    return best.reshape(queries.shape[:2])


def timed_steps(
    answer: Answer, queries: np.ndarray, seconds: float
) -> tuple[float, list[np.ndarray]]:
    """Microseconds of search per query, and the answers (rows) of the steps timed, in order."""
    answer(queries[0])  # warm up
    answers: list[np.ndarray] = []
    started = time.perf_counter()
    for step in queries:
        answers.append(answer(step))
        if len(answers) >= 2 and time.perf_counter() - started > seconds:
            break
    elapsed = time.perf_counter() - started
    return 1e6 * elapsed / (len(answers) * queries.shape[1]), answers


def recall(
    keys: np.ndarray, queries: np.ndarray, best: np.ndarray, rows: list[np.ndarray]
) -> float:
    """The share of the answered queries whose row is at the exact nearest distance."""
    found = np.stack(rows)
    distance = ((keys[found] - queries[: len(rows)]) ** 2).sum(axis=2)
    return float((distance <= best[: len(rows)] * (1 + 1e-6) + 1e-9).mean())


def insertion_us(
    build: Callable[[np.ndarray], Any], add: Callable[[Any, np.ndarray], None], keys: np.ndarray
) -> float:
    """Microseconds per key of adding the last ``INSERTED`` keys to an index of the others."""
    index = build(keys[:-INSERTED])
    started = time.perf_counter()
    add(index, keys[-INSERTED:])
    return 1e6 * (time.perf_counter() - started) / INSERTED


def measure(policy: NN2, seconds: float) -> dict[str, Any]:
    """Every design on the workload of ``policy``'s buffer as it is."""
    keys = policy.index_keys(0).astype(np.float64)
    queries = workload(policy)
    best = exact_distances(keys, queries)
    designs: dict[str, dict[str, Any]] = {}

    def record(
        name: str, answer: Answer, insert: float, extra: dict[str, Any] | None = None
    ) -> None:
        search, rows = timed_steps(answer, queries, seconds)
        designs[name] = {
            "search_us_per_step": search,
            "insert_us_per_tuple": insert,
            "us_per_step": search + insert,
            "recall": recall(keys, queries, best, rows),
            "steps_timed": len(rows),
            **(extra or {}),
        }

    started = time.perf_counter()
    tree = cKDTree(keys)
    build_s = time.perf_counter() - started
    record(
        "kd-tree-per-episode",
        lambda q: tree.query(q, k=1, workers=-1)[1],
        1e6 * build_s / EPISODE_STEPS,
        {"build_s": build_s},
    )
    flat = faiss.IndexFlatL2(keys.shape[1])
    flat.add(keys.astype(np.float32))
    # every core, as the KD-tree: the graph's insertion leaves faiss on one thread, on which
    # its brute force of 100 queries among a million keys is about ten times as slow
    threads.apply(threads.cores())
    record(
        "brute-force",
        lambda q: flat.search(q.astype(np.float32), 1)[1][:, 0],
        insertion_us(_flat, lambda index, k: index.add(k.astype(np.float32)), keys),
    )
    record(
        "ours-default",
        lambda q: policy.index.search(q)[1],
        0.0,  # its insertion is measured last, since it grows the buffer
        {"index": policy.index.describe()},
    )
    started = time.perf_counter()
    graph = HNSWIndex.from_keys(keys)
    graph_build_s = time.perf_counter() - started
    record(
        "ours-hnsw",
        lambda q: graph.search(q)[1],
        insertion_us(HNSWIndex.from_keys, lambda index, k: index.add(k), keys),
        {"build_s": graph_build_s},
    )
    saved_index, policy.index = policy.index, graph
    try:
        for name, tolerance, ef, gap in (
            ("ours-hnsw-guided", TOLERANCE, 0, 0.0),
            ("ours-hnsw-begun", BEGUN_TOLERANCE, BEGUN_EF, 0.0),
            ("ours-hnsw-taken-or-begun", TAKEN_TOLERANCE, TAKEN_EF, 0.0),
            ("ours-hnsw-gap", GAP_TOLERANCE, GAP_EF, GAP),
        ):
            with guided(policy, GUIDANCE, tolerance, ef, gap) as searched:
                record(name, _stepping(policy), designs["ours-hnsw"]["insert_us_per_tuple"])
            row = designs[name]
            row["searched_share"] = searched[0] / ((row["steps_timed"] + 1) * SIDE_BY_SIDE)
    finally:
        policy.index = saved_index
    designs["ours-default"]["insert_us_per_tuple"] = _default_insertion(policy)
    designs["ours-default"]["us_per_step"] += designs["ours-default"]["insert_us_per_tuple"]
    cheapest = min(designs[name]["us_per_step"] for name in RELATIVES)
    fastest = min(designs[name]["search_us_per_step"] for name in RELATIVES)
    for name in OURS:
        designs[name]["ratio_over_best_relative"] = cheapest / designs[name]["us_per_step"]
        designs[name]["search_ratio_over_best_relative"] = (
            fastest / designs[name]["search_us_per_step"]
        )
    return {"tuples": int(len(keys)), "steps": int(queries.shape[0]), "designs": designs}


def _stepping(policy: NN2) -> Answer:
    """Guided search answering the workload's steps in order, from one guidance state, so that
    each step's candidates are the previous step's successors.
    """
    setting = guided_search.guide_of(policy.config)
    assert setting is not None  # called under guided(), which sets guidance
    guide = guided_search.fresh_state(SIDE_BY_SIDE, setting.k)
    return lambda queries: guided_search.nearest(policy, queries, guide, setting)


def _flat(keys: np.ndarray) -> Any:
    index = faiss.IndexFlatL2(keys.shape[1])
    index.add(keys.astype(np.float32))
    return index


def _default_insertion(policy: NN2) -> float:
    """Microseconds per tuple of storing 1,000 more (five 200-step episodes) as NN-2 stores
    them: into its buffer and the index it grew (measured last: it grows them).
    """
    episodes = random_episodes(policy, INSERTED // EPISODE_STEPS_FILLED, 99_999)
    started = time.perf_counter()
    policy.store(episodes)
    return 1e6 * (time.perf_counter() - started) / sum(len(e.actions) for e in episodes)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--sizes", default="10000,100000,1000000")
    parser.add_argument("--seconds", type=float, default=5.0, help="search time per design")
    parser.add_argument("--index", default="auto", choices=INDEX_KINDS, help="ours-default's")
    args = parser.parse_args()
    sizes = whole_numbers(parser, "--sizes", args.sizes, 2 * INSERTED)
    if args.seconds <= 0:
        parser.error("--seconds takes a positive number")
    policy = cheetah_nn2(args.index, guidance=0)  # the workload: every step searching
    rows, iteration = [], 100
    for size in sizes:
        iteration = fill(policy, size, iteration)
        rows.append(measure(policy, args.seconds))
    if args.json:
        print(json.dumps({"rows": rows}))
        return
    for row in rows:
        print(f"{row['tuples']:,} tuples, {row['steps']} steps of 100 histories")
        for name, d in row["designs"].items():
            ratio = d.get("ratio_over_best_relative")
            print(
                f"  {name:24s} search {d['search_us_per_step']:10.1f} us  insert "
                f"{d['insert_us_per_tuple']:9.1f} us  recall {d['recall']:.4f}"
                + ("" if ratio is None else f"  best relative / ours {ratio:8.1f}")
            )


if __name__ == "__main__":
    main()
