"""Task suites that register their Gymnasium ids only when imported: loaded when an id asks.

The DeepMind Control Suite reaches Gymnasium through Shimmy (``pip install 'nnpolicy[dmc]'``),
whose import registers the ``dm_control/...`` ids (``dm_control/cartpole-swingup_sparse-v0``).
Importing it costs about a second and pulls dm_control's renderer, so ``prepare`` imports it
for those ids only, and only once. Its tasks end after their own time limit (1,000 steps) with
no ``max_episode_steps`` in their Gymnasium spec; ``own_time_limit`` reads that limit, so that a
policy knows its horizon. Their random state is a legacy ``RandomState``, so sticky actions draw
from a generator of their own (``OwnRandomStickyAction``).
"""

from __future__ import annotations

import os
import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import StickyAction

from nnpolicy.errors import NNPolicyError

DM_CONTROL = "dm_control/"
"""The prefix of the DeepMind Control Suite's ids."""


def prepare(env_id: str) -> None:
    """Register the suite that ``env_id`` belongs to, if it is one that registers on import."""
    if not env_id.startswith(DM_CONTROL) or env_id in gym.registry:
        return
    # dm_control picks its OpenGL back end when imported; with no display, its default (GLFW)
    # warns on stderr, and EGL draws off screen (a value the user set stands)
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import shimmy  # noqa: F401  registers the dm_control/ ids
        from shimmy.dm_control_compatibility import DmControlCompatibilityV0  # noqa: F401
    except ImportError:
        raise NNPolicyError(
            f"{env_id!r} is a DeepMind Control Suite task, which needs dm-control and shimmy: "
            "pip install 'nnpolicy[dmc]'"
        ) from None


def own_time_limit(env: gym.Env[Any, Any]) -> int | None:
    """The step limit an environment enforces itself (a DeepMind Control task's), or None."""
    inner = getattr(env.unwrapped, "_env", None)  # Shimmy keeps the dm_control environment here
    limit = getattr(inner, "_step_limit", None)
    if isinstance(limit, int | float) and 0 < limit < float("inf"):
        return int(limit)
    return None


def is_dm_control(env_id: str) -> bool:
    """Whether ``env_id`` names a DeepMind Control Suite task."""
    return env_id.startswith(DM_CONTROL)


class OwnRandomStickyAction(StickyAction):
    """Gymnasium's ``StickyAction`` drawing from a generator of its own, seeded at each reset.

    ``StickyAction`` draws from the environment's ``np_random``, which Shimmy's DeepMind Control
    environments replace by a legacy ``RandomState`` (the suite's own, which lacks
    ``integers``). This one keeps a ``numpy.random.Generator`` of its own, made from the seed of
    each seeded reset (as Gymnasium seeds an environment's), and leaves the suite's alone.
    """

    def __init__(self, env: gym.Env[Any, Any], repeat_action_probability: float):
        super().__init__(env, repeat_action_probability=repeat_action_probability)
        self._own_random = np.random.default_rng()

    @property  # type: ignore[override]
    def np_random(self) -> np.random.Generator:
        """The wrapper's own generator."""
        return self._own_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._own_random = value

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the environment, and the wrapper's generator when a seed is given."""
        if seed is not None:
            self._own_random = np.random.default_rng(seed)
        return super().reset(seed=seed, options=options)
