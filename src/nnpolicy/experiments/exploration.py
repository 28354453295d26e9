"""Exploration with nothing stored: the one runner of random exploration, and what it measures.

NN-1 and NN-2 store nothing until an exploring episode reaches the threshold, so while the
buffer is empty every exploring episode is one of ``explore_empty``'s: the episode's own reset
seed and uniform random actions (``plan_episode``), or, for another way of exploring
(``ExplorationKind``), those actions held for a few steps, or a noise process alone around the
centre action (what ``empty_buffer`` noise does). Three things run it:

- ``nnpolicy reproduce`` measures the returns of seed 0's evaluation episodes with an empty
  buffer to place Fig. 4's thresholds (``nnpolicy.experiments.thresholds``);
- ``nnpolicy probe`` runs random exploration at the probe's budget (``nnpolicy.probe.run``);
- ``nnpolicy explore`` measures how often one exploring episode succeeds for each way of
  exploring in ``KINDS`` (``exploration_table``; ``nnpolicy.analysis.exploration`` writes it).

Episode k of a table's cell is drawn exactly as training episode k % 100 of iteration k // 100
of a run with the same seed draws it while its buffer is empty, with the cell's noise settings;
the uniform cells are those training episodes themselves. An episode's result depends on
neither its batch nor the others, so batches are only a matter of speed: up to ``WIDTH`` side
by side, through MuJoCo's own batch on the MuJoCo tasks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NNConfig, NNPolicy
from nnpolicy.policies.noise import episode_noise
from nnpolicy.rollout.episodes import TRAIN, Episode, noise_alone, plan_episode, run_batch
from nnpolicy.rollout.make import horizon, make_env
from nnpolicy.validation import POSITIVE, check_value

PER_ITERATION = 100
"""Episode k of a cell is training episode k % 100 of iteration k // 100 (train_episodes 100)."""
WIDTH = 100
"""The most episodes of a cell run side by side."""
Z95 = 1.959963984540054
"""The standard normal quantile of a two-sided 95% interval."""


@dataclass(frozen=True)
class ExplorationKind:
    """One way of exploring with nothing stored: what an episode's actions are."""

    name: str
    """Short identifier (a key of the JSON)."""
    label: str
    """What the table calls it."""
    actions: str
    """uniform: the plan's uniform random actions; noise: the centre action plus the noise."""
    noise: str = "none"
    """The noise kind (noise actions): ou, gaussian or coloured."""
    sigma: float = 0.0
    """The noise's sigma (the configured noise_sigma)."""
    ou_dt: float = 0.01
    """ou: the time step."""
    beta: float = 1.0
    """coloured: the exponent of 1/f^beta."""
    hold: tuple[int, int] | None = None
    """Exploration holds (explore_repeat_min, explore_repeat_max), or None."""

    def config(self) -> dict[str, Any]:
        """The ``NNConfig`` fields that make training explore so while its buffer is empty."""
        settings: dict[str, Any] = {}
        if self.actions == "noise":
            settings = {
                "empty_buffer": "noise",
                "noise": self.noise,
                "empty_buffer_sigma": self.sigma,
            }
            if self.noise == "ou":
                settings["ou_dt"] = self.ou_dt
            if self.noise == "coloured":
                settings["noise_beta"] = self.beta
        if self.hold is not None:
            settings["explore_repeat_min"], settings["explore_repeat_max"] = self.hold
        return settings

    def flags(self) -> str:
        """``config`` as ``nnpolicy train`` flags."""
        return " ".join(
            f"--{name.replace('_', '-')} {value:g}"
            if isinstance(value, float)
            else f"--{name.replace('_', '-')} {value}"
            for name, value in self.config().items()
        )


