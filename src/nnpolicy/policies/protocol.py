"""The paper's training protocol, apart from any one policy: iterations of collect, then evaluate.

One iteration runs ``train_episodes`` training episodes, or batches of them until ``train_steps``
environment steps are used (exploration noise on; the successful
ones, return >= tau, or the rising bar of ``threshold_rule`` top-k, or with ``success`` info those
whose ``info["is_success"]`` held, enter the buffer after each batch), then ``eval_episodes``
evaluation
episodes (noise off, buffer frozen), and reports one row of ``METRIC_COLUMNS``. A policy
variant supplies retrieval only (``NNPolicy``'s abstract methods); everything here works for
any of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.admission import succeeded
from nnpolicy.policies.exploring import paper_plans
from nnpolicy.policies.hooks import Hooks
from nnpolicy.rollout.episodes import EVALUATE, EVALUATE_SAVED, TRAIN, Episode, run_batch
from nnpolicy.rollout.streams import run_streams
from nnpolicy.validation import COUNT, POSITIVE, PROBABILITY, check_value

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy

EVALUATION_WIDTH = 100
"""The most evaluation episodes run side by side (exploring ones run ``batch_episodes`` at once)."""

METRIC_COLUMNS = (
    "iteration",
    "eval_success_rate",
    "eval_return_mean",
    "buffer_size",
    "action_norm_mean",
    "env_steps",
    "wall_time_s",
    "train_success_rate",
    "buffer_episodes",
    "eval_env_steps",
)
"""One row per iteration, in this order (``metrics.jsonl`` and ``metrics.csv``).

