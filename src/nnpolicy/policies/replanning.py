"""NN-1 closed loop (``replan_drift``): follow the retrieved episode while it still fits.

The paper replays the retrieved episode open loop. With ``replan_drift`` NN-1 follows it
time-aligned while the current observation stays near that episode's stored observation at
the same step, and otherwise continues the episode of the nearest stored observation (of any
episode, at any step) from that observation's step. Its retrieval state is one pair of buffer
rows per episode: the stored step it follows next and the end of that stored episode.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from nnpolicy.policies.neighbours import drifted

if TYPE_CHECKING:
    from nnpolicy.policies.nn1 import NN1


def begin_following(policy: NN1, episodes: np.ndarray) -> np.ndarray:
    """(b, 2) buffer rows: the first step of each retrieved episode and its end (exclusive)."""
    starts, lengths = policy.buffer.starts, policy.buffer.lengths
    return np.stack([starts[episodes], starts[episodes] + lengths[episodes]], axis=1)


def follow(
    policy: NN1, state: np.ndarray, observations: np.ndarray, rows: np.ndarray
) -> np.ndarray:
    """Follow each row's stored episode, re-retrieving the rows that drifted from it.

    A row re-retrieves when its followed episode has no stored step left, or when the
    Euclidean distance (key_scale applied) between ``observations`` and the stored observation
    of the step it follows is above ``replan_drift``. All rows that re-retrieve are searched in
    one batched query over every stored observation; each continues the stored episode of its
    nearest one from that step. The action is the stored action of the step followed, and
    every row then moves one stored step on.
    """
    drift = policy.options.replan_drift
    assert policy.step_index is not None and drift is not None
    cursor, end = state[rows, 0].copy(), state[rows, 1].copy()
    inside = cursor < end
    stored = policy.buffer.observations[np.where(inside, cursor, 0)]
    weighted = policy.weighted_observations(observations)
    again = drifted(weighted, policy.weighted_observations(stored), inside, drift)
    if again.any():
        _, found = policy.step_index.search(weighted[again])
        ends = np.cumsum(policy.buffer.lengths)
        cursor[again] = found
        end[again] = ends[np.searchsorted(ends, found, side="right")]
    state[rows, 0], state[rows, 1] = cursor + 1, end
    return policy.buffer.actions[cursor]
