"""Building the environments a policy runs on, with the checks a user deserves."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FlattenObservation, StickyAction, TimeLimit

import nnpolicy.envs  # noqa: F401  registers the nnpolicy/ tasks
from nnpolicy.envs import ActionRepeat, suites
from nnpolicy.errors import NNPolicyError
from nnpolicy.rollout.simulators import BatchSimulator, GymnasiumBatch
from nnpolicy.validation import PROBABILITY, check_value

if TYPE_CHECKING:
    from nnpolicy.rollout.mujoco_batch import MujocoBatch


def make_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    *,
    action_repeat: int = 1,
    max_episode_steps: int | None = None,
    sticky: float = 0.0,
) -> gym.Env[np.ndarray, np.ndarray]:
    """``gymnasium.make(env_id)`` with the protocol's wrappers, or a clear error.

    A ``Dict`` (or ``Tuple``) observation space is flattened into one vector by Gymnasium's
    ``FlattenObservation`` (so a goal-conditioned task's desired goal is part of every
    observation, and of every retrieval key). A ``dm_control/...`` id imports the DeepMind
    Control Suite's bindings first (``nnpolicy.envs.suites``), and gets a ``TimeLimit`` at the
    task's own step limit when none is asked. Sticky actions (Gymnasium's ``StickyAction``:
    with probability ``sticky`` the previous action is issued again) wrap the action repeat, so
    one sticky decision covers a whole repeat.
    """
    kwargs = dict(env_kwargs or {})
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    suites.prepare(env_id)
    try:
        env = gym.make(env_id, **kwargs)
    except gym.error.Error as error:
        raise NNPolicyError(
            f"cannot make environment {env_id!r}: {error} "
            "(`nnpolicy envs` lists the built-in tasks)"
        ) from None
    except Exception as error:  # an env's constructor may raise anything for bad arguments
        raise NNPolicyError(
            f"cannot make environment {env_id!r} with {kwargs}: {type(error).__name__}: {error}"
        ) from None
    if isinstance(env.observation_space, spaces.Dict | spaces.Tuple):
        env = FlattenObservation(env)
    check_spaces(env, env_id)
    own_limit = suites.own_time_limit(env)
    if own_limit is not None and (env.spec is None or env.spec.max_episode_steps is None):
        env = TimeLimit(env, own_limit)
    if env.spec is None or env.spec.max_episode_steps is None:
        raise NNPolicyError(
            f"environment {env_id!r} has no time limit; pass max_episode_steps so episodes end"
        )
    if action_repeat > 1:
        env = ActionRepeat(env, action_repeat)
    check_value(sticky, PROBABILITY, "sticky probability")
    if sticky > 0.0 and suites.is_dm_control(env_id):
        env = suites.OwnRandomStickyAction(env, repeat_action_probability=sticky)
    elif sticky > 0.0:
        env = StickyAction(env, repeat_action_probability=sticky)
    return env


def check_spaces(env: gym.Env[Any, Any], env_id: str) -> None:
    """Refuse what an NN policy cannot drive: non-Box actions or observations."""
    if not isinstance(env.action_space, spaces.Box):
        raise NNPolicyError(
            f"environment {env_id!r} has a {type(env.action_space).__name__} action space; "
            "NN policies need a continuous (Box) action space"
        )
    if not isinstance(env.observation_space, spaces.Box) or len(env.observation_space.shape) != 1:
        raise NNPolicyError(
            f"environment {env_id!r} must have a flat Box observation space, "
            f"got {env.observation_space}"
        )
    if not np.all(np.isfinite(env.action_space.low)) or not np.all(
        np.isfinite(env.action_space.high)
    ):
        raise NNPolicyError(f"environment {env_id!r} has an unbounded action space")


def check_success_info(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    *,
    max_episode_steps: int | None = None,
    steps: int = 10,
) -> None:
    """Refuse a task whose steps give no ``info["is_success"]`` (``NNConfig.success`` info).

    Runs the first ``steps`` steps of an episode (seed 0, the centre of the action space) on
    the environment without the protocol's action repeat, whose wrapper reports a success flag
    of its own, and looks for the key in every step's info.
    """
    env = make_env(env_id, env_kwargs, max_episode_steps=max_episode_steps)
    try:
        env.reset(seed=0)
        space: spaces.Box = env.action_space  # type: ignore[assignment]
        centre = ((space.low + space.high) / 2.0).astype(space.dtype)
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(centre)
            if "is_success" in info:
                return
            if terminated or truncated:
                break
    finally:
        env.close()
    raise NNPolicyError(
        f"environment {env_id!r} gives no info['is_success'] (looked at the first {steps} steps "
        "of an episode); judge success by return instead, with a threshold"
    )


def horizon(env: gym.Env[Any, Any], action_repeat: int) -> int:
    """Most decisions an episode can take."""
    assert env.spec is not None and env.spec.max_episode_steps is not None
    return -(-int(env.spec.max_episode_steps) // action_repeat)


SIMULATORS = ("auto", "gymnasium")


def simulator_class(
    env: gym.Env[np.ndarray, np.ndarray], kind: str = "auto"
) -> type[MujocoBatch] | type[GymnasiumBatch]:
    """The batch ``make_simulator`` makes of copies of ``env``: MuJoCo's own for the MuJoCo
    tasks under ``auto``, else Gymnasium's environments stepped in a loop.
    """
    if kind not in SIMULATORS:
        raise NNPolicyError(f"unknown simulator {kind!r}; choose one of {', '.join(SIMULATORS)}")
    from nnpolicy.rollout import mujoco_batch

    if kind == "auto" and mujoco_batch.supports(env):
        return mujoco_batch.MujocoBatch
    return GymnasiumBatch


def make_simulator(
    envs: Sequence[gym.Env[np.ndarray, np.ndarray]], kind: str = "auto"
) -> BatchSimulator:
    """A batch over ``envs`` (``simulator_class``).

    Both kinds give the same episodes bit for bit; the MuJoCo batch is faster.
    """
    return simulator_class(envs[0], kind)(envs)
