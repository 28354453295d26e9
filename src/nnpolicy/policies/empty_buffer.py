"""Exploring with the noise process alone while the buffer is empty (``EmptyBufferNoise``).

The paper explores with uniform random actions until the first success is stored. Where that
never finds one (Sparse Mountain Car), the noise process alone, around the centre of the
action space and at its own sigma and time step, can: a slow OU process at full range pumps
the car where independent uniform actions cancel out. A share of the episodes can keep the
paper's uniform actions (``share``, drawn from a sixth generator of each episode's own).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from nnpolicy.policies.exploring import BatchPlan, episode_plan, noise_fn
from nnpolicy.rollout.episodes import episode_draw, noise_alone

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy


def share_draw(seed: int, phase: int, iteration: int, number: int) -> float:
    """An episode's draw of whether it explores with the noise alone (below the share), from a
    sixth generator of its own.
    """
    return episode_draw(seed, phase, iteration, number, 5)


def explore_with_noise_alone(
    policy: NNPolicy, batch: BatchPlan, phase: int, iteration: int
) -> BatchPlan:
    """While the buffer is empty, the batch's chosen episodes take the noise alone."""
    settings = policy.config.exploring.empty_buffer
    if batch.runner is not None or not batch.explore or settings is None:
        return batch
    seed, share = policy.config.seed, settings.share
    noise = noise_fn(policy, True, empty=True)
    plans = [
        noise_alone(episode_plan(policy, phase, iteration, n, noise, True), policy.action_space)
        if share >= 1.0 or share_draw(seed, phase, iteration, n) < share
        else plan
        for n, plan in zip(batch.numbers, batch.plans, strict=True)
    ]
    return replace(batch, plans=plans)
