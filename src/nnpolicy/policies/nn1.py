"""NN-1: replay the stored episode whose initial state is nearest to the new one."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from nnpolicy.index import make_index
from nnpolicy.policies import replanning, replay_memory
from nnpolicy.policies.base import NNPolicy
from nnpolicy.policies.options import NN1Retrieval
from nnpolicy.rollout.episodes import Episode


class NN1(NNPolicy):
    """NN-1 of the paper: whole successful episodes, keyed by their initial observation.

    At an episode's start the stored episode with the nearest initial observation is retrieved and
    its actions are executed in order (plus exploration noise while collecting). Past the end of
    a retrieved episode that was shorter than the new one, the action is the centre of the action
    space (zero for the normalised tasks): the stored episode says nothing about what comes next,
    and doing nothing adds no energy to the system.

    Beyond the paper (``NN1Retrieval``, absent by default): ``choose``, ``prune_unreliable`` and
    ``replace_within`` (``policies.replay_memory``) change which stored episode is replayed
    and which are kept; ``replan_drift`` makes NN-1 closed loop (``policies.replanning``).
    """

    open_loop: bool = True
    kind: ClassVar[str] = "nn1"

    def configure(self) -> None:
        """The retrieval options; with ``replan_drift``, closed loop and an index of all steps."""
        self.options = self.config.nn1 or NN1Retrieval()
        self.open_loop = self.options.replan_drift is None
        if not self.open_loop:
            self.step_index = make_index(self.config.engine.index, self.observation_size)
        self._replayed: np.ndarray | None = None  # the episodes the last ``begin`` retrieved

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

    # ----- retrieval ------------------------------------------------------------------------
    def retrieve(self, first_observations: np.ndarray) -> np.ndarray:
        """The stored episode to replay from each of ``first_observations``: the nearest."""
        if self.options.choose == "nearest":
            return self.search(first_observations)[1]
        return replay_memory.choose_candidate(self, first_observations)

    def begin(self, first_observations: np.ndarray) -> np.ndarray:
        """The retrieved action sequences, (b, horizon, act), padded with the centre action.

        Closed loop (``replan_drift``): the rows each episode follows (``replanning``).
        """
        episodes = self._replayed = self.retrieve(first_observations)
        if not self.open_loop:
            return replanning.begin_following(self, episodes)
        plans = np.tile(self._centre(), (len(episodes), self.horizon, 1))
        starts, lengths = self.buffer.starts, self.buffer.lengths
        for row, episode in enumerate(episodes):
            length, start = min(int(lengths[episode]), self.horizon), int(starts[episode])
            plans[row, :length] = self.buffer.actions[start : start + length]
        return plans

    def act(
        self, state: np.ndarray, observations: np.ndarray, step: int, rows: np.ndarray
    ) -> np.ndarray:
        """The retrieved episode's action at ``step``; NN-1 does not look at ``observations``.

        Past the horizon (an environment that runs longer than the policy's, stepped through
        ``predict``) the action is the centre, as past the end of a shorter stored episode.
        """
        if not self.open_loop:
            return replanning.follow(self, state, observations, rows)
        if step >= state.shape[1]:
            return np.tile(self._centre(), (len(rows), 1))
        return state[rows, step]

    # ----- what NN-1 learns of its replays (policies.replay_memory) -------------------------
    def store(self, episodes: list[Episode]) -> None:
        """Store ``episodes``; with ``replace_within``, first drop the ones they replace."""
        replay_memory.drop_replaced(self, episodes)
        super().store(episodes)

    def record_replays(self, succeeded: np.ndarray) -> None:
        """Count how each replay of the batch that just ended fared (open loop); then prune."""
        replayed, self._replayed = self._replayed, None
        if self.open_loop and replayed is not None:
            replay_memory.count_replays(self, replayed, succeeded)

    def _centre(self) -> np.ndarray:
        return ((self.action_space.low + self.action_space.high) / 2.0).astype(np.float64)
