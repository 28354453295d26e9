"""Mountain Car on Box2D, rebuilt from rllab's ``MountainCarEnv``: sparse or dense."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from Box2D import b2

from nnpolicy.envs.box2d_base import Box2DTask, box_action_space, unbounded_observation_space

MAX_FORCE = 1.0
GOAL_X = 0.6
RIM_X = 2.0
TRACK_SEGMENTS = 100
TRACK_WIDTH = 4.0
TRACK_HEIGHT = 1.0


def track_points() -> list[tuple[float, float]]:
    """The valley's chain, in the track body's frame (the body sits at (0, 1))."""
    m = TRACK_SEGMENTS
    return [
        (0.5 * i / m * TRACK_WIDTH, TRACK_HEIGHT * math.sin((i / m - 0.5) * math.pi))
        for i in range(-m, m + 1)
    ]


class SparseMountainCarEnv(Box2DTask):
    """## Description
    An under-powered cart in a sine-shaped valley must climb to x >= 0.6.

    ## Action space
    ``Box(-1, 1, (1,))``: force along the cart's own x axis (along the slope), scaled to +-1 N.

    ## Observation space
    2 numbers: cart x and cart x velocity.

    ## Rewards
    ``sparse=True`` (default): 1.0 on a step that ends with x >= 0.6, else 0.0, as the paper
    defines it. (VIME's code gave the reward on any termination, leaving over the left rim
    included; this task does not.) ``sparse=False``: rllab's dense reward (height bonus 1),
    -1 + the cart's height, its body origin's y in the world (about -0.83 resting at the bottom,
    about -0.4 at the goal, above 0 high on the left slope). The world is placed as rllab's (track
    body at (0, 1), cart starting at (0, 0.05)), so this y is rllab's ``cart.position[1]``, with
    no offset; the cart's origin rides 0.15 to 0.21 above the valley floor beneath it.
    ``info["is_success"]`` is the sparse success either way.

    ## Starting state
    The cart at rest at (0, 0.05), the valley's bottom, with x velocity ~ U(-1, 1).

    ## Episode end
    Terminated when x >= 0.6 (success) or |x| >= 2 (over a rim); truncated at 500 steps by
    registration.

    ## World
    Gravity (0, -10), 0.05 s a step, 8 velocity and 3 position iterations, no sleeping. The valley
    is a chain of 200 segments through (x, sin((x / 2 - 0.5) pi)) for x in [-2, 2], offset by
    (0, 1): its bottom is at x = 0 and its rims at x = -2 and x = 2.

    ## Arguments
    ``render_mode`` (None or ``"rgb_array"``), ``width`` and ``height`` of the frames, ``sparse``.
    """

    time_step = 0.05
    view = (-2.2, 2.2, -0.3, 2.2)

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 400,
        height: int = 228,
        *,
        sparse: bool = True,
    ):
        self.action_space = box_action_space(1)
        self.observation_space = unbounded_observation_space(
            [-math.inf, -math.inf], [math.inf, math.inf]
        )
        super().__init__(render_mode, width, height, sparse=sparse)

    def _build(self, world: b2.world) -> None:
        self.track = world.CreateStaticBody(position=(0.0, 1.0))
        self.track.CreateFixture(shape=b2.chainShape(vertices_chain=track_points()))
        self.cart = world.CreateDynamicBody(position=(0.0, 0.05))
        self.cart.CreatePolygonFixture(box=(0.2, 0.1), density=5.0, friction=0.0005)

    def _set_start_state(self, rng: np.random.Generator) -> None:
        self.cart.linearVelocity = (float(rng.uniform(-1.0, 1.0)), 0.0)

    def _apply_control(self, action: np.ndarray) -> None:
        force = self.cart.GetWorldVector((float(action[0]) * MAX_FORCE, 0.0))
        self.cart.ApplyForce(force, self.cart.position, True)

    def _observation(self) -> np.ndarray:
        return np.array([self.cart.position[0], self.cart.linearVelocity[0]])

    def _is_success(self) -> bool:
        return self.cart.position[0] >= GOAL_X

    def _is_terminated(self) -> bool:
        x = self.cart.position[0]
        return x >= GOAL_X or abs(x) >= RIM_X

    def _dense_reward(self) -> float:
        return -1.0 + self.cart.position[1]

    def _draw(self, draw: Any, surface: Any, to_pixels: Any) -> None:
        points = [to_pixels((x, y + 1.0)) for x, y in track_points()]
        draw.lines(surface, (60, 60, 60), False, points, 2)
        goal_y = 1.0 + TRACK_HEIGHT * math.sin((GOAL_X / (0.5 * TRACK_WIDTH) - 0.5) * math.pi)
        draw.line(
            surface,
            (60, 160, 60),
            to_pixels((GOAL_X, goal_y)),
            to_pixels((GOAL_X, goal_y + 0.4)),
            3,
        )
        draw.polygon(
            surface, (70, 110, 200), [to_pixels(p) for p in self.polygon_points(self.cart)]
        )
