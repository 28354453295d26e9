"""One batch of closed-loop episodes run as several streams, each on its own thread and core.

A batch asks one query a step, and then simulation and search take turns: each spreads over the
cores for its own call, neither twice as fast on two cores as on one, and the Python between
them runs on one core. Cut into streams of contiguous episodes, each with its own simulator and
one thread, one stream's search runs while another's simulation (or its Python) does: faiss and
MuJoCo release Python's lock while they work. ``benchmarks/started_search.py`` measures the
gain, ``benchmarks/stream_width.py`` how it depends on the width and the simulator
(``docs/speed.md``).

The episodes are the same as in one batch only where a query's answer does not depend on the
queries beside it (``NeighbourIndex.answers_alone``: the graph), so the policies run in streams
only then, only on a simulator that steps with Python's lock released (MuJoCo's batch), and
never in streams narrower than ``MIN_WIDTH`` episodes.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import Any

import gymnasium as gym
import numpy as np

from nnpolicy import threads
from nnpolicy.rollout.episodes import Episode, EpisodePlan, Retriever, run_batch
from nnpolicy.rollout.simulators import BatchSimulator

MIN_WIDTH = 4
"""The fewest episodes a stream runs. ``benchmarks/stream_width.py`` on Sparse Half-Cheetah: two
streams of 4 episodes or more were faster than one stream in each run, of 1 episode slower (a
stream pays the same Python a call for fewer episodes)."""


def stream_count(width: int, releases_lock: bool) -> int:
    """How many streams a batch of ``width`` episodes runs in: this run's share of the cores,
    no more than ``MIN_WIDTH``-episode streams allow, at least one; one on a simulator that
    holds Python's lock while it steps (``BatchSimulator.releases_lock`` False: Gymnasium's
    environments, where only the searches could overlap, and ``stream_width.py`` measured no
    gain on Sparse Double Pendulum).
    """
    if not releases_lock:
        return 1
    return max(1, min(threads.share(), width // MIN_WIDTH))


def stream_widths(width: int, streams: int) -> list[int]:
    """The episodes each of ``streams`` streams runs of a batch of ``width``, oldest first."""
    return [len(part) for part in np.array_split(np.arange(width), streams) if len(part)]


class _Stopped(Exception):
    """A stream ended early: another one failed, or the caller was interrupted."""


class _Stoppable:
    """A stream's view of the batch's retriever: once ``stop`` is set, its next step raises
    ``_Stopped``, so that a failure or a Ctrl-C does not wait for the rest of the batch.
    """

    def __init__(self, retriever: Retriever, stop: threading.Event):
        self.retriever, self.stop = retriever, stop
        self.open_loop = retriever.open_loop

    def begin(self, first_observations: np.ndarray) -> Any:
        return self.retriever.begin(first_observations)

    def act(self, state: Any, observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        if self.stop.is_set():
            raise _Stopped
        return self.retriever.act(state, observations, step, rows)


def run_streams(
    simulators: Sequence[BatchSimulator],
    plans: Sequence[EpisodePlan],
    retriever: Retriever,
    action_space: gym.spaces.Box,
) -> list[Episode]:
    """``run_batch`` of ``plans``, cut into ``len(simulators)`` streams run side by side.

    Stream i runs the i-th contiguous part of ``plans`` on ``simulators[i]`` (which must hold
    at least as many episodes), with one thread for each of its calls; the episodes come back
    in the order of ``plans``. The first failure in a stream, or an interruption of the caller,
    ends the other streams at their next step and reaches the caller.
    """
    widths = stream_widths(len(plans), len(simulators))
    if len(widths) <= 1:
        return run_batch(simulators[0], plans, retriever, action_space)
    starts = np.concatenate([[0], np.cumsum(widths)])
    stop = threading.Event()
    stoppable = _Stoppable(retriever, stop)

    def run(stream: int) -> list[Episode]:
        part = plans[starts[stream] : starts[stream + 1]]
        with threads.pinned(1):
            return run_batch(simulators[stream], part, stoppable, action_space)

    pool = ThreadPoolExecutor(len(widths), thread_name_prefix="nnpolicy-stream")
    try:
        futures = [pool.submit(run, stream) for stream in range(len(widths))]
        wait(futures, return_when=FIRST_EXCEPTION)
        for future in futures:
            failure = future.exception() if future.done() else None
            if failure is not None:
                raise failure
        finished = [future.result() for future in futures]
    except BaseException:
        stop.set()
        raise
    finally:
        pool.shutdown(wait=True)
    return [episode for part in finished for episode in part]
