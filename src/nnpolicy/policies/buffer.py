"""The buffer B: every step of every successful episode, as flat preallocated arrays.

NN-1 and NN-2 keep the same buffer and differ only in the keys they derive from it (an episode's
first observation, or the state history at each step).
"""

from __future__ import annotations

import numpy as np


class GrowingArray:
    """A numpy array that appends in amortised O(1), by doubling its capacity."""

    def __init__(self, row_shape: tuple[int, ...], dtype: type = np.float64, capacity: int = 1024):
        self._data: np.ndarray = np.zeros((capacity, *row_shape), dtype=dtype)
        self._size = 0

    def __len__(self) -> int:
        return self._size

    @property
    def array(self) -> np.ndarray:
        """A view of the filled rows."""
        return self._data[: self._size]

    def extend(self, rows: np.ndarray) -> None:
        """Append ``rows``."""
        end = self._size + len(rows)
        if end > len(self._data):
            grown = np.zeros(
                (max(end, 2 * len(self._data)), *self._data.shape[1:]), self._data.dtype
            )
            grown[: self._size] = self.array
            self._data = grown
        self._data[self._size : end] = rows
        self._size = end

    def keep(self, rows: np.ndarray) -> None:
        """Keep only the rows where the boolean mask ``rows`` is True, in their order."""
        kept = self.array[rows]
        self._data[: len(kept)] = kept
        self._size = len(kept)

    def drop_front(self, count: int) -> None:
        """Remove the first ``count`` rows."""
        kept = self._data[count : self._size].copy()
        self._data[: len(kept)] = kept
        self._size = len(kept)


class Buffer:
    """Successful episodes: observations before each action, actions, rewards, and boundaries."""

    def __init__(self, observation_size: int, action_size: int):
        self.observation_size = observation_size
        self.action_size = action_size
        self._observations = GrowingArray((observation_size,))
        self._actions = GrowingArray((action_size,))
        self._rewards = GrowingArray(())
        self._lengths = GrowingArray((), dtype=np.int64)
        # how each stored episode fared when replayed while exploring (NN-1's choose reliable)
        self._replays = GrowingArray((), dtype=np.int64)
        self._replay_successes = GrowingArray((), dtype=np.int64)

    @property
    def observations(self) -> np.ndarray:
        """(steps, observation_size): the observation each stored action answered."""
        return self._observations.array

    @property
    def actions(self) -> np.ndarray:
        """(steps, action_size): the stored actions, as executed (after noise and clipping)."""
        return self._actions.array

    @property
    def rewards(self) -> np.ndarray:
        """(steps,): the reward after each stored action."""
        return self._rewards.array

    @property
    def lengths(self) -> np.ndarray:
        """(episodes,): steps in each stored episode, oldest first."""
        return self._lengths.array

    @property
    def replays(self) -> np.ndarray:
        """(episodes,): times each stored episode was replayed by an exploring NN-1 episode."""
        return self._replays.array

    @property
    def replay_successes(self) -> np.ndarray:
        """(episodes,): how many of those replays succeeded."""
        return self._replay_successes.array

    def record_replays(self, episodes: np.ndarray, succeeded: np.ndarray) -> None:
        """Count one replay of each of ``episodes`` (numbers, repeats allowed) and its outcome."""
        self._replays.array[:] += np.bincount(episodes, minlength=self.episodes)
        self._replay_successes.array[:] += np.bincount(episodes[succeeded], minlength=self.episodes)

    @property
    def starts(self) -> np.ndarray:
        """(episodes,): row of each episode's first step."""
        return np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)

    @property
    def episodes(self) -> int:
        """Number of stored episodes."""
        return len(self._lengths)

    @property
    def steps(self) -> int:
        """Number of stored steps (NN-2's tuples)."""
        return len(self._actions)

    def returns_to_go(self) -> np.ndarray:
        """(steps,): the sum of rewards from each step to its episode's end."""
        rewards = self.rewards
        ends = np.cumsum(self.lengths)
        totals = np.cumsum(rewards[::-1])[::-1]
        after_episode = np.append(totals, 0.0)[np.repeat(ends, self.lengths)]
        return totals - after_episode

    def add(self, observations: np.ndarray, actions: np.ndarray, rewards: np.ndarray) -> None:
        """Store one episode: ``observations`` (L, obs), ``actions`` (L, act), ``rewards`` (L,)."""
        length = len(actions)
        if length == 0 or len(observations) != length or len(rewards) != length:
            raise ValueError("an episode needs as many observations, actions and rewards, >= 1")
        self._observations.extend(observations)
        self._actions.extend(actions)
        self._rewards.extend(rewards)
        self._lengths.extend(np.array([length]))
        self._replays.extend(np.zeros(1, dtype=np.int64))
        self._replay_successes.extend(np.zeros(1, dtype=np.int64))

    def drop_oldest(self, episodes: int) -> None:
        """Remove the ``episodes`` oldest episodes."""
        steps = int(self.lengths[:episodes].sum())
        for array in (self._observations, self._actions, self._rewards):
            array.drop_front(steps)
        for per_episode in (self._lengths, self._replays, self._replay_successes):
            per_episode.drop_front(episodes)

    def episode_returns(self) -> np.ndarray:
        """(episodes,): each stored episode's return, summed as ``Episode.total_return`` sums."""
        rewards = self.rewards
        return np.array(
            [
                float(rewards[start : start + length].sum())
                for start, length in zip(self.starts, self.lengths, strict=True)
            ],
            dtype=np.float64,
        )

    def keep_episodes(self, episodes: np.ndarray) -> None:
        """Keep only the episodes where the boolean mask ``episodes`` is True, in their order."""
        steps = np.repeat(episodes, self.lengths)
        for array in (self._observations, self._actions, self._rewards):
            array.keep(steps)
        for per_episode in (self._lengths, self._replays, self._replay_successes):
            per_episode.keep(episodes)

    def state(self) -> dict[str, np.ndarray]:
        """The stored data as plain arrays (what a checkpoint saves)."""
        return {
            "observations": self.observations.copy(),
            "actions": self.actions.copy(),
            "rewards": self.rewards.copy(),
            "lengths": self.lengths.copy(),
            "replays": self.replays.copy(),
            "replay_successes": self.replay_successes.copy(),
        }

    @classmethod
    def from_state(cls, state: dict[str, np.ndarray]) -> Buffer:
        """Rebuild a buffer from ``state`` (already validated by the loader).

        A state without replay counts (saved before they were kept) starts them at zero.
        """
        buffer = cls(state["observations"].shape[1], state["actions"].shape[1])
        buffer._observations.extend(state["observations"])
        buffer._actions.extend(state["actions"])
        buffer._rewards.extend(state["rewards"])
        buffer._lengths.extend(state["lengths"])
        untried = np.zeros(len(state["lengths"]), dtype=np.int64)
        buffer._replays.extend(state.get("replays", untried))
        buffer._replay_successes.extend(state.get("replay_successes", untried))
        return buffer
