"""Sparse (and dense) Reacher and Half-Cheetah on Gymnasium's own MuJoCo models.

The dynamics, observations and resets are Gymnasium's ``Reacher-v5`` and ``HalfCheetah-v5``
unchanged; only the reward differs. Both models already have control ranges of [-1, 1], so the
normalised action of rllab's ``NormalizedEnv`` is the physical one here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
from gymnasium.envs.mujoco.reacher_v5 import ReacherEnv

from nnpolicy.envs.actions import checked_action
from nnpolicy.envs.mujoco_hooks import offscreen_gl, route_warnings

route_warnings()  # before the first model compiles: no MUJOCO_LOG.TXT, no deprecation noise

REACHER_SUCCESS_DISTANCE = 0.04
HALF_CHEETAH_SUCCESS_X = 5.0
TRACKING_CAMERA = "track"
"""The camera of Gymnasium's MuJoCo models that follows the body (``mode="trackcom"``)."""


def _with_sparse_reward(
    step: tuple[Any, ...], success: bool | np.bool_, sparse: bool
) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
    """Gymnasium's step with the success in ``info`` and, when ``sparse``, as the reward."""
    observation, dense_reward, terminated, truncated, info = step
    info.update(is_success=bool(success), dense_reward=dense_reward)
    reward = float(success) if sparse else float(dense_reward)
    return observation, reward, terminated, truncated, info


