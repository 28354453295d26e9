"""Wrappers that the paper's protocol needs and Gymnasium lacks for continuous actions."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


class ActionRepeat(
    gym.Wrapper[np.ndarray, np.ndarray, np.ndarray, np.ndarray], gym.utils.RecordConstructorArgs
):
    """Issue each action ``repeat`` times, summing the rewards (the paper's Cart Pole used 4).

    Stops early when the episode ends. Placed outside ``TimeLimit``, the horizon still counts
    the inner environment's steps, so an episode lasts as long in simulated time as without it.
    ``info["is_success"]`` is true when the success condition held on any of the repeated steps.
    Its ``repeat`` is recorded in the environment's spec (``additional_wrappers``), so that
    ``gymnasium.make(env.spec)`` (and a dataset's ``recover_environment``) rebuilds it.
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], repeat: int):
        if int(repeat) != repeat or repeat < 1:
            raise ValueError(f"action repeat must be a whole number >= 1, got {repeat!r}")
        gym.utils.RecordConstructorArgs.__init__(self, repeat=int(repeat))
        super().__init__(env)
        self.repeat = int(repeat)

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step ``repeat`` times with the same action."""
        total = 0.0
        success = False
        for _ in range(self.repeat):
            observation, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            success = success or bool(info.get("is_success", False))
            if terminated or truncated:
                break
        info = {**info, "is_success": success}
        return observation, total, terminated, truncated, info
