"""NN-2's search begun at the successors (``--guidance K --guide-ef E``) against the graph's own
search, on the Half-Cheetah histories NN-2 meets, at growing buffers, measured in one run.

Usage: python benchmarks/started_search.py [--sizes 100000,1000000] [--settings 1,2,...]
           [--recall-sets 1] [--repeats 3] [--json]

One NN-2 buffer on Sparse Half-Cheetah (the graph index, ``--index hnsw``) is filled with real
random-action episodes of 200 steps. At each size, each setting of SETTINGS is measured on the
same buffer and graph, timed in REPEATS turns (``--repeats N``: N turns), each turn one
Gymnasium ``HalfCheetah-v5`` stepped 20,000 times for its rate and then the two collections:
  collect_steps_s   NN-2 training collection (100 exploring episodes, one batched query a
                    stream a step, in the streams the policy runs on this machine's cores,
                    nnpolicy.rollout.streams; the median over the turns of the same episodes)
  collect_steps_s_one_stream   the same episodes in one stream, one batched query a step (the
                    collection before streams), in the same turns
  streams_over_one_stream   collect_steps_s over collect_steps_s_one_stream
  gym_step_rate_steps_s   the Gymnasium environment's median over the turns
  over_gym_step_rate   collect_steps_s over gym_step_rate_steps_s (and
                    over_gym_step_rate_one_stream: the one stream's)
  over_gym_step_rate_turns   each turn's streams over that turn's Gymnasium rate
  over_gym_step_rate_mean, over_gym_step_rate_low, over_gym_step_rate_high   their mean and
                    its 95% t-interval over the turns
  recall            the share of the steps of 100 evaluation episodes (noise off) whose answer
                    is at the exact nearest distance, each checked against exact search of the
                    same history; with ``--recall-sets N``, of N sets of 100 such episodes
                    (evaluation iterations 0 to N-1), pooled
  recall_sets       each set's recall, in iteration order
  recall_mean, recall_low, recall_high   their mean and its 95% t-interval over the sets
                    (equal to the one set's recall where N is 1)
  searched_share    the share of those evaluation steps whose query reached the index (1
                    without guidance)
The settings: the graph searched from its top every step (the policy's own search, 32
candidates); every step begun at the successors of the previous step's 8 nearest (tolerance
-1: no step is answered by the successors alone) keeping 16 or 24 candidates; and successors
taken at tolerance -0.1 or 0, the other steps begun at them with 16; and successors taken at
tolerance -0.1, the other steps begun at them with 24; and the nearest successor taken
where the next nearest lies at least 2 or 2.5 times as far (``--guide-gap``, tolerance 100:
the gap alone decides), the other steps begun at them with 24; and the same at a gap of 2.25,
and at a gap of 2 with a tolerance of 0.5 as well; and two looser tests that search less and
more widely: a gap of 1.5 with a tolerance of 1, the other steps begun with 32, and a gap of
1.5 alone, the other steps begun with 40. ``--settings`` measures only the settings of those
numbers (1 to 12, in the order above). Each row also goes to stderr (to
stdout without --json) as soon as it is measured.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from buffers import (
    ExactTally,
    cheetah_nn2,
    fill,
    guided,
    one_stream,
    show_row,
    whole_number,
    whole_numbers,
)
from nnpolicy.analysis.stats import RATE, mean_ci
from nnpolicy.policies import NN2, guided_search
from nnpolicy.rollout.episodes import EVALUATE, TRAIN
from throughput import gym_step_rate

SETTINGS: tuple[tuple[str, int, float, int, float], ...] = (
    ("the graph from its top", 0, 0.0, 0, 0.0),
    ("begun at the successors, 16 candidates", 8, -1.0, 16, 0.0),
    ("begun at the successors, 24 candidates", 8, -1.0, 24, 0.0),
    ("successors at tolerance -0.1, else begun there with 16", 8, -0.1, 16, 0.0),
    ("successors at tolerance 0, else begun there with 16", 8, 0.0, 16, 0.0),
    ("successors at tolerance -0.1, else begun there with 24", 8, -0.1, 24, 0.0),
    ("successors at gap 2, else begun there with 24", 8, 100.0, 24, 2.0),
    ("successors at gap 2.5, else begun there with 24", 8, 100.0, 24, 2.5),
    ("successors at gap 2.25, else begun there with 24", 8, 100.0, 24, 2.25),
    ("successors at gap 2 and tolerance 0.5, else begun there with 24", 8, 0.5, 24, 2.0),
    ("successors at gap 1.5 and tolerance 1, else begun there with 32", 8, 1.0, 32, 1.5),
    ("successors at gap 1.5, else begun there with 40", 8, 100.0, 40, 1.5),
)
"""(name, guidance K, tolerance T, guide_ef E, guide_gap G) of each setting measured."""
REPEATS = 3


class BufferGrew(RuntimeError):
    """A timed collection stored an episode: the buffer is too small for this benchmark."""


def refuse_growth(policy: NN2, stored: int, option: str) -> None:
    """Raise ``BufferGrew`` unless ``policy`` still holds ``stored`` tuples (``option``: the
    script's option that sets the buffer's size).
    """
    if policy.buffer.steps != stored:
        raise BufferGrew(
            f"a timed collection stored a successful episode ({stored:,} tuples grew to "
            f"{policy.buffer.steps:,}), so the next would run on another buffer; measure at a "
            f"larger {option}"
        )


def collection_rates(policy: NN2, repeats: int = REPEATS) -> dict[str, Any]:
    """Steps/s of ``repeats`` turns, each one Gymnasium ``HalfCheetah-v5`` (20,000 random
    steps) and then the same 100 exploring episodes collected in the policy's streams and in
    one stream (``one_stream``): the medians over the turns and each turn's streams over its
    Gymnasium rate, with their mean and its 95% t-interval over the turns.

    The Gymnasium environment is stepped in every turn, beside the collections it divides,
    because this shared machine's speed drifts by a tenth or more within minutes. Refuses
    episodes that differ between the two ways, and a collection that stored an episode (the
    next would run on another buffer).
    """
    gym: list[float] = []
    rates: tuple[list[float], list[float]] = ([], [])
    stored = policy.buffer.steps
    for _ in range(repeats):
        gym.append(gym_step_rate(20_000))
        batches = []
        for way, collected in enumerate(rates):
            with one_stream() if way else contextlib.nullcontext():
                started = time.perf_counter()
                batch = policy.run_episodes(100, TRAIN, 2, explore=True)
                seconds = time.perf_counter() - started
                collected.append(sum(len(e.actions) for e in batch) / seconds)
            batches.append(batch)
            refuse_growth(policy, stored, "--sizes")
        if any(not np.array_equal(a.actions, b.actions) for a, b in zip(*batches, strict=True)):
            raise RuntimeError("the streams ran other episodes than one stream")
    rate, one, gym_rate = (float(np.median(r)) for r in (*rates, gym))
    turns = [r / g for r, g in zip(rates[0], gym, strict=True)]
    mean, low, high = mean_ci(turns)
    return {
        "collect_steps_s": rate,
        "collect_steps_s_one_stream": one,
        "streams_over_one_stream": rate / one,
        "gym_step_rate_steps_s": gym_rate,
        "over_gym_step_rate": rate / gym_rate,
        "over_gym_step_rate_one_stream": one / gym_rate,
        "over_gym_step_rate_turns": turns,
        "over_gym_step_rate_mean": mean,
        "over_gym_step_rate_low": low,
        "over_gym_step_rate_high": high,
    }


def recall(
    policy: NN2, guidance: int, iteration: int = 0, tally: ExactTally | None = None
) -> tuple[float, int]:
    """Share of 100 evaluation episodes' steps (those of ``iteration``) answered at the exact
    nearest distance; steps. ``tally``: the exact search to check with, if already built for
    ``policy``'s keys (it is then counted on from where it stands).
    """
    tally = ExactTally(policy, 1e-6) if tally is None else tally
    checked, hits = tally.steps, tally.at_exact
    check = tally.add

    if guidance:
        original: Callable[..., np.ndarray] = guided_search.nearest

        def nearest(
            policy_: NN2, queries: np.ndarray, guide: np.ndarray, setting: guided_search.Guide
        ) -> np.ndarray:
            answer = original(policy_, queries, guide, setting)
            check(queries, answer)
            return answer

        guided_search.nearest = nearest  # type: ignore[assignment]
        try:
            policy.run_episodes(100, EVALUATE, iteration, explore=False)
        finally:
            guided_search.nearest = original  # type: ignore[assignment]
    else:
        search = policy.search

        def searched(queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            squared, answer = search(queries)
            check(queries, answer)
            return squared, answer

        policy.search = searched  # type: ignore[method-assign]
        try:
            policy.run_episodes(100, EVALUATE, iteration, explore=False)
        finally:
            del policy.search
    steps = tally.steps - checked
    return (tally.at_exact - hits) / steps, steps


def recall_over_sets(policy: NN2, guidance: int, sets: int) -> dict[str, Any]:
    """``recall`` on ``sets`` independent sets of 100 evaluation episodes (iterations 0 to
    sets - 1), checked by one exact search: pooled, each set's, their mean with its 95%
    t-interval over the sets, and the steps checked.
    """
    tally = ExactTally(policy, 1e-6)
    each = [recall(policy, guidance, iteration, tally)[0] for iteration in range(sets)]
    mean, low, high = mean_ci(each, bounds=RATE)
    return {
        "recall": tally.at_exact / tally.steps,
        "recall_sets": each,
        "recall_mean": mean,
        "recall_low": low,
        "recall_high": high,
        "steps": tally.steps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--sizes", default="100000,1000000", help="buffer sizes, in tuples")
    parser.add_argument(
        "--settings",
        default=",".join(str(n) for n in range(1, len(SETTINGS) + 1)),
        help=f"the settings to measure, by number (1 to {len(SETTINGS)}); default: all",
    )
    parser.add_argument(
        "--recall-sets",
        default="1",
        help="sets of 100 evaluation episodes each setting's recall is measured on",
    )
    parser.add_argument(
        "--repeats",
        default=str(REPEATS),
        help="turns of the Gymnasium environment and the two collections each setting is timed in",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    sizes = whole_numbers(parser, "--sizes", args.sizes, 1_000)
    chosen = whole_numbers(parser, "--settings", args.settings, 1, len(SETTINGS))
    sets = whole_number(parser, "--recall-sets", args.recall_sets, 1, 20)
    repeats = whole_number(parser, "--repeats", args.repeats, 1, 50)
    settings = [SETTINGS[n - 1] for n in dict.fromkeys(chosen)]
    policy = cheetah_nn2("hnsw")
    rows: list[dict[str, Any]] = []
    iteration = 100
    for size in sizes:
        iteration = fill(policy, size, iteration)
        for name, guidance, tolerance, ef, gap in settings:
            with guided(policy, guidance, tolerance, ef, gap) as searched:
                try:
                    rates = collection_rates(policy, repeats)
                except BufferGrew as error:
                    parser.error(str(error))
                searched[0] = 0
                recalled = recall_over_sets(policy, guidance, sets)
                steps = recalled.pop("steps")
                share = searched[0] / steps if guidance else 1.0
            row = {
                "tuples": policy.buffer.steps,
                "setting": name,
                "guidance": guidance,
                "guide_tolerance": tolerance,
                "guide_ef": ef,
                "guide_gap": gap,
                **rates,
                **recalled,
                "searched_share": share,
            }
            show_row(row, rows, args.json)
    if args.json:
        print(json.dumps({"rows": rows}, indent=1))


if __name__ == "__main__":
    main()
