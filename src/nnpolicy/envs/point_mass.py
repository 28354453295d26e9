"""A tiny 2-D point mass that must reach a fixed goal: the smallest task an NN policy can solve.

It exists so that tests and newcomers can watch NN-1 and NN-2 learn in a second, with no
simulator to install; its dynamics are a plain double integrator.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from nnpolicy.envs.actions import checked_action

GOAL = np.array([0.5, 0.5])
GOAL_RADIUS = 0.1
DT = 0.1
MAX_ACCELERATION = 1.0


class PointMassEnv(gym.Env[np.ndarray, np.ndarray]):
    """## Description
    A unit point mass on a plane, starting near the origin, must come within 0.1 of (0.5, 0.5).

    ## Action space
    ``Box(-1, 1, (2,))``: acceleration in x and y (1 unit/s^2 at most), 0.1 s a step.

    ## Observation space
    4 numbers: position x, y and velocity x, y.

    ## Rewards
    1.0 on a step that ends within 0.1 of the goal, else 0.0.

    ## Starting state
    Position ~ U(-0.02, 0.02) per coordinate, at rest.

    ## Episode end
    Terminated on reaching the goal; truncated at 30 steps by registration.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(self, render_mode: str | None = None):
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        self._state = np.zeros(4)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start near the origin, at rest."""
        super().reset(seed=seed)
        self._state = np.concatenate([self.np_random.uniform(-0.02, 0.02, size=2), np.zeros(2)])
        return self._state.copy(), {"is_success": False}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Accelerate for one step."""
        acceleration = checked_action(action, self.action_space) * MAX_ACCELERATION
        position, velocity = self._state[:2], self._state[2:]
        velocity = velocity + DT * acceleration
        position = position + DT * velocity
        self._state = np.concatenate([position, velocity])
        success = bool(np.linalg.norm(position - GOAL) < GOAL_RADIUS)
        return self._state.copy(), float(success), success, False, {"is_success": success}

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """A 64 x 64 picture: the goal in green, the mass in blue."""
        if self.render_mode != "rgb_array":
            return None
        frame = np.full((64, 64, 3), 255, dtype=np.uint8)
        for point, colour in ((GOAL, (60, 160, 60)), (self._state[:2], (70, 110, 200))):
            col, row = np.clip(((point + 1.0) / 2.0 * 63).astype(int), 0, 63)
            frame[max(row - 2, 0) : row + 3, max(col - 2, 0) : col + 3] = colour
        return frame[::-1].copy()
