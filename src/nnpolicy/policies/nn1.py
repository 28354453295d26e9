"""NN-1: replay the stored episode whose initial state is nearest to the new one."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from nnpolicy.policies.base import NNPolicy


class NN1(NNPolicy):
    """NN-1 of the paper: whole successful episodes, keyed by their initial observation.

    At an episode's start the stored episode with the nearest initial observation is retrieved and
    its actions are executed in order (plus exploration noise while collecting). Past the end of
    a retrieved episode that was shorter than the new one, the action is the centre of the action
    space (zero for the normalised tasks): the stored episode says nothing about what comes next,
    and doing nothing adds no energy to the system.
    """

    open_loop: bool = True
    kind: ClassVar[str] = "nn1"

    @property
    def key_size(self) -> int:
        """The observation size: keys are initial observations."""
        return self.observation_size

    def keys(self, first_episode: int) -> np.ndarray:
        """Initial observations of episodes ``first_episode`` on."""
        return self.buffer.observations[self.buffer.starts[first_episode:]]

    def buffer_units(self) -> int:
        """NN-1's buffer size counts episodes."""
        return self.buffer.episodes

    def retrieve(self, first_observations: np.ndarray) -> np.ndarray:
        """Stored episode numbers nearest to each of ``first_observations``."""
        return self.search(first_observations)[1]

    def begin(self, first_observations: np.ndarray) -> np.ndarray:
        """The retrieved action sequences, (b, horizon, act), padded with the centre action."""
        episodes = self.retrieve(first_observations)
        plans = np.tile(self._centre(), (len(episodes), self.horizon, 1))
        starts, lengths = self.buffer.starts, self.buffer.lengths
        for row, episode in enumerate(episodes):
            length = min(int(lengths[episode]), self.horizon)
            start = int(starts[episode])
            plans[row, :length] = self.buffer.actions[start : start + length]
        return plans

    def act(
        self, state: np.ndarray, observations: np.ndarray, step: int, rows: np.ndarray
    ) -> np.ndarray:
        """The retrieved episode's action at ``step``; NN-1 does not look at ``observations``.

        Past the horizon (an environment that runs longer than the policy's, stepped through
        ``predict``) the action is the centre, as past the end of a shorter stored episode.
        """
        if step >= state.shape[1]:
            return np.tile(self._centre(), (len(rows), 1))
        return state[rows, step]

    def _centre(self) -> np.ndarray:
        return ((self.action_space.low + self.action_space.high) / 2.0).astype(np.float64)
