"""Per-dimension weights of the retrieval distance, measured on the task itself.

The paper retrieves by plain Euclidean distance, so a dimension with a large range (an angle in
radians) outweighs one with a small range (a velocity), whatever either means for the outcome.
``key_scale="std"`` divides each observation dimension by its standard deviation, measured
before any learning on episodes drawn from the seed: for NN-1, whose keys are initial
observations, over ``RESETS`` initial observations; for NN-2, over every observation of
``EPISODES`` episodes of uniform random actions (so too for NN-1 with ``replan_drift``, closed
loop, which compares observations along whole episodes). The weights are a function of the
environment and the seed alone, so a loaded or resumed policy measures the same ones again.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

RESETS = 100
EPISODES = 10


def key_weights(
    env: gym.Env[Any, Any], action_space: gym.spaces.Box, seed: int, open_loop: bool
) -> np.ndarray:
    """Weights per observation dimension of ``env``, measured from ``seed``; closes ``env``.

    ``open_loop`` (NN-1): over initial observations; otherwise over whole random episodes.
    """
    rng = np.random.default_rng([seed, 4])
    low, high = action_space.low, action_space.high
    seen = []
    for _ in range(RESETS if open_loop else EPISODES):
        observation, _ = env.reset(seed=int(rng.integers(2**31)))
        seen.append(observation)
        done = open_loop  # NN-1's keys are initial observations only
        while not done:
            observation, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
            seen.append(observation)
            done = terminated or truncated
    env.close()
    spread = np.std(np.asarray(seen, dtype=np.float64), axis=0)
    # a dimension that never varies says nothing about which memory fits: weight 0
    varies = spread > 1e-9 * max(float(spread.max()), 1e-300)
    return np.where(varies, 1.0 / np.where(varies, spread, 1.0), 0.0)
