"""Does NN-2 fail by following what its stored episodes did after they had succeeded?

Usage: python scripts/until_success.py RUN [RUN ...] [--episodes N] [--pitch-dimension D]
       [--workers N] [--json]

An episode enters NN-2's buffer whole once its return reaches tau, so the tuples it stores after
that step were never selected by the threshold: on Sparse Half-Cheetah (reward 1 on every step
with x >= 5) a cheetah that has passed x = 5 may do anything, and flip onto its back. For each
RUN (a run folder whose checkpoint holds a trained NN-2 policy) this evaluates the saved policy
on the episodes ``evaluate`` runs (noise off) twice: retrieving from every stored tuple with
its own index, and retrieving only from the tuples stored up to and including the step at
which their episode's return reached tau (in faiss's graph, as ``--index hnsw`` builds it, over
the same weighted keys). With ``--pitch-dimension D`` (Half-Cheetah: 1, the torso's pitch) it
also gives the share of steps spent with |observation D| > pi/2 (on its back) by outcome, and
among the stored tuples: all, those kept, and those after their episode's success. Prints per
run and, over runs, the mean success of each with a 95% bootstrap interval and their difference
paired by run. ``--workers N`` studies N runs at a time, each on one thread.
"""

from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy import threads
from nnpolicy.analysis.stats import mean_ci
from nnpolicy.experiments.run_folder import CHECKPOINT
from nnpolicy.index import HNSWIndex
from nnpolicy.policies import NNPolicy
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.protocol import evaluation_episodes, succeeded


def until_success(buffer: Buffer, tau: float) -> np.ndarray:
    """(steps,) bool: whether each stored tuple is at or before its episode's success.

    Its episode's success is the step at which the episode's return first reached ``tau``.
    """
    totals = np.repeat(buffer.episode_returns(), buffer.lengths)
    return np.asarray(totals - buffer.returns_to_go() < tau)  # the return before each step


class RowsIndex:
    """The graph index over some rows of a buffer's keys, answering with buffer rows."""

    def __init__(self, keys: np.ndarray, rows: np.ndarray):
        self.rows = rows
        self.graph = HNSWIndex.from_keys(np.ascontiguousarray(keys[rows], dtype=np.float32))

    def __len__(self) -> int:
        return len(self.rows)

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest kept key of each query, as a buffer row."""
        distances, found = self.graph.search(queries)
        return distances, self.rows[found]

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest kept keys of each query, as buffer rows."""
        distances, found = self.graph.knn(queries, k)
        return distances, self.rows[found]


def on_its_back(observations: np.ndarray, dimension: int) -> np.ndarray:
    """Per step, whether |observation ``dimension``| (an angle) is beyond pi/2."""
    return np.asarray(np.abs(observations[:, dimension]) > np.pi / 2)


def study(run: Path, episodes: int, pitch: int | None) -> dict[str, Any]:
    """One run's numbers (see the module's docstring)."""
    policy = NNPolicy.load(run / CHECKPOINT)
    if policy.kind != "nn2":
        raise SystemExit(f"{run} holds an {policy.kind} policy; this study is NN-2's")
    tau = policy.config.threshold
    kept = until_success(policy.buffer, tau)
    keys = policy.weighted(policy.index_keys(0))
    row: dict[str, Any] = {"run": str(run), "tuples": int(len(kept)), "kept": float(kept.mean())}
    for name in ("all", "until_success"):
        if name == "until_success":
            policy.index = RowsIndex(keys, np.flatnonzero(kept))  # type: ignore[assignment]
        ran = evaluation_episodes(policy, episodes)
        success = np.array([succeeded(e, tau, policy.config.success) for e in ran])
        row[f"success_{name}"] = float(success.mean())
        if pitch is not None and name == "all":
            back = np.array([on_its_back(e.observations, pitch).mean() for e in ran])
            row["on_back_share_success"] = float(back[success].mean()) if success.any() else None
            row["on_back_share_failure"] = (
                float(back[~success].mean()) if (~success).any() else None
            )
            stored = on_its_back(policy.buffer.observations, pitch)
            row["on_back_share_stored"] = float(stored.mean())
            row["on_back_share_stored_kept"] = float(stored[kept].mean())
            row["on_back_share_stored_after_success"] = (
                float(stored[~kept].mean()) if (~kept).any() else None
            )
    return row


def main() -> None:
    """Print each run's numbers and the summary over runs."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("runs", nargs="+", type=Path, help="run folders of NN-2 policies")
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    parser.add_argument("--pitch-dimension", type=int, default=None, help="an angle's index")
    parser.add_argument("--workers", type=int, default=1, help="runs studied at a time")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.workers > 1:
        os.environ[threads.FIXED] = "1"  # inherited by the workers: one thread each
        with ProcessPoolExecutor(args.workers) as pool:
            per_run = list(
                pool.map(
                    study,
                    args.runs,
                    [args.episodes] * len(args.runs),
                    [args.pitch_dimension] * len(args.runs),
                )
            )
    else:
        with threads.running():
            per_run = [study(run, args.episodes, args.pitch_dimension) for run in args.runs]
    full = [r["success_all"] for r in per_run]
    kept = [r["success_until_success"] for r in per_run]
    summary = {
        "success_all": mean_ci(full),
        "success_until_success": mean_ci(kept),
        "until_success_minus_all": mean_ci([k - f for k, f in zip(kept, full, strict=True)]),
    }
    if args.json:
        print(json.dumps({"runs": per_run, "summary": summary}))
        return
    for row in per_run:
        print(json.dumps(row))
    for name, (mean, low, high) in summary.items():
        print(f"{name:24s} {mean:+.3f} [{low:+.3f}, {high:+.3f}]")


if __name__ == "__main__":
    main()
