"""MuJoCo's own batched simulation (``mujoco.batch``) for the MuJoCo tasks.

Episodes start exactly as Gymnasium starts them (each is reset through its Gymnasium env, whose
state is then copied in), and every step runs the same ``mj_step`` calls on the same model, so
observations and rewards equal those of the step-by-step Gymnasium path bit for bit. Fixed
action sequences (NN-1, or random actions while the buffer is empty) are replayed open loop
in C by ``Batch.rollout``; NN-2 steps closed loop with one call per environment step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit
from mujoco.batch import Batch

from nnpolicy import threads
from nnpolicy.envs.mujoco_tasks import SparseHalfCheetahEnv, SparseReacherEnv

SUPPORTED = (SparseReacherEnv, SparseHalfCheetahEnv)
PLAIN_WRAPPERS = (TimeLimit, OrderEnforcing, PassiveEnvChecker)
STATE_FIELDS = ("qpos", "qvel", "act", "qacc_warmstart")


def supports(env: gym.Env[Any, Any]) -> bool:
    """Whether ``env`` is one of the MuJoCo tasks with no wrapper that changes its steps."""
    while isinstance(env, gym.Wrapper):
        if not isinstance(env, PLAIN_WRAPPERS):
            return False
        env = env.env
    return isinstance(env, SUPPORTED)


class MujocoBatch:
    """Up to ``len(envs)`` episodes of one MuJoCo task in a ``mujoco.batch.Batch``."""

    releases_lock: ClassVar[bool] = True  # mujoco.batch steps in C++ without Python's lock

    def __init__(self, envs: Sequence[gym.Env[np.ndarray, np.ndarray]], nthread: int | None = None):
        self.envs = list(envs)
        self.task: Any = cast(Any, self.envs[0].unwrapped)
        self.frame_skip = int(self.task.frame_skip)
        if nthread is None:
            nthread = threads.share()
        count = max(1, min(len(self.envs), nthread))
        self.batch = Batch(self.task.model, nsim=len(self.envs), nthread=count, persistent=True)
        self._state = {name: self.batch.bind(name) for name in (*STATE_FIELDS, "time", "ctrl")}
        self._first = np.zeros((0, 0))

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Reset through Gymnasium, then copy each start state into the batch."""
        first = []
        for row, (env, seed) in enumerate(zip(self.envs, seeds, strict=False)):
            first.append(env.reset(seed=seed)[0])
            data = env.unwrapped.data  # type: ignore[attr-defined]
            for name in STATE_FIELDS:
                self._state[name][row] = getattr(data, name)
            self._state["time"][row] = data.time
        self._first = np.stack(first)
        return self._first.copy()

    def _outcomes(
        self,
        qpos: np.ndarray,
        qvel: np.ndarray,
        xpos: np.ndarray,
        actions: np.ndarray,
        previous_qpos: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        outcome: tuple[np.ndarray, np.ndarray, np.ndarray] = self.task.batch_outcomes(
            qpos, qvel, xpos, actions, previous_qpos
        )
        return outcome

    def step(
        self, rows: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One environment step (``frame_skip`` substeps) of the episodes ``rows``."""
        previous_qpos = self._state["qpos"][rows].copy()
        self._state["ctrl"][rows] = actions
        self.batch.step(ids=rows, nstep=self.frame_skip)
        xpos = self.batch.bind("xpos")[rows]
        observation, reward, success = self._outcomes(
            self._state["qpos"][rows], self._state["qvel"][rows], xpos, actions, previous_qpos
        )
        return observation, reward, np.zeros(len(rows), dtype=bool), success

    def open_loop(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Replay ``actions`` (b, T, act) in one ``Batch.rollout`` call."""
        count, steps, size = actions.shape
        rows = np.arange(count)
        start_qpos = self._state["qpos"][rows].copy()
        control = np.repeat(actions, self.frame_skip, axis=1)
        records = self.batch.rollout(
            steps * self.frame_skip,
            control=control,
            control_spec=mujoco.mjtState.mjSTATE_CTRL,
            record=("qpos", "qvel", "xpos"),
            ids=rows,
        )
        last = slice(self.frame_skip - 1, None, self.frame_skip)  # each env step's last substep
        qpos, qvel, xpos = (records[name][:, last] for name in ("qpos", "qvel", "xpos"))
        previous = np.concatenate([start_qpos[:, None], qpos[:, :-1]], axis=1)
        flat = count * steps
        observation, reward, success = self._outcomes(
            qpos.reshape(flat, -1),
            qvel.reshape(flat, -1),
            xpos.reshape(flat, *xpos.shape[2:]),
            actions.reshape(flat, size),
            previous.reshape(flat, -1),
        )
        observations = np.concatenate(
            [self._first[:count, None], observation.reshape(count, steps, -1)[:, :-1]], axis=1
        )
        return (  # type: ignore[return-value]
            observations,
            reward.reshape(count, steps),
            np.full(count, steps),
            success.reshape(count, steps).any(axis=1),
        )
