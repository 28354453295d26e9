"""Each index's search on one thread against every core, on NN-2's Half-Cheetah histories.

Usage: python benchmarks/exact_threads.py [--sizes 10000,100000,1000000] [--json]

One NN-2 buffer on Sparse Half-Cheetah is filled with real random-action episodes of 200 steps
(``buffers.fill``). At each size, each index (exact search, the inverted file, the graph; the
last two up to 100,000 keys, which their builds keep short) is built over the buffer's keys
and answers 100 state histories that NN-2 met acting on that buffer, as one batched query,
pinned to one thread and to every core in turn (``threads.pinned``), the median of 5 searches:
  us_per_query_one, us_per_query_all   microseconds a query on one thread, on every core
  one_over_all                         their ratio (2 would be a team of two doing half each)
  distances_equal, rows_equal          whether the two answers are the same bit for bit
A process that may run on one core only is refused: it would compare one thread with itself.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from buffers import acting_histories, cheetah_nn2, fill, show_row, whole_numbers
from nnpolicy import threads
from nnpolicy.index import make_index

QUERIES = 100
REPEATS = 5
BUILT_UP_TO = 100_000
"""The inverted file and the graph are measured up to this many keys."""


def timed(index: Any, queries: np.ndarray, count: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Median microseconds a query of ``REPEATS`` searches on ``count`` threads; the answer."""
    with threads.pinned(count):
        threads.apply(count)
        distances, rows = index.knn(queries, 1)  # warm up
        seconds = []
        for _ in range(REPEATS):
            started = time.perf_counter()
            index.knn(queries, 1)
            seconds.append(time.perf_counter() - started)
    return 1e6 * float(np.median(seconds)) / len(queries), distances, rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--sizes", default="10000,100000,1000000")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    sizes = whole_numbers(parser, "--sizes", args.sizes, 1_000)
    every = threads.cores()
    if every < 2:
        parser.error(
            "this process may run on one core only, so one thread has nothing to be compared "
            "with: run it where it may use two or more (see taskset, or the CPU limits)"
        )
    policy = cheetah_nn2("exact")
    rows: list[dict[str, Any]] = []
    iteration = 100
    for size in sizes:
        iteration = fill(policy, size, iteration)
        keys = policy.index_keys(0)
        queries = policy.weighted(acting_histories(policy, episodes=1)[:QUERIES])
        for kind in ("exact", "ivf", "hnsw"):
            if kind != "exact" and len(keys) > BUILT_UP_TO:
                continue
            index = make_index(kind, keys.shape[1])
            index.add(keys)
            one, one_d, one_rows = timed(index, queries, 1)
            all_, all_d, all_rows = timed(index, queries, every)
            row = {
                "tuples": len(keys),
                "index": kind,
                "threads": every,
                "us_per_query_one": one,
                "us_per_query_all": all_,
                "one_over_all": one / all_,
                "distances_equal": bool(np.array_equal(one_d, all_d)),
                "rows_equal": bool(np.array_equal(one_rows, all_rows)),
            }
            show_row(row, rows, args.json)
    if args.json:
        print(json.dumps({"rows": rows}))


if __name__ == "__main__":
    main()
