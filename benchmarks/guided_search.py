"""Successor-guided search for NN-2 (``--guidance K``): how often it skips the index, how often
its answer is the exact nearest history, and what it costs, on the histories NN-2 meets.

Trains NN-2 with exact search, then runs evaluation episodes with each guidance setting; at
every step the guided answer is compared with an exact search of the same query (recall: the
share of steps whose answer is at the exact nearest distance). Success is the policy's
evaluation success with each setting, on the same evaluation episodes.

    python benchmarks/guided_search.py --json
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from buffers import ExactTally, guided
from nnpolicy.policies import NN2, NNConfig, NNPolicy, guided_search
from nnpolicy.policies.options import Engine
from nnpolicy.rollout.episodes import EVALUATE

SETTINGS = ((0, 0.0), (1, 0.0), (8, 0.0), (8, 0.1), (8, 0.25))


def measure(policy: NNPolicy, guidance: int, tolerance: float, episodes: int) -> dict[str, Any]:
    """Steps searched, recall against exact search, success and seconds per step, of a setting."""
    tally = ExactTally(policy, 1e-12)
    original = guided_search.nearest

    def counted(
        policy_: NN2, queries: np.ndarray, guide: np.ndarray, setting: guided_search.Guide
    ) -> np.ndarray:
        answer = original(policy_, queries, guide, setting)
        tally.add(queries, answer)
        return answer

    with guided(policy, guidance, tolerance) as searched:
        guided_search.nearest = counted  # type: ignore[assignment]
        try:
            ran = policy.run_episodes(episodes, EVALUATE, 0, explore=False)
        finally:
            guided_search.nearest = original  # type: ignore[assignment]
        searched_queries = searched[0]
        started = time.perf_counter()
        policy.run_episodes(episodes, EVALUATE, 0, explore=False)  # timed apart from the checks
        seconds = time.perf_counter() - started
    steps = sum(len(e.actions) for e in ran)
    success = float(np.mean([e.total_return >= policy.config.threshold for e in ran]))
    row: dict[str, Any] = {"guidance": guidance, "tolerance": tolerance, "success": success}
    row["us_per_step"] = 1e6 * seconds / steps
    if guidance:
        row["searched_share"] = searched_queries / tally.steps
        row["recall"] = tally.at_exact / tally.steps
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="nnpolicy/SparseReacher-v0")
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = []
    for seed in range(args.seeds):
        config = NNConfig(seed=seed, engine=Engine(index="exact"))
        policy = NN2(args.env, config).learn(args.iterations)
        for guidance, tolerance in SETTINGS:
            row = measure(policy, guidance, tolerance, args.episodes)
            rows.append({"seed": seed, "tuples": policy.buffer.steps, **row})
            if not args.json:
                print(rows[-1])
    if args.json:
        print(json.dumps({"env": args.env, "iterations": args.iterations, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
