"""Running many episodes together: the loop shared by training, evaluation and both policies.

Every episode owns its random generators, derived from (seed, phase, iteration, number), so the
result of an episode depends on neither the batch it ran in nor anything that ran before; this
is also what makes a resumed run equal an uninterrupted one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.rollout.simulators import BatchSimulator

TRAIN, EVALUATE, EVALUATE_SAVED = 0, 1, 2


@dataclass(frozen=True)
class EpisodePlan:
    """What is drawn for one episode before it starts."""

    reset_seed: int
    noise: np.ndarray
    """(horizon, action_size) exploration noise, zeros when evaluating."""
    random_actions: np.ndarray
    """(horizon, action_size) uniform actions, used while the buffer is empty."""
    holds: np.ndarray | None = None
    """The lengths of the exploration holds over the horizon, None when nothing is held."""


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

    open_loop: bool
    """True when ``begin`` returns the whole action sequences (b, horizon, act) (NN-1)."""

    def begin(self, first_observations: np.ndarray) -> Any:
        """Per-batch retrieval state for episodes starting from ``first_observations`` (b, obs)."""
        ...

    def act(self, state: Any, observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        """Actions (len(rows), act) for the episodes ``rows`` of the batch at ``step``."""
        ...


def _generators(
    seed: int, phase: int, iteration: int, number: int
) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """An episode's own generators: for its reset seed, its noise and its random actions."""
    children = np.random.SeedSequence([seed, phase, iteration, number]).spawn(3)
    return tuple(np.random.default_rng(child) for child in children)  # type: ignore[return-value]


def _generator(
    seed: int, phase: int, iteration: int, number: int, which: int
) -> np.random.Generator:
    """An episode's generator number ``which`` (0-based), the same however many are spawned.

    The first four are the reset, noise, random-action and hold generators; the fifth decides
    whether an exploring episode returns to the archive, the sixth whether it explores with
    the noise alone (``empty_buffer_share``). Each is its own, so none changes another's draws.
    """
    child = np.random.SeedSequence([seed, phase, iteration, number]).spawn(which + 1)[which]
    return np.random.default_rng(child)


def _hold_generator(seed: int, phase: int, iteration: int, number: int) -> np.random.Generator:
    """An episode's fourth generator, for its exploration holds (the first three unchanged)."""
    return _generator(seed, phase, iteration, number, 3)


def episode_draw(seed: int, phase: int, iteration: int, number: int, which: int) -> float:
    """A draw uniform on [0, 1) from an episode's generator number ``which`` (see
    ``_generator``).
    """
    return float(_generator(seed, phase, iteration, number, which).random())


def reset_seed(seed: int, phase: int, iteration: int, number: int) -> int:
    """The seed an episode resets its environment with (what ``plan_episode`` draws)."""
    return int(_generators(seed, phase, iteration, number)[0].integers(2**31 - 1))


def plan_episode(
    seed: int,
    phase: int,
    iteration: int,
    number: int,
    *,
    steps: int,
    action_space: gym.spaces.Box,
    noise_fn: Any,
    hold: tuple[int, int] | None = None,
) -> EpisodePlan:
    """Draw an episode's reset seed, noise and random actions from its own generators.

    ``hold`` (shortest, longest), when given, holds each random action and each noise value
    for a number of steps drawn uniformly from shortest..longest for every hold, from a fourth
    generator of the episode's own (``hold_schedule``): the held value is the one drawn
    for the hold's first step. The episode's other draws are the same with or without it.
    """
    reset_rng, noise_rng, random_rng = _generators(seed, phase, iteration, number)
    size = action_space.shape[0]
    noise = noise_fn(noise_rng, steps, size)
    random_actions = random_rng.uniform(action_space.low, action_space.high, size=(steps, size))
    holds = None
    if hold is not None and hold[1] > 1:
        holds = hold_schedule(_hold_generator(seed, phase, iteration, number), steps, *hold)
        noise, random_actions = held(noise, holds), held(random_actions, holds)
    return EpisodePlan(int(reset_rng.integers(2**31 - 1)), noise, random_actions, holds)


