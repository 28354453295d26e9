"""NN-1: replay the stored episode whose initial state is nearest to the new one."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import make_index
from nnpolicy.policies.base import NNPolicy
from nnpolicy.policies.neighbours import chosen_candidates, drifted
from nnpolicy.policies.options import PRUNE_AFTER_REPLAYS, NN1Retrieval
from nnpolicy.rollout.episodes import Episode


class NN1(NNPolicy):
    """NN-1 of the paper: whole successful episodes, keyed by their initial observation.

    At an episode's start the stored episode with the nearest initial observation is retrieved and
    its actions are executed in order (plus exploration noise while collecting). Past the end of
    a retrieved episode that was shorter than the new one, the action is the centre of the action
    space (zero for the normalised tasks): the stored episode says nothing about what comes next,
    and doing nothing adds no energy to the system.

    With ``replan_drift`` set, NN-1 is closed loop (``begin`` and ``act`` of the replanning
    variant below): it follows the retrieved episode while the current observation stays near
    that episode's stored observation at the same step, and otherwise continues the episode of
    the nearest stored observation from that observation's step.

    Open loop, NN-1 remembers how each stored episode fared when exploring episodes replayed
    it (``Buffer.replays``): ``choose`` reliable replays the most reliable of the
    ``candidates`` nearest, and ``prune_unreliable`` drops the stored episodes that keep failing.
    ``replace_within`` lets a new success replace a nearby stored one that took more effort.
    """

    open_loop: bool = True
    kind: ClassVar[str] = "nn1"

    def configure(self) -> None:
        """With ``replan_drift``, closed loop and an index of every stored step."""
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

    def retrieve(self, first_observations: np.ndarray) -> np.ndarray:
        """The stored episode to replay from each of ``first_observations``: see ``choose``."""
        rule = self.options.choose
        if rule == "nearest":
            return self.search(first_observations)[1]
        _, nearest = self.search_k(first_observations, self.options.candidates)
        b = self.buffer
        if rule == "reliable":
            merit = (b.replay_successes + 1.0) / (b.replays + 1.0)
        else:
            merit = -self.episode_efforts()
        return chosen_candidates(nearest, merit)

    def store(self, episodes: list[Episode]) -> None:
        """Store ``episodes``; with ``replace_within``, first drop the ones they replace.

        A stored episode leaves when a new one's initial observation is within
        ``replace_within`` of its own (the index's distance, so in the key space) and the new
        one's mean action norm is smaller; the new ones are then stored as always.
        """
        radius = self.options.replace_within
        if radius is not None and episodes and len(self.index) > 0:
            starts = np.stack([episode.observations[0] for episode in episodes])
            squared, nearest = self.search(starts)
            stored_effort = self.episode_efforts()[nearest]
            new_effort = np.array([episode.action_norm for episode in episodes])
            replaced = (squared <= radius * radius) & (new_effort < stored_effort)
            if replaced.any():
                kept = np.ones(self.buffer.episodes, dtype=bool)
                kept[nearest[replaced]] = False
                self.buffer.keep_episodes(kept)
                self.rebuild_index()
        super().store(episodes)

    def episode_efforts(self) -> np.ndarray:
        """(episodes,): each stored episode's mean action norm (``Episode.action_norm``)."""
        b = self.buffer
        return np.add.reduceat(np.linalg.norm(b.actions, axis=1), b.starts) / b.lengths

    def record_replays(self, succeeded: np.ndarray) -> None:
        """Count the outcome of each replay of the batch that just ended; then prune.

        ``prune_unreliable`` p above 0: stored episodes replayed at least
        ``PRUNE_AFTER_REPLAYS`` times with a share of successes below p leave the buffer.
        """
        replayed, self._replayed = self._replayed, None
        if not self.open_loop or replayed is None:
            return
        if len(replayed) != len(succeeded):
            raise NNPolicyError(
                f"{len(succeeded)} outcomes for the {len(replayed)} episodes the batch retrieved"
            )
        b = self.buffer
        b.record_replays(replayed, succeeded)
        floor = self.options.prune_unreliable
        if floor > 0.0:
            failing = (b.replays >= PRUNE_AFTER_REPLAYS) & (b.replay_successes < floor * b.replays)
            if failing.any():
                b.keep_episodes(~failing)
                self.rebuild_index()

    def begin(self, first_observations: np.ndarray) -> np.ndarray:
        """The retrieved action sequences, (b, horizon, act), padded with the centre action.

        With ``replan_drift``: (b, 2) buffer rows, the stored step each episode follows next
        and the end (exclusive) of the stored episode it lies in.
        """
        episodes = self.retrieve(first_observations)
        self._replayed = episodes
        starts, lengths = self.buffer.starts, self.buffer.lengths
        if not self.open_loop:
            return np.stack([starts[episodes], starts[episodes] + lengths[episodes]], axis=1)
        plans = np.tile(self._centre(), (len(episodes), self.horizon, 1))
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
        With ``replan_drift`` see ``replan``.
        """
        if not self.open_loop:
            return self.replan(state, observations, rows)
        if step >= state.shape[1]:
            return np.tile(self._centre(), (len(rows), 1))
        return state[rows, step]

    def replan(self, state: np.ndarray, observations: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Follow each row's stored episode, re-retrieving the rows that drifted from it.

        A row re-retrieves when its followed episode has no stored step left, or when the
        Euclidean distance (key_scale applied) between ``observations`` and the stored
        observation of the step it follows is above ``replan_drift``. All rows that
        re-retrieve are searched in one batched query over every stored observation; each
        continues the stored episode of its nearest one from that step. The action is the
        stored action of the step followed, and every row then moves one stored step on.
        """
        drift = self.options.replan_drift
        assert self.step_index is not None and drift is not None
        cursor, end = state[rows, 0].copy(), state[rows, 1].copy()
        inside = cursor < end
        stored = self.buffer.observations[np.where(inside, cursor, 0)]
        weighted = self.weighted_observations(observations)
        again = drifted(weighted, self.weighted_observations(stored), inside, drift)
        if again.any():
            _, found = self.step_index.search(weighted[again])
            ends = np.cumsum(self.buffer.lengths)
            cursor[again] = found
            end[again] = ends[np.searchsorted(ends, found, side="right")]
        state[rows, 0], state[rows, 1] = cursor + 1, end
        return self.buffer.actions[cursor]

    def _centre(self) -> np.ndarray:
        return ((self.action_space.low + self.action_space.high) / 2.0).astype(np.float64)
