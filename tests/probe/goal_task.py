"""A small goal-conditioned task of our own: PointMass behind a Gymnasium wrapper that gives
Dict observations (observation, achieved_goal, desired_goal), reward -1 per step until the
goal is reached and ``info["is_success"]``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from nnpolicy.envs.point_mass import GOAL, PointMassEnv

GOAL_TASK = "probetest/GoalPointMass-v0"


class GoalDict(gym.ObservationWrapper):
    def __init__(self, env):
        super().__init__(env)
        box = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "observation": env.observation_space,
                "achieved_goal": box,
                "desired_goal": box,
            }
        )

    def observation(self, observation):
        return {
            "observation": observation,
            "achieved_goal": observation[:2].copy(),
            "desired_goal": GOAL.copy(),
        }

    def step(self, action):
        observation, _, terminated, truncated, info = super().step(action)
        return observation, 0.0 if info["is_success"] else -1.0, terminated, truncated, info


def make_goal_task(**kwargs):
    return GoalDict(PointMassEnv(**kwargs))


if GOAL_TASK not in gym.registry:
    gym.register(GOAL_TASK, entry_point=make_goal_task, max_episode_steps=30)