def hold_schedule(rng: np.random.Generator, steps: int, shortest: int, longest: int) -> np.ndarray:
    """Lengths of the holds that cover ``steps`` steps, each uniform on shortest..longest.

    As many lengths are drawn as the shortest holds would need (ceil(steps / shortest)), so the
    draws do not depend on their values; the lengths are then cut where they pass ``steps``
    (the last one shortened to fit).
    """
    lengths = rng.integers(shortest, longest + 1, size=-(-steps // shortest))
    ends = np.cumsum(lengths)
    used = int(np.searchsorted(ends, steps)) + 1
    lengths = lengths[:used].copy()
    lengths[-1] -= int(ends[used - 1]) - steps
    return lengths


def held(sequence: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``sequence`` (steps, ...) with each hold's first value repeated over the hold."""
    firsts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return sequence[np.repeat(firsts, lengths)]


def noise_alone(plan: EpisodePlan, action_space: gym.spaces.Box) -> EpisodePlan:
    """``plan`` with its random actions replaced by the centre action plus its noise, clipped.

    What an exploring episode takes while the buffer is empty under ``empty_buffer`` noise
    (and what the exploration table measures for the noise processes): the plan's own noise
    (held as the plan holds it) around the centre of the action space, clipped to the space.
    The plan's noise is set to zero, as it is already in the actions.
    """
    low = action_space.low.astype(np.float64)
    high = action_space.high.astype(np.float64)
    actions = np.clip((low + high) / 2.0 + plan.noise, low, high)
    return replace(plan, noise=np.zeros_like(plan.noise), random_actions=actions)


def run_batch(
    simulator: BatchSimulator,
    plans: Sequence[EpisodePlan],
    retriever: Retriever | None,
    action_space: gym.spaces.Box,
) -> list[Episode]:
    """Run ``len(plans)`` episodes side by side, asking one batched query a step.

    ``retriever`` None means an empty buffer: each episode takes its uniform random actions.
    Fixed action sequences (those, or an open-loop retriever's) go to the simulator's
    ``open_loop`` when it has one.
    """
    low, high = action_space.low.astype(np.float64), action_space.high.astype(np.float64)
    horizon = len(plans[0].noise)
    first = simulator.reset([plan.reset_seed for plan in plans])
    _check_finite(first, 0)
    noise = np.stack([plan.noise for plan in plans])
    if retriever is None:
        fixed: np.ndarray | None = np.stack([plan.random_actions for plan in plans])
    elif retriever.open_loop:
        fixed = np.clip(retriever.begin(first) + noise, low, high)
    else:
        fixed = None
    if fixed is not None:
        replayed = simulator.open_loop(fixed)
        if replayed is not None:
            observations, rewards, lengths, success = replayed
            _check_finite(observations, 1)
            return _split(observations, fixed, rewards, lengths, success)
        return _closed_loop(
            simulator, first, lambda obs, step, rows: fixed[rows, step], low, high, horizon
        )
    state = retriever.begin(first)  # type: ignore[union-attr]

    def retrieve(observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        assert retriever is not None
        return retriever.act(state, observations, step, rows) + noise[rows, step]

    return _closed_loop(simulator, first, retrieve, low, high, horizon)


def _closed_loop(
    simulator: BatchSimulator,
    first: np.ndarray,
    choose: Callable[[np.ndarray, int, np.ndarray], np.ndarray],
    low: np.ndarray,
    high: np.ndarray,
    horizon: int,
) -> list[Episode]:
    count = len(first)
    trace_obs = np.zeros((count, horizon, first.shape[1]))
    trace_act = np.zeros((count, horizon, len(low)))
    trace_rew = np.zeros((count, horizon))
    lengths = np.zeros(count, dtype=np.int64)
    success = np.zeros(count, dtype=bool)
    observations = first.copy()
    alive = np.arange(count)
    for step in range(horizon):
        actions = np.clip(choose(observations[alive], step, alive), low, high)
        trace_obs[alive, step] = observations[alive]
        trace_act[alive, step] = actions
        new_obs, rewards, ended, held = simulator.step(alive, actions)
        _check_finite(new_obs, step + 1)
        observations[alive] = new_obs
        trace_rew[alive, step] = rewards
        success[alive] |= held
        lengths[alive] = step + 1
        alive = alive[~ended]
        if len(alive) == 0:
            break
    return _split(trace_obs, trace_act, trace_rew, lengths, success)


def _split(
    observations: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    lengths: np.ndarray,
    success: np.ndarray,
) -> list[Episode]:
    """Cut (b, horizon, ...) traces into episodes of their own lengths."""
    return [
        Episode(observations[i, :n], actions[i, :n], rewards[i, :n], bool(success[i]))
        for i, n in enumerate(lengths)
    ]


def _check_finite(observations: np.ndarray, step: int) -> None:
    if not np.all(np.isfinite(observations)):
        raise NNPolicyError(
            f"the environment returned a NaN or infinite observation at step {step}; "
            "NN retrieval needs finite observations"
        )
