"""Which acceptance test and candidate count of successor-guided search cost least at recall
0.99: a grid of (gap, tolerance, candidates), each on its own path, on the Half-Cheetah
histories NN-2 meets.

Usage: python benchmarks/guide_rules.py [--tuples 1000000] [--gaps 2.5,3]
           [--tolerances 100] [--efs 16,24] [--json]

One NN-2 buffer on Sparse Half-Cheetah (the graph index, ``--index hnsw``) is filled with real
random-action episodes of 200 steps, as ``started_search.py`` fills it. Each setting (gap G,
tolerance T, candidates E: ``--guidance 8 --guide-gap G --guide-tolerance T --guide-ef E``)
then runs 100 evaluation episodes (noise off, iteration 5) and 100 exploring ones (iteration
7) of its own: its answers steer its episodes, so a successor wrongly taken leads on to the
next step's candidates, as in use. Neither set is the one ``started_search.py`` measures its
recall on (evaluation iteration 0) or times (exploring iteration 2), so a setting this grid
picks is measured there on episodes it was not chosen on.
  recall_evaluating          the share of the evaluation steps answered at the exact nearest
                             distance (``started_search.recall``)
  searched_share_evaluating  the share of those steps that searched the graph
  searched_share_collecting  the same of the exploring steps
  us_per_search              microseconds a query of the graph's search begun at the
                             successors with E candidates, timed in batches of 50 (a
                             stream's width) on the histories met exploring under the default,
                             in this run
  search_us_a_step           searched_share_collecting * us_per_search: the search's cost a
                             collecting step
The settings whose recall reaches 0.99 are printed cheapest first, then the others. A
setting's own path matters: a successor taken wrongly gives the next step's candidates, so a
looser test's misses compound (``started_search.py``'s settings 11 and 12, ``docs/speed.md``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from typing import Any

import numpy as np

from buffers import ExactTally, cheetah_nn2, fill, guided, whole_number, whole_numbers
from nnpolicy.policies import NN2, guided_search
from nnpolicy.rollout.episodes import TRAIN
from started_search import BufferGrew, recall, refuse_growth

CANDIDATES = 8
"""The successors scored a step (``--guidance 8``, as the default)."""
STREAM_WIDTH = 50
"""Queries a timed search: a stream's share of a batch of 100 episodes on two cores."""
FLOOR = 0.99
"""The recall a setting must reach."""
EVALUATING, COLLECTING = 5, 7
"""The iterations whose evaluation / exploring episodes each setting runs."""


def numbers(
    parser: argparse.ArgumentParser, option: str, text: str, least: float, most: float
) -> list[float]:
    """The numbers of ``option``'s comma-separated ``text``, sorted, each from ``least`` to
    ``most`` (the option's range in ``NNConfig``); a one-line refusal else.
    """
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not values or any(not least <= v <= most for v in values):  # NaN fails both
        parser.error(
            f"{option} takes numbers from {least:g} to {most:g} separated by commas, got {text!r}"
        )
    return sorted(set(values))


def collecting_queries(policy: NN2) -> tuple[np.ndarray, np.ndarray]:
    """The weighted histories NN-2 meets exploring under the default, with their successors
    (the starts of a begun search), at the steps that had successors.
    """
    kept: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
    original = guided_search.nearest

    def nearest(
        policy_: NN2, queries: np.ndarray, guide: np.ndarray, setting: guided_search.Guide
    ) -> np.ndarray:
        have = np.flatnonzero(guide[:, 0] >= 0)
        if len(have):
            rows = guide[have, : guide.shape[1] - 1].astype(np.int64).ravel()
            kept[0].append(policy_.weighted(queries[have]))
            kept[1].append(guided_search.successors(policy_, rows).reshape(len(have), -1))
        return original(policy_, queries, guide, setting)

    guided_search.nearest = nearest  # type: ignore[assignment]
    try:
        explored(policy)
    finally:
        guided_search.nearest = original  # type: ignore[assignment]
    return np.concatenate(kept[0]), np.concatenate(kept[1])


