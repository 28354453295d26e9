"""How a batch of episodes explores, as the paper has it: the retrieved action plus noise.

Each episode draws its reset seed, its noise and its random actions from its own generators
(``rollout.episodes.plan_episode``). While the buffer is empty the batch takes its uniform
random actions; otherwise the policy retrieves and the noise is added. Evaluation draws no
noise. The noise process is the paper's Ornstein-Uhlenbeck process unless the exploration
group names another kind (``policies.noise``), and ``Exploration``'s holds apply here too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from nnpolicy.policies.noise import episode_noise
from nnpolicy.rollout.episodes import EpisodePlan, Retriever, plan_episode

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy


@dataclass(frozen=True)
class BatchPlan:
    """What a batch of episodes will do, decided before it starts."""

    numbers: range
    """The episodes' numbers within their phase and iteration (they seed each episode)."""
    plans: list[EpisodePlan]
    runner: Retriever | None
    """Who chooses the actions: the policy, another retriever, or None for the plans' random
    actions."""
    from_buffer: bool
    """Whether the policy retrieves from its buffer (False while the buffer is empty)."""
    explore: bool


def noise_fn(
    policy: NNPolicy, explore: bool, empty: bool = False
) -> Callable[[np.random.Generator, int, int], np.ndarray]:
    """The exploration noise of the policy's config while exploring, else none.

    ``empty``: the noise of an exploring episode while the buffer is empty under the
    empty-buffer option (at its sigma and OU time step where they are set).
    """
    c, e = policy.config, policy.config.exploring
    kind = e.noise if explore else "none"
    sigma, dt = c.noise_sigma, c.ou_dt
    if empty and e.empty_buffer is not None:
        sigma = sigma if e.empty_buffer.sigma is None else e.empty_buffer.sigma
        dt = dt if e.empty_buffer.ou_dt is None else e.empty_buffer.ou_dt
    return partial(episode_noise, kind, sigma=sigma, theta=c.ou_theta, dt=dt, beta=e.noise_beta)


def hold_of(policy: NNPolicy, explore: bool) -> tuple[int, int] | None:
    """The shortest and longest hold of an exploration action (None when evaluating)."""
    e = policy.config.exploring
    return (e.repeat_min, e.repeat_max) if explore else None


def episode_plan(
    policy: NNPolicy,
    phase: int,
    iteration: int,
    number: int,
    noise: Callable[[np.random.Generator, int, int], np.ndarray],
    explore: bool,
) -> EpisodePlan:
    """One episode's plan under ``noise``."""
    return plan_episode(
        policy.config.seed,
        phase,
        iteration,
        number,
        steps=policy.horizon,
        action_space=policy.action_space,
        noise_fn=noise,
        hold=hold_of(policy, explore),
    )


def paper_plans(
    policy: NNPolicy, numbers: range, phase: int, iteration: int, explore: bool
) -> BatchPlan:
    """The paper's batch: retrieve and add noise, or uniform random actions while empty."""
    noise = noise_fn(policy, explore)
    plans = [episode_plan(policy, phase, iteration, n, noise, explore) for n in numbers]
    from_buffer = len(policy.index) > 0
    return BatchPlan(numbers, plans, policy if from_buffer else None, from_buffer, explore)