``env_steps`` counts the training experience so far (the training episodes' environment
steps, what the buffer could learn from); ``eval_env_steps`` the evaluation episodes' steps so
far, which never enter the buffer. Both are cumulative."""


@dataclass(frozen=True)
class EvaluationResult:
    """Outcome of a set of evaluation episodes (noise off, buffer frozen)."""

    success_rate: float
    return_mean: float
    action_norm_mean: float
    episodes: int
    steps: int


def run_episodes(
    policy: NNPolicy,
    count: int,
    phase: int,
    iteration: int,
    *,
    explore: bool,
    envs: list[gym.Env[np.ndarray, np.ndarray]] | None = None,
    on_episodes: Callable[[int], None] | None = None,
    until_steps: int | None = None,
    width: int | None = None,
) -> list[Episode]:
    """Run ``count`` episodes in batches; when exploring, grow the buffer after each batch.

    The paper's collect-and-store loop. Exploring episodes run ``batch_episodes`` at a time,
    the buffer growing in between; evaluation episodes, which leave the buffer alone, up to
    ``EVALUATION_WIDTH`` at a time (an episode's result does not depend on its batch, and wider
    batches query the index less often). The policy's hooks (``policies.hooks``) say how an
    exploring batch explores, what is recorded of it and which of its episodes are admitted.
    ``on_episodes`` is told how many episodes each finished batch held.

    ``until_steps``: a budget of environment steps for these episodes: a batch holds only as
    many episodes as would fit in what is left were each to run its full horizon, and none is
    started once not one would (or at ``count`` episodes). ``width``: the batch size, instead
    of the phase's.
    """
    if width is None:
        width = policy.config.batch_episodes if explore else max(1, min(count, EVALUATION_WIDTH))
    width = width if envs is None else min(width, len(envs))
    given = None if envs is None else policy.simulator_of(envs)
    longest = policy.horizon * policy.config.action_repeat  # environment steps of a full episode
    hooks = policy.hooks if explore else Hooks()
    episodes: list[Episode] = []
    used = first = 0
    while first < count:
        size = min(width, count - first)
        if until_steps is not None:
            size = min(size, (until_steps - used) // longest)  # only episodes that surely fit
            if size <= 0:
                break
        batch = paper_plans(policy, range(first, first + size), phase, iteration, explore)
        for change in hooks.explore:  # how the batch explores
            batch = change(policy, batch, phase, iteration)
        if given is None and batch.runner is policy:  # one stream or several
            finished = run_streams(
                policy.streams_of(width), batch.plans, policy, policy.action_space
            )
        else:
            simulator = policy._simulator(width) if given is None else given
            finished = run_batch(simulator, batch.plans, batch.runner, policy.action_space)
        steps = sum(len(e.actions) for e in finished) * policy.config.action_repeat
        if explore:
            policy.env_steps += steps
            for record in hooks.record:  # what is learnt of it, before anything is stored
                record(policy, batch, finished)
            policy.store(hooks.admit.admit(policy, finished))  # the paper: return >= tau
        else:
            policy.eval_env_steps += steps
        episodes.extend(finished)
        first, used = first + size, used + steps
        if on_episodes is not None:
            on_episodes(len(finished))
    return episodes


def learn(
    policy: NNPolicy,
    iterations: int,
    callback: Callable[[dict[str, float]], None] | None = None,
    on_episodes: Callable[[int], None] | None = None,
) -> NNPolicy:
    """Run ``iterations`` more iterations of collect-then-evaluate on ``policy``; return it.

    ``callback`` receives each iteration's metrics (``METRIC_COLUMNS``) as it ends;
    ``on_episodes`` the size of every finished batch of episodes.
    """
    check_value(iterations, COUNT, "iterations")
    c = policy.config
    longest = policy.horizon * c.action_repeat
    if c.train_steps is not None and c.train_steps < longest:
        raise NNPolicyError(
            f"train_steps {c.train_steps:,} is less than one episode of {policy.env_id} "
            f"({longest:,} steps); give train_steps {longest:,} or more"
        )
    with threads.running():  # counted among the runs that share the cores
        for _ in range(int(iterations)):
            started = time.perf_counter()
            iteration = policy.iterations_done
            train = run_episodes(
                policy,
                c.train_episodes if c.train_steps is None else c.train_steps,
                TRAIN,
                iteration,
                explore=True,
                on_episodes=on_episodes,
                until_steps=c.train_steps,
            )
            evaluation = run_episodes(
                policy, c.eval_episodes, EVALUATE, iteration, explore=False, on_episodes=on_episodes
            )
            result = summary(evaluation, c.threshold, c.success)
            policy.iterations_done += 1
            metrics = {
                "iteration": policy.iterations_done,
                "eval_success_rate": result.success_rate,
                "eval_return_mean": result.return_mean,
                "buffer_size": policy.buffer_units(),
                "action_norm_mean": result.action_norm_mean,
                "env_steps": policy.env_steps,
                "wall_time_s": time.perf_counter() - started,
                "train_success_rate": success_rate(train, c.threshold, c.success),
                "buffer_episodes": policy.buffer.episodes,
                "eval_env_steps": policy.eval_env_steps,
            }
            if callback is not None:
                callback(metrics)
    return policy


def evaluate(policy: NNPolicy, episodes: int = 100, sticky: float = 0.0) -> EvaluationResult:
    """Evaluate with noise off and the buffer frozen, optionally with sticky actions.

    Episodes are drawn from a stream of their own, so repeated calls agree.
    """
    c = policy.config
    return summary(evaluation_episodes(policy, episodes, sticky), c.threshold, c.success)


def evaluation_episodes(
    policy: NNPolicy, episodes: int = 100, sticky: float = 0.0
) -> list[Episode]:
    """The episodes ``evaluate`` runs (noise off, buffer frozen), not counted as experience."""
    check_value(episodes, POSITIVE, "episodes")
    check_value(sticky, PROBABILITY, "sticky")
    envs = [policy.make_env(sticky=sticky) for _ in range(min(int(episodes), EVALUATION_WIDTH))]
    steps_before = policy.eval_env_steps
    with threads.running():
        ran = run_episodes(policy, int(episodes), EVALUATE_SAVED, 0, explore=False, envs=envs)
    policy.eval_env_steps = steps_before  # steps of the protocol's evaluations only
    return ran


def summary(episodes: list[Episode], threshold: float, success: str = "return") -> EvaluationResult:
    """Success rate (see ``succeeded``), mean return and mean action norm of ``episodes``.

    NaN for no episodes (an iteration with ``eval_episodes`` 0).
    """
    if not episodes:
        return EvaluationResult(float("nan"), float("nan"), float("nan"), 0, 0)
    return EvaluationResult(
        success_rate=success_rate(episodes, threshold, success),
        return_mean=float(np.mean([e.total_return for e in episodes])),
        action_norm_mean=float(np.mean([e.action_norm for e in episodes])),
        episodes=len(episodes),
        steps=sum(len(e.actions) for e in episodes),
    )


def success_rate(episodes: list[Episode], threshold: float, success: str = "return") -> float:
    """Share of ``episodes`` that succeeded (``succeeded``)."""
    if not episodes:
        return 0.0
    return float(np.mean([succeeded(e, threshold, success) for e in episodes]))
