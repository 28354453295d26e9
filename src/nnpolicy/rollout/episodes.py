"""Running many episodes together: the loop shared by training, evaluation and both policies.

Every episode owns its random generators, derived from (seed, phase, iteration, number), so the
result of an episode depends on neither the batch it ran in nor anything that ran before; this
is also what makes a resumed run equal an uninterrupted one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from nnpolicy.errors import NNPolicyError

TRAIN, EVALUATE, EVALUATE_SAVED = 0, 1, 2


@dataclass(frozen=True)
class EpisodePlan:
    """What is drawn for one episode before it starts."""

    reset_seed: int
    noise: np.ndarray
    """(horizon, action_size) exploration noise, zeros when evaluating."""
    random_actions: np.ndarray
    """(horizon, action_size) uniform actions, used while the buffer is empty."""


@dataclass
class Episode:
    """One finished episode."""

    observations: np.ndarray
    """(L, obs): the observation each action answered."""
    actions: np.ndarray
    """(L, act): the executed actions (clipped to the action space)."""
    rewards: np.ndarray
    """(L,)."""
    reached_success: bool
    """Whether ``info["is_success"]`` held on any step."""

    @property
    def total_return(self) -> float:
        """Sum of rewards."""
        return float(self.rewards.sum())

    @property
    def action_norm(self) -> float:
        """Mean Euclidean norm of the executed actions."""
        return float(np.linalg.norm(self.actions, axis=1).mean())


class Retriever(Protocol):
    """What a policy does at the start of a batch of episodes and at every step."""

    def begin(self, first_observations: np.ndarray) -> Any:
        """Per-batch retrieval state for episodes starting from ``first_observations`` (b, obs)."""
        ...

    def act(self, state: Any, observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        """Actions (len(rows), act) for the episodes ``rows`` of the batch at ``step``."""
        ...


def plan_episode(
    seed: int,
    phase: int,
    iteration: int,
    number: int,
    *,
    steps: int,
    action_space: gym.spaces.Box,
    noise_fn: Any,
) -> EpisodePlan:
    """Draw an episode's reset seed, noise and random actions from its own generators."""
    reset_ss, noise_ss, random_ss = np.random.SeedSequence([seed, phase, iteration, number]).spawn(
        3
    )
    reset_seed = int(np.random.default_rng(reset_ss).integers(2**31 - 1))
    size = action_space.shape[0]
    noise = noise_fn(np.random.default_rng(noise_ss), steps, size)
    random_actions = np.random.default_rng(random_ss).uniform(
        action_space.low, action_space.high, size=(steps, size)
    )
    return EpisodePlan(reset_seed, noise, random_actions)


def run_batch(
    envs: Sequence[gym.Env[np.ndarray, np.ndarray]],
    plans: Sequence[EpisodePlan],
    retriever: Retriever | None,
) -> list[Episode]:
    """Run ``len(plans)`` episodes side by side, one env each, asking one batched query a step.

    ``retriever`` None means an empty buffer: each episode takes its uniform random actions.
    """
    count = len(plans)
    space = envs[0].action_space
    assert isinstance(space, gym.spaces.Box)
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    horizon = len(plans[0].noise)
    observations = np.stack([envs[i].reset(seed=plans[i].reset_seed)[0] for i in range(count)])
    _check_finite(observations, 0)
    noise = np.stack([plan.noise for plan in plans])
    random_actions = np.stack([plan.random_actions for plan in plans])
    state = retriever.begin(observations) if retriever is not None else None
    trace_obs = np.zeros((count, horizon, observations.shape[1]))
    trace_act = np.zeros((count, horizon, len(low)))
    trace_rew = np.zeros((count, horizon))
    lengths = np.zeros(count, dtype=np.int64)
    success = np.zeros(count, dtype=bool)
    alive = np.arange(count)
    for step in range(horizon):
        if retriever is None:
            actions = random_actions[alive, step]
        else:
            actions = retriever.act(state, observations[alive], step, alive) + noise[alive, step]
        actions = np.clip(actions, low, high)
        still_alive = []
        for row, env_index in enumerate(alive):
            trace_obs[env_index, step] = observations[env_index]
            trace_act[env_index, step] = actions[row]
            observation, reward, terminated, truncated, info = envs[int(env_index)].step(
                actions[row]
            )
            observations[env_index] = observation
            trace_rew[env_index, step] = reward
            lengths[env_index] = step + 1
            success[env_index] |= bool(info.get("is_success", False))
            if not (terminated or truncated):
                still_alive.append(env_index)
        _check_finite(observations[alive], step + 1)
        alive = np.array(still_alive, dtype=np.int64)
        if len(alive) == 0:
            break
    return [
        Episode(
            trace_obs[i, : lengths[i]],
            trace_act[i, : lengths[i]],
            trace_rew[i, : lengths[i]],
            bool(success[i]),
        )
        for i in range(count)
    ]


def _check_finite(observations: np.ndarray, step: int) -> None:
    if not np.all(np.isfinite(observations)):
        raise NNPolicyError(
            f"the environment returned a NaN or infinite observation at step {step}; "
            "NN retrieval needs finite observations"
        )