def explored(policy: NN2) -> int:
    """Run the 100 exploring episodes; their steps. Refuses a run that stored an episode (the
    next setting would run on another buffer).
    """
    stored = policy.buffer.steps
    episodes = policy.run_episodes(100, TRAIN, COLLECTING, explore=True)
    refuse_growth(policy, stored, "--tuples")
    return sum(len(e.actions) for e in episodes)


def us_per_search(policy: NN2, queries: np.ndarray, starts: np.ndarray, ef: int) -> float:
    """Microseconds a query of the graph's search begun at ``starts`` with ``ef`` candidates."""
    started = time.perf_counter()
    for first in range(0, len(queries), STREAM_WIDTH):
        part = slice(first, first + STREAM_WIDTH)
        policy.index.knn_from(queries[part], CANDIDATES, starts[part], ef)
    return 1e6 * (time.perf_counter() - started) / len(queries)


def setting_row(
    policy: NN2, tally: ExactTally, gap: float, tolerance: float, ef: int, cost: float
) -> dict[str, Any]:
    """Recall and shares searched of one setting on its own episodes; ``cost``: its µs a search."""
    with guided(policy, CANDIDATES, tolerance, ef, gap) as searched:
        found, steps = recall(policy, CANDIDATES, EVALUATING, tally)
        share_evaluating = searched[0] / steps
        searched[0] = 0
        collected = explored(policy)
        share_collecting = searched[0] / collected
    return {
        "guide_gap": gap,
        "guide_tolerance": tolerance,
        "guide_ef": ef,
        "recall_evaluating": found,
        "searched_share_evaluating": share_evaluating,
        "searched_share_collecting": share_collecting,
        "us_per_search": cost,
        "search_us_a_step": share_collecting * cost,
        "meets_floor": found >= FLOOR,
    }


def line(row: dict[str, Any]) -> str:
    """One setting's row as text."""
    return (
        f"gap {row['guide_gap']:<5g} T {row['guide_tolerance']:<5g} E {row['guide_ef']:<3d}"
        f" search {row['search_us_a_step']:6.1f} us a collecting step"
        f" | evaluating: recall {row['recall_evaluating']:.4f}"
        f" searched {row['searched_share_evaluating']:.3f}"
        f" | collecting: searched {row['searched_share_collecting']:.3f}"
        + ("" if row["meets_floor"] else "  (recall < 0.99)")
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--tuples", default="1000000", help="buffer size, in tuples")
    parser.add_argument("--gaps", default="2.5,3", help="gaps G to score")
    parser.add_argument("--tolerances", default="100", help="tolerances T (100: gap alone)")
    parser.add_argument("--efs", default="16,24", help="candidates E of a begun search")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    tuples = whole_number(parser, "--tuples", args.tuples, 1_000)
    gaps = numbers(parser, "--gaps", args.gaps, 1.0, 100.0)
    tolerances = numbers(parser, "--tolerances", args.tolerances, -1.0, 100.0)
    efs = whole_numbers(parser, "--efs", args.efs, CANDIDATES, 10_000)
    policy = cheetah_nn2("hnsw")
    fill(policy, tuples)
    tally = ExactTally(policy, 1e-6)
    try:
        queries, starts = collecting_queries(policy)
        costs = {ef: us_per_search(policy, queries, starts, ef) for ef in dict.fromkeys(efs)}
        grid = list(itertools.product(gaps, tolerances, dict.fromkeys(efs)))
        rows = []
        for number, (gap, tolerance, ef) in enumerate(grid, 1):
            rows.append(setting_row(policy, tally, gap, tolerance, ef, costs[ef]))
            print(f"[{number}/{len(grid)}] {line(rows[-1])}", file=sys.stderr, flush=True)
    except BufferGrew as error:
        parser.error(str(error))
    rows.sort(key=lambda row: (not row["meets_floor"], row["search_us_a_step"]))
    if args.json:
        print(json.dumps({"tuples": policy.buffer.steps, "rows": rows}, indent=1))
        return
    print(f"{policy.buffer.steps:,} tuples")
    for row in rows:
        print(line(row))


if __name__ == "__main__":
    main()
