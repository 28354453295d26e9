"""The tasks of nnpolicy, registered with Gymnasium under the ``nnpolicy/`` namespace.

Entry points are strings, so a simulator is imported only when one of its tasks is made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

NAMESPACE = "nnpolicy"


@dataclass(frozen=True)
class TaskSpec:
    """One registered task, with what ``nnpolicy envs`` prints about it."""

    name: str
    entry_point: str
    max_episode_steps: int
    observation_size: int
    action_size: int
    simulator: str
    success: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    paper_task: bool = True

    @property
    def env_id(self) -> str:
        """The id to pass to ``gymnasium.make``."""
        return f"{NAMESPACE}/{self.name}-v0"


_MUJOCO = "nnpolicy.envs.mujoco_tasks"
TASKS: tuple[TaskSpec, ...] = (
    TaskSpec(
        "SparseReacher",
        f"{_MUJOCO}:SparseReacherEnv",
        50,
        10,
        2,
        "MuJoCo",
        "fingertip within 0.04 of the target",
    ),
    TaskSpec(
        "SparseHalfCheetah",
        f"{_MUJOCO}:SparseHalfCheetahEnv",
        1000,
        17,
        6,
        "MuJoCo",
        "torso x >= 5",
    ),
    TaskSpec(
        "SparseCartpoleSwingup",
        "nnpolicy.envs.cartpole_swingup:SparseCartpoleSwingupEnv",
        500,
        4,
        1,
        "Box2D",
        "cos(pole angle) > 0.8 and |x| <= 3",
    ),
    TaskSpec(
        "SparseDoublePendulum",
        "nnpolicy.envs.double_pendulum:SparseDoublePendulumEnv",
        500,
        6,
        1,
        "Box2D",
        "tip of link 2 within 1 of (0, 2)",
    ),
    TaskSpec(
        "SparseMountainCar",
        "nnpolicy.envs.mountain_car:SparseMountainCarEnv",
        500,
        2,
        1,
        "Box2D",
        "x >= 0.6",
    ),
    TaskSpec(
        "DenseReacher",
        f"{_MUJOCO}:SparseReacherEnv",
        50,
        10,
        2,
        "MuJoCo",
        "dense: Gymnasium's Reacher-v5 reward",
        {"sparse": False},
        paper_task=False,
    ),
    TaskSpec(
        "DenseHalfCheetah",
        f"{_MUJOCO}:SparseHalfCheetahEnv",
        1000,
        17,
        6,
        "MuJoCo",
        "dense: Gymnasium's HalfCheetah-v5 reward",
        {"sparse": False},
        paper_task=False,
    ),
    TaskSpec(
        "DenseCartpoleSwingup",
        "nnpolicy.envs.cartpole_swingup:SparseCartpoleSwingupEnv",
        500,
        4,
        1,
        "Box2D",
        "dense: rllab's reward (cos(pole angle); -100 when |x| > 3 ends the episode)",
        {"sparse": False},
        paper_task=False,
    ),
    TaskSpec(
        "DenseDoublePendulum",
        "nnpolicy.envs.double_pendulum:SparseDoublePendulumEnv",
        500,
        6,
        1,
        "Box2D",
        "dense: rllab's reward (minus the distance from the tip of link 2 to (0, 2))",
        {"sparse": False},
        paper_task=False,
    ),
    TaskSpec(
        "DenseMountainCar",
        "nnpolicy.envs.mountain_car:SparseMountainCarEnv",
        500,
        2,
        1,
        "Box2D",
        "dense: rllab's reward (-1 + the cart's height y)",
        {"sparse": False},
        paper_task=False,
    ),
    TaskSpec(
        "PointMass",
        "nnpolicy.envs.point_mass:PointMassEnv",
        30,
        4,
        2,
        "numpy",
        "within 0.1 of (0.5, 0.5)",
        paper_task=False,
    ),
)


TASKS_BY_NAME: dict[str, TaskSpec] = {task.name: task for task in TASKS}
"""Each task by its name (the id without namespace and version), e.g. ``SparseReacher``."""


def register_tasks() -> None:
    """Register every task with Gymnasium (idempotent)."""
    for task in TASKS:
        if task.env_id not in gym.registry:
            gym.register(
                id=task.env_id,
                entry_point=task.entry_point,
                max_episode_steps=task.max_episode_steps,
                kwargs=dict(task.kwargs),
            )