def _noise_kinds(sigma: float) -> list[ExplorationKind]:
    tag = f"{sigma:g}"
    return [
        ExplorationKind(f"ou-dt0.01-s{tag}", f"OU dt 0.01, sigma {tag}", "noise", "ou", sigma),
        ExplorationKind(f"ou-dt1-s{tag}", f"OU dt 1, sigma {tag}", "noise", "ou", sigma, 1.0),
        ExplorationKind(f"gaussian-s{tag}", f"Gaussian, sigma {tag}", "noise", "gaussian", sigma),
        ExplorationKind(
            f"pink-s{tag}", f"coloured beta 1 (pink), sigma {tag}", "noise", "coloured", sigma
        ),
        ExplorationKind(
            f"brown-s{tag}",
            f"coloured beta 2 (brown), sigma {tag}",
            "noise",
            "coloured",
            sigma,
            beta=2.0,
        ),
    ]


KINDS: tuple[ExplorationKind, ...] = (
    ExplorationKind("uniform", "uniform random (the paper's empty buffer)", "uniform"),
    ExplorationKind("uniform-hold2-8", "uniform random, held 2 to 8 steps", "uniform", hold=(2, 8)),
    ExplorationKind(
        "uniform-hold8-32", "uniform random, held 8 to 32 steps", "uniform", hold=(8, 32)
    ),
    *_noise_kinds(0.2),
    *_noise_kinds(1.0),
)
"""The rows of the table. Noise kinds use theta 0.15; sigma 0.2 is the protocol's, sigma 1 the
full range of a normalised action (clipped to the action space)."""


UNIFORM = KINDS[0]
"""The paper's empty buffer: uniform random actions, nothing held."""


