"""What the three Box2D tasks share: world stepping, action checks, rewards, drawing.

Each task rebuilds its world on every reset, so that no cached contact or warm-start impulse of
an earlier episode can leak into the next one: the same seed then gives the same episode, bit
for bit, whatever ran before.
"""

from __future__ import annotations

import os
from abc import abstractmethod
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from Box2D import b2
from gymnasium import spaces

from nnpolicy.envs.actions import checked_action

Colour = tuple[int, int, int]


class Box2DTask(gym.Env[np.ndarray, np.ndarray]):
    """A task on a Box2D world, in the manner of rllab's ``Box2DEnv``.

    Subclasses build the world, set the random start state, apply the (physical) control and
    state the success and termination conditions and the dense reward; this class does the rest.
    The reward is the sparse success (1.0 or 0.0) when ``sparse`` (the default), else the task's
    dense reward; ``info["is_success"]`` is the sparse success either way.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    time_step: ClassVar[float]
    velocity_iterations: ClassVar[int] = 8
    position_iterations: ClassVar[int] = 3
    physics_steps_per_action: ClassVar[int] = 1
    gravity: ClassVar[tuple[float, float]] = (0.0, -10.0)
    #: World rectangle (x_min, x_max, y_min, y_max) drawn by ``render``.
    view: ClassVar[tuple[float, float, float, float]]

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 400,
        height: int = 300,
        *,
        sparse: bool = True,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.sparse = sparse
        self.width, self.height = width, height
        self.metadata = {**type(self).metadata, "render_fps": self._render_fps()}
        self.world = self._new_world()
        self._build(self.world)

    @classmethod
    def _render_fps(cls) -> int:
        return max(1, round(1.0 / (cls.time_step * cls.physics_steps_per_action)))

    def _new_world(self) -> b2.world:
        world = b2.world(gravity=self.gravity, doSleep=False)
        world.warmStarting = True
        world.continuousPhysics = True
        return world

    @abstractmethod
    def _build(self, world: b2.world) -> None:
        """Create bodies, fixtures and joints in a fresh world."""

    @abstractmethod
    def _set_start_state(self, rng: np.random.Generator) -> None:
        """Draw the random initial state from ``rng`` and set it on the bodies."""

    @abstractmethod
    def _apply_control(self, action: np.ndarray) -> None:
        """Apply the normalised ``action`` for one physics step."""

    @abstractmethod
    def _observation(self) -> np.ndarray:
        """The observation of the current state."""

    @abstractmethod
    def _is_success(self) -> bool:
        """Whether the success condition holds now."""

    @abstractmethod
    def _dense_reward(self) -> float:
        """The dense reward of the step that has just ended (``sparse=False``)."""

    def _is_terminated(self) -> bool:
        return False

    @abstractmethod
    def _draw(self, draw: Any, surface: Any, to_pixels: Any) -> None:
        """Draw the bodies with ``draw`` (``pygame.draw``) on ``surface``."""

    def _keep_awake(self) -> None:
        # b2World(doSleep=False) does not stop bodies falling asleep in this binding.
        for body in self.world.bodies:
            body.sleepingAllowed = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Rebuild the world and draw a random start state."""
        super().reset(seed=seed)
        self.world = self._new_world()
        self._build(self.world)
        self._keep_awake()
        self._set_start_state(self.np_random)
        return self._observation(), {"is_success": self._is_success()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (clipped to [-1, 1]) and advance the physics."""
        action = checked_action(action, self.action_space)
        for _ in range(self.physics_steps_per_action):
            self._apply_control(action)
            self.world.Step(self.time_step, self.velocity_iterations, self.position_iterations)
        success = self._is_success()
        reward = float(success) if self.sparse else float(self._dense_reward())
        return (
            self._observation(),
            reward,
            self._is_terminated(),
            False,
            {"is_success": success},
        )

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """An RGB picture of the world (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        x_min, x_max, y_min, y_max = self.view
        scale = min(self.width / (x_max - x_min), self.height / (y_max - y_min))

        def to_pixels(point: Any) -> tuple[float, float]:
            x, y = point
            return (x - x_min) * scale, self.height - (y - y_min) * scale

        surface = pygame.Surface((self.width, self.height))
        surface.fill((255, 255, 255))
        self._draw(pygame.draw, surface, to_pixels)
        return np.transpose(pygame.surfarray.array3d(surface), (1, 0, 2)).copy()

    @staticmethod
    def polygon_points(body: b2.body) -> list[tuple[float, float]]:
        """World coordinates of the first polygon fixture's vertices of ``body``."""
        shape = body.fixtures[0].shape
        return [tuple(body.GetWorldPoint(v)) for v in shape.vertices]


def box_action_space(size: int) -> spaces.Box:
    """The normalised action space of every task."""
    return spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)


def unbounded_observation_space(low: list[float], high: list[float]) -> spaces.Box:
    """An observation space; infinite bounds stand where the physics has none."""
    return spaces.Box(np.array(low), np.array(high), dtype=np.float64)


def set_rigid_velocity(
    body: b2.body, origin_velocity: tuple[float, float], angular_velocity: float
) -> None:
    """Give ``body`` the motion whose origin moves at ``origin_velocity``.

    Box2D's ``linearVelocity`` is that of the centre of mass, so the rotation's share is added
    for a body whose centre is away from its origin.
    """
    r = body.worldCenter - body.position
    body.angularVelocity = angular_velocity
    body.linearVelocity = (
        origin_velocity[0] - angular_velocity * r[1],
        origin_velocity[1] + angular_velocity * r[0],
    )