class SparseReacherEnv(ReacherEnv):
    """## Description
    Gymnasium's two-link Reacher with the paper's sparse reward.

    ## Action space
    ``Box(-1, 1, (2,))``: torques on the two joints (the model's control range).

    ## Observation space
    10 numbers, as ``Reacher-v5``: cos and sin of both joint angles, the target's x and y, both
    joint velocities, and the x and y of fingertip minus target. The paper's older Gym Reacher had
    11 (the always-zero z of that vector).

    ## Rewards
    ``sparse=True`` (default): 1.0 on a step that ends with the fingertip within 0.04 of the target,
    else 0.0. ``sparse=False``: Gymnasium's dense reward (minus distance, minus the control
    penalty).
    ``info`` carries ``distance``, ``is_success`` and Gymnasium's reward terms either way; the
    ``info`` of ``reset`` carries ``distance`` and ``is_success`` of the start state.

    ## Starting state
    Gymnasium's: joint angles and velocities jittered, target uniform in a disc of radius 0.2 (a
    start can already be within 0.04 of the target: ``reset``'s ``info["is_success"]`` says so).

    ## Episode end
    Never terminated; truncated at 50 steps by registration.

    ## Arguments
    ``sparse`` plus every argument of ``ReacherEnv``.
    """

    def __init__(self, sparse: bool = True, **kwargs: Any) -> None:
        offscreen_gl(kwargs.get("render_mode"))
        super().__init__(**kwargs)
        self.sparse = sparse

    def fingertip_distance(self) -> float:
        """Distance from the fingertip to the target, in metres."""
        vec = self.get_body_com("fingertip") - self.get_body_com("target")
        return float(np.linalg.norm(vec))

    def _get_reset_info(self) -> dict[str, Any]:
        """The start state's ``distance`` and ``is_success``, as ``step`` reports them."""
        distance = self.fingertip_distance()
        return {"distance": distance, "is_success": distance <= REACHER_SUCCESS_DISTANCE}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """Advance one step; see the class docstring for the reward."""
        step = super().step(checked_action(action, self.action_space))
        distance = self.fingertip_distance()
        step[4]["distance"] = distance
        return _with_sparse_reward(step, distance <= REACHER_SUCCESS_DISTANCE, self.sparse)

    def batch_outcomes(
        self,
        qpos: np.ndarray,
        qvel: np.ndarray,
        xpos: np.ndarray,
        action: np.ndarray,
        previous_qpos: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observations, rewards and successes of n steps from simulator arrays.

        The batched simulators use it; it computes what ``step`` computes, bit for bit
        (``xpos`` is MuJoCo's body positions as left by the step's last substep).
        """
        fingertip, target = self.model.body("fingertip").id, self.model.body("target").id
        vec = xpos[:, fingertip] - xpos[:, target]
        theta = qpos[:, :2]
        observation = np.concatenate(
            [np.cos(theta), np.sin(theta), qpos[:, 2:], qvel[:, :2], vec[:, :2]], axis=1
        )
        # np.linalg.norm of one vector rounds differently from the axis= form; match step's.
        distance = np.array([np.linalg.norm(v) for v in vec])
        success = distance <= REACHER_SUCCESS_DISTANCE
        if self.sparse:
            return observation, success.astype(np.float64), success
        reward_dist = -distance * self._reward_dist_weight
        reward_ctrl = -np.square(action).sum(axis=1) * self._reward_control_weight
        return observation, reward_dist + reward_ctrl, success


class SparseHalfCheetahEnv(HalfCheetahEnv):
    """## Description
    Gymnasium's Half-Cheetah with the paper's sparse reward: reach x >= 5.

    ## Action space
    ``Box(-1, 1, (6,))``: torques on the six joints (the model's control range).

    ## Observation space
    17 numbers, as ``HalfCheetah-v5`` (positions without the root x, then all velocities).

    ## Rewards
    ``sparse=True`` (default): 1.0 on a step that ends with the torso's x >= 5.0, else 0.0. The
    torso's x is read from the root slide joint ``rootx`` (``qpos[0]``), which is the torso body's
    origin; VIME read the torso's centre of mass, which differs from it by millimetres.
    ``sparse=False``: Gymnasium's dense reward (forward velocity minus the control penalty).
    ``info`` carries ``is_success`` either way, ``reset``'s too (with Gymnasium's
    ``x_position``).

    ## Starting state
    Gymnasium's: positions jittered by U(-0.1, 0.1), velocities by 0.1 N(0, 1).

    ## Episode end
    Never terminated; truncated at 1000 steps by registration (VIME used 500: pass
    ``max_episode_steps=500`` to ``gymnasium.make``).

    ## Rendering
    Frames come from the model's ``track`` camera, which follows the cheetah's centre of mass
    (Gymnasium's default is a free camera that stays where the cheetah started); pass
    ``camera_name`` or ``camera_id`` to choose another.

    ## Arguments
    ``sparse`` plus every argument of ``HalfCheetahEnv``.
    """

    def __init__(self, sparse: bool = True, **kwargs: Any) -> None:
        offscreen_gl(kwargs.get("render_mode"))
        if kwargs.get("camera_name") is None and kwargs.get("camera_id") is None:
            kwargs["camera_name"] = TRACKING_CAMERA
        super().__init__(**kwargs)
        self.sparse = sparse

    def _get_reset_info(self) -> dict[str, Any]:
        """Gymnasium's ``x_position`` and the start state's ``is_success``."""
        info: dict[str, Any] = super()._get_reset_info()
        info["is_success"] = bool(self.data.qpos[0] >= HALF_CHEETAH_SUCCESS_X)
        return info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """Advance one step; see the class docstring for the reward."""
        step = super().step(checked_action(action, self.action_space))
        return _with_sparse_reward(step, self.data.qpos[0] >= HALF_CHEETAH_SUCCESS_X, self.sparse)

    def batch_outcomes(
        self,
        qpos: np.ndarray,
        qvel: np.ndarray,
        xpos: np.ndarray,
        action: np.ndarray,
        previous_qpos: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observations, rewards and successes of n steps from simulator arrays.

        The batched simulators use it; it computes what ``step`` computes, bit for bit.
        """
        skip = 1 if self._exclude_current_positions_from_observation else 0
        observation = np.concatenate([qpos[:, skip:], qvel], axis=1)
        success = qpos[:, 0] >= HALF_CHEETAH_SUCCESS_X
        if self.sparse:
            return observation, success.astype(np.float64), success
        x_velocity = (qpos[:, 0] - previous_qpos[:, 0]) / self.dt
        forward_reward = self._forward_reward_weight * x_velocity
        ctrl_cost = self._ctrl_cost_weight * np.sum(np.square(action), axis=1)
        return observation, forward_reward - ctrl_cost, success
