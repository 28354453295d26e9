"""Double Pendulum on Box2D, rebuilt from rllab's ``DoublePendulumEnv``: sparse or dense."""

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

LINK_LENGTH = 1.0
LINK_WIDTH = 0.1
MAX_TORQUE = 50.0
MOTOR_SPEED = 1e5
SUCCESS_DISTANCE = 1.0


class SparseDoublePendulumEnv(Box2DTask):
    """## Description
    An acrobot: two links hang from a fixed hinge, and only the elbow is actuated. The tip of the
    second link must come within 1 of the point straight above the hinge at twice a link's length.

    ## Action space
    ``Box(-1, 1, (1,))``: the elbow motor, driven towards +-1e5 rad/s (the sign of the action)
    with a maximum torque of |action| x 50 N m.

    ## Observation space
    6 numbers: sin, cos and angular velocity of link 1's body angle, then the same of link 2's.

    ## Rewards
    ``sparse=True`` (default): 1.0 on a step that ends with the true tip of link 2 (its local
    point (0, -1) in world coordinates) closer than 1 to the target (0, 2), else 0.0.
    ``sparse=False``: rllab's dense reward, minus the Euclidean distance from that tip to (0, 2)
    (between -4, hanging still, and 0). rllab's code flipped the sign of the tip's x; this task
    uses the true tip in both. ``info["is_success"]`` is the sparse success either way.

    ## Starting state
    Both angles ~ N(0, 0.1^2), both angular velocities ~ N(0, 0.01^2): hanging down. Link 2 is
    placed on link 1's tip with the matching velocity.

    ## Episode end
    Never terminated; truncated at 500 steps by registration.

    ## World
    Gravity (0, -10), 0.01 s a physics step, two physics steps an action, 20 velocity and 20
    position iterations, no sleeping.

    ## Arguments
    ``render_mode`` (None or ``"rgb_array"``), ``width`` and ``height`` of the frames, ``sparse``.
    """

    time_step = 0.01
    velocity_iterations = 20
    position_iterations = 20
    physics_steps_per_action = 2
    view = (-2.5, 2.5, -2.5, 2.5)

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 300,
        height: int = 300,
        *,
        sparse: bool = True,
    ):
        self.action_space = box_action_space(1)
        inf = math.inf
        self.observation_space = unbounded_observation_space(
            [-1, -1, -inf, -1, -1, -inf], [1, 1, inf, 1, 1, inf]
        )
        super().__init__(render_mode, width, height, sparse=sparse)

    def _link(self, world: b2.world, origin: tuple[float, float]) -> b2.body:
        half = LINK_WIDTH / 2
        link = world.CreateDynamicBody(position=origin)
        link.CreatePolygonFixture(
            vertices=[(-half, 0.0), (half, 0.0), (half, -LINK_LENGTH), (-half, -LINK_LENGTH)],
            density=5.0,
            groupIndex=-1,
        )
        return link

    def _build(self, world: b2.world) -> None:
        self.track = world.CreateStaticBody(position=(0.0, -0.1))
        self.track.CreatePolygonFixture(box=(100.0, 0.1), groupIndex=-1)
        self.link1 = self._link(world, (0.0, 0.0))
        self.link2 = self._link(world, (0.0, -LINK_LENGTH))
        world.CreateRevoluteJoint(bodyA=self.track, bodyB=self.link1, anchor=(0.0, 0.0))
        self.elbow = world.CreateRevoluteJoint(
            bodyA=self.link1, bodyB=self.link2, anchor=(0.0, -LINK_LENGTH), enableMotor=True
        )

    def _set_start_state(self, rng: np.random.Generator) -> None:
        angle1, angle2 = rng.normal(0.0, 0.1, size=2)
        velocity1, velocity2 = rng.normal(0.0, 0.01, size=2)
        self.link1.position = (0.0, 0.0)
        self.link1.angle = angle1
        set_rigid_velocity(self.link1, (0.0, 0.0), velocity1)
        self.link2.position = self.link1.GetWorldPoint((0.0, -LINK_LENGTH))
        self.link2.angle = angle2
        elbow_velocity = self.link1.GetLinearVelocityFromLocalPoint((0.0, -LINK_LENGTH))
        set_rigid_velocity(self.link2, tuple(elbow_velocity), velocity2)

    def _apply_control(self, action: np.ndarray) -> None:
        a = float(action[0])
        self.elbow.motorSpeed = math.copysign(MOTOR_SPEED, a) if a != 0.0 else 0.0
        self.elbow.maxMotorTorque = abs(a) * MAX_TORQUE

    def _observation(self) -> np.ndarray:
        a1, a2 = self.link1.angle, self.link2.angle
        return np.array(
            [
                math.sin(a1),
                math.cos(a1),
                self.link1.angularVelocity,
                math.sin(a2),
                math.cos(a2),
                self.link2.angularVelocity,
            ]
        )

    def tip_distance(self) -> float:
        """Distance from the tip of link 2 to the target straight above the hinge."""
        tip = self.link2.GetWorldPoint((0.0, -LINK_LENGTH))
        return math.hypot(tip[0], tip[1] - 2 * LINK_LENGTH)

    def _is_success(self) -> bool:
        return self.tip_distance() < SUCCESS_DISTANCE

    def _dense_reward(self) -> float:
        return -self.tip_distance()

    def _draw(self, draw: Any, surface: Any, to_pixels: Any) -> None:
        target = to_pixels((0.0, 2 * LINK_LENGTH))
        draw.circle(surface, (120, 200, 120), target, SUCCESS_DISTANCE * self.width / 5, 1)
        draw.polygon(
            surface, (70, 110, 200), [to_pixels(p) for p in self.polygon_points(self.link1)]
        )
        draw.polygon(
            surface, (220, 140, 40), [to_pixels(p) for p in self.polygon_points(self.link2)]
        )
