"""NN-2: at every step, take the action of the nearest stored state history."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import AutoIndex
from nnpolicy.policies import guided_search
from nnpolicy.policies.base import NNPolicy
from nnpolicy.policies.neighbours import combined_actions
from nnpolicy.policies.options import NN2Retrieval


def state_histories(observations: np.ndarray, history: int) -> np.ndarray:
    """Each step's state history: the ``history`` observations up to it, oldest first.

    Before an episode has ``history`` observations, its first observation fills the missing ones.
    ``observations`` (L, obs) gives (L, history * obs).
    """
    steps = len(observations)
    rows = np.maximum(np.arange(steps)[:, None] + np.arange(1 - history, 1)[None, :], 0)
    return observations[rows].reshape(steps, -1)


class NN2(NNPolicy):
    """NN-2 of the paper: a (state history, action, return-to-go) tuple for every stored step.

    The state history is the current observation with the ``history - 1`` before it (the paper
    used 4). The goal the paper lists in the tuple is part of the observation in every task here
    (Reacher observes its target), so it needs no field of its own. The return-to-go of every
    tuple is kept (``buffer.returns_to_go()``) but, as in the paper, not used for retrieval.

    Beyond the paper (all off by default): ``neighbours`` above 1 combines the actions of that
    many nearest histories (``weighting``), and ``history_decay`` below 1 weighs older
    observations of a history less in the distance.
    """

    open_loop: bool = False
    batch_free: ClassVar[bool] = True
    kind: ClassVar[str] = "nn2"

    def configure(self) -> None:
        """Refuse a buffer too small for one episode."""
        self.options = self.config.nn2 or NN2Retrieval()
        limit = self.config.buffer_size
        if limit is not None and limit < self.horizon:
            raise NNPolicyError(
                f"buffer_size {limit:,} holds fewer tuples than one episode of {self.env_id} "
                f"({self.horizon:,} steps), so a full-length success could never be stored; "
                f"give buffer_size {self.horizon:,} or more"
            )

    def key_multipliers(self) -> np.ndarray | None:
        """key_scale's weights, times history_decay^(a/2) for the observation of age a.

        A key is oldest first, so the observation at position p of h has age h - 1 - p; its
        squared distance is weighted by history_decay^a.
        """
        base = super().key_multipliers()
        decay = self.options.history_decay
        if decay == 1.0:
            return base
        history = self.config.history
        ages = np.repeat(np.arange(history - 1, -1, -1), self.observation_size)
        factors = np.sqrt(decay) ** ages
        return factors if base is None else base * factors

    @property
    def key_size(self) -> int:
        """History length times observation size."""
        return self.config.history * self.observation_size

    def keys(self, first_episode: int) -> np.ndarray:
        """State histories of every step of episodes ``first_episode`` on."""
        starts, lengths = self.buffer.starts, self.buffer.lengths
        observations = self.buffer.observations
        parts = [
            state_histories(observations[start : start + length], self.config.history)
            for start, length in zip(starts[first_episode:], lengths[first_episode:], strict=True)
        ]
        return np.concatenate(parts) if parts else np.zeros((0, self.key_size))

    def buffer_units(self) -> int:
        """NN-2's buffer size counts tuples (steps)."""
        return self.buffer.steps

    def _units_per_episode(self) -> np.ndarray:
        return self.buffer.lengths

    def begin(self, first_observations: np.ndarray) -> np.ndarray:
        """State histories (b, history * obs), oldest first, filled with each first observation.

        Under guided search, each row's guidance state follows its history
        (``policies.guided_search``).
        """
        histories = np.tile(first_observations, (1, self.config.history))
        guide = guided_search.guide_of(self.config)
        if guide is None:
            return histories
        return np.concatenate([histories, guided_search.fresh_state(len(histories), guide.k)], 1)

    def _holds_graph(self) -> bool:
        return isinstance(self.index, AutoIndex) and self.index.holds_graph

    def act(
        self, state: np.ndarray, observations: np.ndarray, step: int, rows: np.ndarray
    ) -> np.ndarray:
        """Push ``observations`` into the histories of ``rows`` and retrieve their actions.

        With ``neighbours`` k above 1, the k nearest histories (all of them while fewer are
        stored) in one batched query, their actions combined by ``weighting``.
        """
        width, size = self.key_size, self.observation_size
        if step > 0:
            state[rows, : width - size] = state[rows, size:width]
            state[rows, width - size : width] = observations
        queries = state[rows, :width]
        setting = guided_search.guide_of(self.config)
        if setting is not None:
            if not setting.graph_only or self._holds_graph():
                guide = state[rows, width:]
                tuples = guided_search.nearest(self, queries, guide, setting)
                state[rows, width:] = guide
                return self.buffer.actions[tuples]
            # every step searches until the index holds the graph: no candidates carried over
            state[rows, width:] = guided_search.fresh_state(len(rows), setting.k)
        if self.options.neighbours == 1:
            _, tuples = self.search(queries)
            return self.buffer.actions[tuples]
        squared, nearest = self.search_k(queries, self.options.neighbours)
        return combined_actions(self.buffer.actions[nearest], squared, self.options.weighting)
