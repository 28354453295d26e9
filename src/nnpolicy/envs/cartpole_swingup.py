"""Cartpole Swing-up on Box2D, rebuilt from rllab's ``CartpoleSwingupEnv``: sparse or dense."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from Box2D import b2

from nnpolicy.envs.box2d_base import (
    Box2DTask,
    box_action_space,
    set_rigid_velocity,
    unbounded_observation_space,
)

CART_WIDTH = 4.0 / math.sqrt(12.0)
CART_HEIGHT = 3.0 / math.sqrt(12.0)
POLE_LENGTH = 1.0
POLE_WIDTH = 0.1
MAX_FORCE = 10.0
TRACK_LIMIT = 3.0
SUCCESS_COS = 0.8
TERMINATION_PENALTY = -100.0


class SparseCartpoleSwingupEnv(Box2DTask):
    """## Description
    A pole hinged on a cart that slides on a track must be swung up from hanging down.

    ## Action space
    ``Box(-1, 1, (1,))``: horizontal force on the cart, scaled to +-10 N, applied at the cart's
    origin along its own x axis.

    ## Observation space
    4 numbers: cart x, cart x velocity, pole angle (the body angle: 0 is up, pi is down; not
    wrapped, as in rllab), pole angular velocity.

    ## Rewards
    ``sparse=True`` (default): 1.0 on a step that ends with cos(pole angle) > 0.8 and |x| <= 3,
    else 0.0. ``sparse=False``: rllab's dense reward, -100 on the step that ends the episode
    (|x| > 3), else cos(pole angle) (1 upright, -1 hanging down). rllab also gave -1 for |x| > 3
    without termination, which cannot happen, both limits being 3. ``info["is_success"]`` is the
    sparse success either way.

    ## Starting state
    x ~ U(-1, 1), x velocity ~ U(-2, 2), angle ~ U(pi - 1, pi + 1), angular velocity ~ U(-3, 3).
    The pole is placed on the cart's hinge with the matching velocity (rllab moved only the cart
    and let the joint pull the pole across on the first step).

    ## Episode end
    Terminated when |x| > 3; truncated at 500 steps by registration.

    ## World
    Gravity (0, -10), 0.05 s a step, 8 velocity and 3 position iterations, no sleeping.

    ## Arguments
    ``render_mode`` (None or ``"rgb_array"``), ``width`` and ``height`` of the frames, ``sparse``.
    """

    time_step = 0.05
    velocity_iterations = 8
    position_iterations = 3
    view = (-4.0, 4.0, -1.5, 3.0)

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 400,
        height: int = 225,
        *,
        sparse: bool = True,
    ):
        self.action_space = box_action_space(1)
        inf = math.inf
        self.observation_space = unbounded_observation_space([-inf] * 4, [inf] * 4)
        super().__init__(render_mode, width, height, sparse=sparse)

    def _build(self, world: b2.world) -> None:
        h = CART_HEIGHT
        self.track = world.CreateStaticBody(position=(0.0, h / 2))
        self.track.CreatePolygonFixture(box=(100.0, 0.1), groupIndex=-1)
        self.cart = world.CreateDynamicBody(position=(0.0, h / 2))
        self.cart.CreatePolygonFixture(box=(CART_WIDTH / 2, h / 2), density=1.0, friction=0.0005)
        self.pole = world.CreateDynamicBody(position=(0.0, h))
        half = POLE_WIDTH / 2
        self.pole.CreatePolygonFixture(
            vertices=[(-half, 0.0), (half, 0.0), (half, POLE_LENGTH), (-half, POLE_LENGTH)],
            density=1.0,
            friction=0.000002,
            groupIndex=-1,
        )
        world.CreateRevoluteJoint(bodyA=self.cart, bodyB=self.pole, anchor=(0.0, h))
        world.CreatePrismaticJoint(
            bodyA=self.track, bodyB=self.cart, anchor=(0.0, h / 2), axis=(1.0, 0.0)
        )

    def _set_start_state(self, rng: np.random.Generator) -> None:
        x, x_velocity, angle, angular_velocity = rng.uniform(
            [-1.0, -2.0, math.pi - 1.0, -3.0], [1.0, 2.0, math.pi + 1.0, 3.0]
        )
        self.cart.position = (x, CART_HEIGHT / 2)
        self.cart.linearVelocity = (x_velocity, 0.0)
        self.pole.position = (x, CART_HEIGHT)
        self.pole.angle = angle
        set_rigid_velocity(self.pole, (x_velocity, 0.0), angular_velocity)

    def _apply_control(self, action: np.ndarray) -> None:
        force = self.cart.GetWorldVector((float(action[0]) * MAX_FORCE, 0.0))
        self.cart.ApplyForce(force, self.cart.position, True)

    def _observation(self) -> np.ndarray:
        return np.array(
            [
                self.cart.position[0],
                self.cart.linearVelocity[0],
                self.pole.angle,
                self.pole.angularVelocity,
            ]
        )

    def _is_success(self) -> bool:
        return math.cos(self.pole.angle) > SUCCESS_COS and abs(self.cart.position[0]) <= TRACK_LIMIT

    def _is_terminated(self) -> bool:
        return abs(self.cart.position[0]) > TRACK_LIMIT

    def _dense_reward(self) -> float:
        if self._is_terminated():
            return TERMINATION_PENALTY
        return math.cos(self.pole.angle)

    def _draw(self, draw: Any, surface: Any, to_pixels: Any) -> None:
        draw.line(surface, (60, 60, 60), to_pixels((-4, 0)), to_pixels((4, 0)), 2)
        for limit in (-TRACK_LIMIT, TRACK_LIMIT):
            draw.line(surface, (200, 60, 60), to_pixels((limit, -0.3)), to_pixels((limit, 0.3)), 2)
        draw.polygon(
            surface, (70, 110, 200), [to_pixels(p) for p in self.polygon_points(self.cart)]
        )
        draw.polygon(
            surface, (220, 140, 40), [to_pixels(p) for p in self.polygon_points(self.pole)]
        )
