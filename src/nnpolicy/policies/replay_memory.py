"""What NN-1 remembers of its stored episodes beyond the paper: how their replays fared.

Open loop, NN-1 counts each stored episode's replays by exploring episodes and their successes
(``Buffer.replays``). ``choose`` reliable replays the most reliable of the ``candidates``
nearest, least-effort the one of smallest mean action norm; ``prune_unreliable`` drops the
stored episodes that keep failing; ``replace_within`` lets a new success replace a nearby
stored one that took more effort. The paper replays the nearest and keeps every success.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.neighbours import chosen_candidates
from nnpolicy.policies.options import PRUNE_AFTER_REPLAYS
from nnpolicy.rollout.episodes import Episode

if TYPE_CHECKING:
    from nnpolicy.policies.nn1 import NN1


def episode_efforts(policy: NN1) -> np.ndarray:
    """(episodes,): each stored episode's mean action norm (``Episode.action_norm``)."""
    b = policy.buffer
    return np.add.reduceat(np.linalg.norm(b.actions, axis=1), b.starts) / b.lengths


def choose_candidate(policy: NN1, first_observations: np.ndarray) -> np.ndarray:
    """Of each start's ``candidates`` nearest stored episodes, the one ``choose`` prefers.

    reliable: the highest (successes + 1) / (replays + 1); least-effort: the smallest mean
    action norm. Ties go to the nearer.
    """
    _, nearest = policy.search_k(first_observations, policy.options.candidates)
    b = policy.buffer
    if policy.options.choose == "reliable":
        merit = (b.replay_successes + 1.0) / (b.replays + 1.0)
    else:
        merit = -episode_efforts(policy)
    return chosen_candidates(nearest, merit)


def count_replays(policy: NN1, replayed: np.ndarray, succeeded: np.ndarray) -> None:
    """Count the outcome of each replay of the batch that just ended; then prune.

    ``prune_unreliable`` p above 0: stored episodes replayed at least ``PRUNE_AFTER_REPLAYS``
    times with a share of successes below p leave the buffer.
    """
    if len(replayed) != len(succeeded):
        raise NNPolicyError(
            f"{len(succeeded)} outcomes for the {len(replayed)} episodes the batch retrieved"
        )
    b = policy.buffer
    b.record_replays(replayed, succeeded)
    floor = policy.options.prune_unreliable
    if floor > 0.0:
        failing = (b.replays >= PRUNE_AFTER_REPLAYS) & (b.replay_successes < floor * b.replays)
        if failing.any():
            b.keep_episodes(~failing)
            policy.rebuild_index()


def drop_replaced(policy: NN1, episodes: list[Episode]) -> None:
    """Before ``episodes`` are stored, drop the stored episodes they replace.

    A stored episode leaves when a new one's initial observation is within ``replace_within``
    of its own (the index's distance, so in the key space) and the new one's mean action norm
    is smaller.
    """
    radius = policy.options.replace_within
    if radius is None or not episodes or len(policy.index) == 0:
        return
    starts = np.stack([episode.observations[0] for episode in episodes])
    squared, nearest = policy.search(starts)
    stored_effort = episode_efforts(policy)[nearest]
    new_effort = np.array([episode.action_norm for episode in episodes])
    replaced = (squared <= radius * radius) & (new_effort < stored_effort)
    if replaced.any():
        kept = np.ones(policy.buffer.episodes, dtype=bool)
        kept[nearest[replaced]] = False
        policy.buffer.keep_episodes(kept)
        policy.rebuild_index()
