"""How narrow a stream may be: NN-2 collection in one stream and in one stream a core, for
batches of growing width, on a MuJoCo task and a Box2D task, measured in one run.

Usage: python benchmarks/stream_width.py [--tuples 100000] [--widths 2,4,6,8,10,16,32,100]
       [--json]

For each task (Sparse Half-Cheetah, stepped by MuJoCo's batch with Python's lock released; Sparse
Double Pendulum, stepped through Gymnasium in Python), one NN-2 buffer on the graph (``--index hnsw
--guidance 0``: every step searches it) is filled with real random-action episodes of 200 steps to
``--tuples``. Then, for each batch width W, the same 100 evaluation episodes (noise off, so the
buffer stays as it is) are run in batches of W, in turns: in one stream, and cut into as many
streams as this run's share of the cores (``nnpolicy.rollout.streams``, whatever its floors
say). Prints a row per task and width:
  steps_s_one_stream / steps_s_streams   episode steps a second (the median of 3 collections)
  streams_over_one_stream                the gain of streams at that width (above 1: faster)
  stream_width                           episodes in each stream (the narrowest)
The script refuses episodes that differ between the two ways. By these figures
``nnpolicy.rollout.streams`` makes streams of ``MIN_WIDTH`` episodes or more, and only on
MuJoCo's batch (``docs/speed.md``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from buffers import EPISODE_STEPS, fill, one_stream, show_row, whole_numbers
from nnpolicy import threads
from nnpolicy.policies import NN2, NNConfig
from nnpolicy.rollout import streams
from nnpolicy.rollout.episodes import EVALUATE

TASKS = ("nnpolicy/SparseHalfCheetah-v0", "nnpolicy/SparseDoublePendulum-v0")
EPISODES = 100
"""Episodes of each timed collection, in batches of the width measured."""
REPEATS = 3


def streams_forced(width: int) -> int:
    """The streams ``every_stream`` cuts a batch of ``width`` episodes into: one a core."""
    return max(1, min(threads.share(), width))


@contextlib.contextmanager
def every_stream() -> Iterator[None]:
    """Collection in one stream a core for any batch of two episodes or more, on any simulator."""
    count = streams.stream_count
    streams.stream_count = lambda width, releases_lock: streams_forced(width)
    try:
        yield
    finally:
        streams.stream_count = count


def collect(policy: NN2, width: int) -> tuple[float, list[np.ndarray]]:
    """Steps a second of ``EPISODES`` evaluation episodes in batches of ``width``; their actions.

    Evaluation (noise off), not training: a training batch stores its successful episodes, and
    the episodes timed next would meet another buffer.
    """
    started = time.perf_counter()
    episodes = policy.run_episodes(EPISODES, EVALUATE, 0, explore=False, width=width)
    seconds = time.perf_counter() - started
    return sum(len(e.actions) for e in episodes) / seconds, [e.actions for e in episodes]


def rates(policy: NN2, width: int) -> tuple[float, float]:
    """Median steps a second in one stream and in streams, in turns on the same episodes."""
    measured: tuple[list[float], list[float]] = ([], [])
    for _ in range(REPEATS):
        runs = []
        for way, collected in enumerate(measured):
            with every_stream() if way else one_stream():
                rate, actions = collect(policy, width)
            collected.append(rate)
            runs.append(actions)
        if any(not np.array_equal(a, b) for a, b in zip(*runs, strict=True)):
            raise RuntimeError(f"streams of batches of {width} ran other episodes than one stream")
    return float(np.median(measured[0])), float(np.median(measured[1]))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--tuples", type=int, default=100_000, help="stored tuples (default 1e5)")
    parser.add_argument("--widths", default="2,4,6,8,10,16,32,100", help="batch widths")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    widths = whole_numbers(parser, "--widths", args.widths, 1, EPISODES)
    if args.tuples < 1_000:
        parser.error("--tuples: at least 1000")
    rows: list[dict[str, Any]] = []
    for task in TASKS:
        config = NNConfig().with_options(
            seed=0,
            max_episode_steps=EPISODE_STEPS,
            index="hnsw",
            guidance=0,
            batch_episodes=EPISODES,
        )
        policy = NN2(task, config)
        fill(policy, args.tuples)
        for width in widths:
            one, many = rates(policy, width)
            row = {
                "task": task,
                "tuples": policy.buffer.steps,
                "width": width,
                "streams": streams_forced(width),
                "stream_width": width // streams_forced(width),
                "steps_s_one_stream": one,
                "steps_s_streams": many,
                "streams_over_one_stream": many / one,
            }
            show_row(row, rows, args.json)
    if args.json:
        print(json.dumps({"cores": threads.share(), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