def explore_empty(
    policy: NNPolicy,
    count: int,
    phase: int,
    iteration: int,
    *,
    width: int,
    kind: ExplorationKind = UNIFORM,
    until_steps: int | None = None,
) -> list[Episode]:
    """Episodes 0 to ``count - 1`` of ``phase`` and ``iteration`` of ``policy``'s task and
    seed, exploring as ``kind`` does with nothing stored (the policy's buffer is not read and
    not changed); ``width`` at a time.

    ``until_steps``: a budget of environment steps, spent as ``NNPolicy.run_episodes`` spends
    it (a batch holds only the episodes that surely fit, were each to run its full horizon),
    so random exploration at a budget runs the episodes an NN run explores with at it.
    """
    check_value(count, POSITIVE, "episodes")
    noises = partial(
        episode_noise,
        kind.noise if kind.actions == "noise" else "none",
        sigma=kind.sigma,
        theta=0.15,
        dt=kind.ou_dt,
        beta=kind.beta,
    )
    space = policy.action_space
    repeat = policy.config.action_repeat
    longest = policy.horizon * repeat  # environment steps of a full episode
    envs = [policy.make_env() for _ in range(max(1, min(int(width), int(count))))]
    batch = policy.simulator_of(envs)
    ran: list[Episode] = []
    used = first = 0
    try:
        with threads.running():
            while first < count:
                size = min(len(envs), int(count) - first)
                if until_steps is not None:
                    size = min(size, (until_steps - used) // longest)
                    if size <= 0:
                        break
                plans = []
                for number in range(first, first + size):
                    plan = plan_episode(
                        policy.config.seed,
                        phase,
                        iteration,
                        number,
                        steps=policy.horizon,
                        action_space=space,
                        noise_fn=noises,
                        hold=kind.hold,
                    )
                    plans.append(noise_alone(plan, space) if kind.actions == "noise" else plan)
                finished = run_batch(batch, plans, None, space)
                ran.extend(finished)
                first += size
                used += sum(len(e.actions) for e in finished) * repeat
    finally:
        for env in envs:
            env.close()
    return ran


def wilson_interval(successes: int, episodes: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval for a success probability (95% by default)."""
    if episodes <= 0:
        raise NNPolicyError("a success rate needs at least one episode")
    rate = successes / episodes
    denominator = 1.0 + z * z / episodes
    centre = (rate + z * z / (2 * episodes)) / denominator
    half = z * math.sqrt(rate * (1 - rate) / episodes + z * z / (4 * episodes**2)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == episodes else min(1.0, centre + half)
    return low, high


def kind_episodes(
    env_id: str,
    kind: ExplorationKind,
    episodes: int,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    simulator: str = "auto",
) -> list[Episode]:
    """``episodes`` episodes of ``env_id`` exploring as ``kind`` does, nothing stored: episode
    k is training episode k % ``PER_ITERATION`` of iteration k // ``PER_ITERATION``.
    """
    check_value(episodes, POSITIVE, "episodes")
    policy = NN1(
        env_id, NNConfig().with_options(seed=seed, simulator=simulator), env_kwargs=env_kwargs
    )
    width = min(int(episodes), WIDTH)
    ran: list[Episode] = []
    for iteration in range(-(-int(episodes) // PER_ITERATION)):
        count = min(PER_ITERATION, int(episodes) - iteration * PER_ITERATION)
        ran.extend(explore_empty(policy, count, TRAIN, iteration, width=width, kind=kind))
    return ran


def cell(episodes: Sequence[Episode], threshold: float) -> dict[str, float]:
    """A cell of the table: success rate with its Wilson interval, mean return and length."""
    successes = sum(e.total_return >= threshold for e in episodes)
    low, high = wilson_interval(successes, len(episodes))
    return {
        "episodes": len(episodes),
        "successes": int(successes),
        "rate": successes / len(episodes),
        "low": low,
        "high": high,
        "return_mean": float(np.mean([e.total_return for e in episodes])),
        "length_mean": float(np.mean([len(e.actions) for e in episodes])),
    }


def episode_counts(
    env_ids: Sequence[str],
    episodes: int,
    task_episodes: Sequence[str] = (),
    out: str | None = None,
) -> tuple[list[str], dict[str, int]]:
    """The tasks to measure (``env_ids``, or the five paper tasks when empty) and the episodes
    per cell of each: ``episodes``, or N for a task named in ``task_episodes`` as ``ID=N``.

    ``out``, when given, must name a ``.md`` file (the JSON goes beside it).
    """
    from nnpolicy.envs import TASKS

    ids = list(env_ids) or [task.env_id for task in TASKS if task.paper_task]
    check_value(episodes, POSITIVE, "--episodes")
    if out and Path(out).suffix != ".md":
        raise NNPolicyError(f"--out {out} must name a .md file (the JSON goes beside it)")
    counts = dict.fromkeys(ids, episodes)
    for item in task_episodes:
        env_id, _, number = item.rpartition("=")
        if env_id not in counts or not number.isdigit() or int(number) < 1:
            raise NNPolicyError(
                f"--task-episodes {item!r} must be ID=N for a task measured here and N >= 1, "
                f"e.g. {ids[0]}=50"
            )
        counts[env_id] = int(number)
    return ids, counts


def exploration_table(
    env_ids: Sequence[str],
    episodes: dict[str, int] | int,
    seed: int = 0,
    threshold: float = 1.0,
    kinds: Sequence[ExplorationKind] = KINDS,
    on_cell: Callable[[str, ExplorationKind, dict[str, float]], None] | None = None,
) -> dict[str, Any]:
    """Every task's cell of every kind, as plain data (what the JSON holds, sorted by key,
    so ``task_order`` keeps the order of ``env_ids``).

    ``episodes`` is one count for every task or a count per task; success is return >=
    ``threshold``. ``on_cell`` is told of each cell as it is measured.
    """
    tasks: dict[str, Any] = {}
    for env_id in env_ids:
        count = episodes if isinstance(episodes, int) else episodes[env_id]
        probe = make_env(env_id, {})
        steps = horizon(probe, 1)
        probe.close()
        cells = {}
        for kind in kinds:
            cells[kind.name] = cell(kind_episodes(env_id, kind, count, seed), threshold)
            if on_cell is not None:
                on_cell(env_id, kind, cells[kind.name])
        tasks[env_id] = {"episodes": count, "horizon": steps, "cells": cells}
    return {
        "seed": seed,
        "threshold": threshold,
        "kinds": [
            {**asdict(kind), "config": kind.config(), "flags": kind.flags()} for kind in kinds
        ],
        "tasks": tasks,
        "task_order": list(tasks),
    }
