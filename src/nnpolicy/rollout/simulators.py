"""Batches of environments behind one interface: Gymnasium envs stepped in a loop, or MuJoCo's
own batched simulation for the MuJoCo tasks.

``run_batch`` (in ``episodes``) drives either through ``reset``, ``step`` and, where the
simulator has a faster way to replay fixed action sequences, ``open_loop``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar, Protocol

import gymnasium as gym
import numpy as np


class BatchSimulator(Protocol):
    """Several episodes of one environment, advanced together."""

    releases_lock: ClassVar[bool]
    """Whether it steps with Python's lock released, so that other threads run meanwhile (the
    batch's streams, ``rollout.streams``)."""

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Start ``len(seeds)`` episodes; their first observations (b, obs)."""
        ...

    def step(
        self, rows: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance episodes ``rows``: observations, rewards, episode ended, success held."""
        ...

    def open_loop(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Replay fixed actions (b, T, act) from the reset states, or None if not faster here.

        Returns observations before each action (b, T, obs), rewards (b, T), lengths (b,) and
        whether success held on any step (b,).
        """
        ...


class GymnasiumBatch:
    """Any Gymnasium environment: one instance per episode, stepped in a Python loop.

    This is Gymnasium's ``SyncVectorEnv`` with autoreset disabled, but for what a batch of
    episodes needs and ``SyncVectorEnv`` does not do:

    - **it steps only the episodes still running** (``rows``). Episodes of one batch end at
      different steps (Cart Pole leaves its track, a point mass reaches its goal);
      ``SyncVectorEnv`` steps every sub-environment on every call, and with autoreset
      disabled it refuses to step one that has ended, so it would have to autoreset them
      and throw their steps away;
    - **a batch may be narrower than its environments** (an iteration's last batch), and
      resets only the environments it uses, each with its episode's seed;
    - it gathers no info dicts, only the ``is_success`` flag.

    ``python benchmarks/gymnasium_batch.py`` measures both on the tasks that step through
    Gymnasium: the same episodes, bit for bit, and this batch the faster on each.
    """

    releases_lock: ClassVar[bool] = False  # Python steps each environment

    def __init__(self, envs: Sequence[gym.Env[np.ndarray, np.ndarray]]):
        self.envs = list(envs)

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Reset one env per seed."""
        return np.stack(
            [env.reset(seed=seed)[0] for env, seed in zip(self.envs, seeds, strict=False)]
        )

    def step(
        self, rows: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step each env of ``rows`` with its action."""
        observations, rewards, ended, success = [], [], [], []
        for row, action in zip(rows, actions, strict=True):
            observation, reward, terminated, truncated, info = self.envs[int(row)].step(action)
            observations.append(observation)
            rewards.append(float(reward))
            ended.append(terminated or truncated)
            success.append(bool(info.get("is_success", False)))
        return np.array(observations), np.array(rewards), np.array(ended), np.array(success)

    def open_loop(self, actions: np.ndarray) -> None:
        """No faster way than stepping."""
        return None
