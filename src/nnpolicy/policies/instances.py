"""What a policy keeps of an environment instance: enough to make copies that run the same.

A policy runs fresh copies of its environment (one per episode of a batch), made from the
environment's id and arguments with the protocol's wrappers (``nnpolicy.rollout.make``). An
instance passed in is read, wrapper by wrapper, into those settings: its time limit and its
``ActionRepeat`` become the config's ``max_episode_steps`` and ``action_repeat``. A wrapper the
copies could not carry is refused, never dropped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from gymnasium.wrappers import (
    HumanRendering,
    OrderEnforcing,
    PassiveEnvChecker,
    RenderCollection,
    StickyAction,
    TimeLimit,
)

from nnpolicy.envs import ActionRepeat
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.config import NNConfig

NEUTRAL_WRAPPERS = (OrderEnforcing, PassiveEnvChecker, RenderCollection, HumanRendering)
"""Wrappers that ``gymnasium.make`` adds by itself and that change no episode (copies are made
without rendering)."""


@dataclass(frozen=True)
class InstanceSettings:
    """An environment instance as the settings that make copies of it."""

    env_id: str
    env_kwargs: dict[str, Any]
    """Arguments that differ from the registered ones (``render_mode`` left out)."""
    action_repeat: int
    """The product of its ``ActionRepeat`` wrappers (1 without one)."""
    max_episode_steps: int | None
    """Its time limit in environment steps, or None where it is the registered one."""


def instance_settings(env: gym.Env[Any, Any]) -> InstanceSettings:
    """Read ``env``'s id, arguments, time limit and action repeat, refusing other wrappers."""
    spec = env.spec
    if spec is None:
        raise NNPolicyError(
            "the environment has no registered spec; register it with gymnasium.register and "
            "pass its id, so that the policy can make copies for batched collection"
        )
    chain: list[gym.Wrapper[Any, Any, Any, Any]] = []
    layer: gym.Env[Any, Any] = env
    while isinstance(layer, gym.Wrapper):
        chain.append(layer)
        layer = layer.env
    repeat = 1
    limits = []
    for wrapper in reversed(chain):  # from the inside out
        if isinstance(wrapper, TimeLimit):
            # outside an action repeat, each of its steps is `repeat` environment steps
            limits.append(int(wrapper._max_episode_steps) * repeat)
        elif isinstance(wrapper, ActionRepeat):
            repeat *= wrapper.repeat
        elif not isinstance(wrapper, NEUTRAL_WRAPPERS):
            raise NNPolicyError(_refusal(wrapper))
    registered = gym.spec(spec.id)
    limit = min(limits) if limits else None
    defaults = registered.kwargs
    kwargs = {
        k: v
        for k, v in spec.kwargs.items()
        if defaults.get(k, object()) != v and k != "render_mode"
    }
    return InstanceSettings(
        env_id=spec.id,
        env_kwargs=kwargs,
        action_repeat=repeat,
        max_episode_steps=None if limit == registered.max_episode_steps else limit,
    )


def _refusal(wrapper: gym.Wrapper[Any, Any, Any, Any]) -> str:
    name = type(wrapper).__name__
    message = (
        f"the environment is wrapped in {name}, which the policy cannot carry into the copies "
        "of the environment it runs (it carries TimeLimit and nnpolicy.ActionRepeat); "
    )
    if isinstance(wrapper, StickyAction):
        return message + "sticky actions are a test condition: policy.evaluate(sticky=p)"
    return message + (
        "register an environment that does what it does (gymnasium.register, with "
        "additional_wrappers or in its class) and pass that id"
    )


def settings_from_instance(
    env: gym.Env[Any, Any], config: NNConfig, env_kwargs: dict[str, Any] | None = None
) -> tuple[str, dict[str, Any], NNConfig]:
    """The policy's env id, env arguments and config for the instance ``env``.

    The instance's time limit and action repeat enter the config; a config that asks for
    another one than the instance has is refused (one the instance leaves at its default is
    the config's to choose). ``env_kwargs`` override the instance's arguments.
    """
    settings = instance_settings(env)
    changes: dict[str, Any] = {}
    if settings.action_repeat > 1:
        if config.action_repeat not in (1, settings.action_repeat):
            raise NNPolicyError(
                f"the environment repeats each action {settings.action_repeat} times "
                f"(ActionRepeat) but the config asks for action_repeat={config.action_repeat}; "
                "set it in one place"
            )
        changes["action_repeat"] = settings.action_repeat
    if settings.max_episode_steps is not None:
        if config.max_episode_steps not in (None, settings.max_episode_steps):
            raise NNPolicyError(
                f"the environment's time limit is {settings.max_episode_steps} steps but the "
                f"config asks for max_episode_steps={config.max_episode_steps}; set it in one "
                "place"
            )
        changes["max_episode_steps"] = settings.max_episode_steps
    kwargs = {**settings.env_kwargs, **(env_kwargs or {})}
    return settings.env_id, kwargs, dataclasses.replace(config, **changes)
