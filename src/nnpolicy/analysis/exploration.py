"""How often one pure-exploration episode reaches the goal, before anything is learned.

NN-1 and NN-2 store nothing until an exploring episode reaches the threshold, so the chance
that one exploring episode succeeds on its own decides whether (and when) a run starts to learn.
``exploration_table`` measures it for each way of exploring in ``KINDS``: uniform random
actions (what an empty buffer does in the paper), the same held for a few steps, and each noise
process alone around the centre action (what ``empty_buffer`` noise does), at the protocol's
sigma and at a full-range one. ``nnpolicy explore`` prints it and writes it as Markdown and JSON.

Episode k of a cell is drawn exactly as training episode k % 100 of iteration k // 100 of a
run with the same seed draws it while its buffer is empty (``plan_episode``: the episode's own
generators, so the result depends on neither its batch nor the others), with the cell's noise
settings; the uniform cells are those training episodes themselves. Episodes run up to 100
side by side, through MuJoCo's own batch on the MuJoCo tasks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.files import write_json_atomic, write_text_atomic
from nnpolicy.policies.noise import episode_noise
from nnpolicy.rollout.episodes import TRAIN, Episode, noise_alone, plan_episode, run_batch
from nnpolicy.rollout.make import horizon, make_env, make_simulator
from nnpolicy.validation import POSITIVE, check_value

PER_ITERATION = 100
"""Episode k of a cell is training episode k % 100 of iteration k // 100 (train_episodes 100)."""
WIDTH = 100
"""The most episodes run side by side."""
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
    """``episodes`` episodes of ``env_id`` exploring as ``kind`` does, nothing stored."""
    check_value(episodes, POSITIVE, "episodes")
    width = min(int(episodes), WIDTH)
    envs = [make_env(env_id, env_kwargs or {}) for _ in range(width)]
    steps = horizon(envs[0], 1)
    space = cast(gym.spaces.Box, envs[0].action_space)
    noises: Callable[..., np.ndarray] = partial(
        episode_noise,
        kind.noise if kind.actions == "noise" else "none",
        sigma=kind.sigma,
        theta=0.15,
        dt=kind.ou_dt,
        beta=kind.beta,
    )
    batch = make_simulator(envs, simulator)
    ran: list[Episode] = []
    try:
        for first in range(0, int(episodes), width):
            plans = []
            for k in range(first, min(first + width, int(episodes))):
                plan = plan_episode(
                    seed,
                    TRAIN,
                    k // PER_ITERATION,
                    k % PER_ITERATION,
                    steps=steps,
                    action_space=space,
                    noise_fn=noises,
                    hold=kind.hold,
                )
                plans.append(noise_alone(plan, space) if kind.actions == "noise" else plan)
            ran.extend(run_batch(batch, plans, None, space))
    finally:
        for env in envs:
            env.close()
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


def _short(env_id: str) -> str:
    return env_id.removeprefix("nnpolicy/").removesuffix("-v0").removeprefix("Sparse")


def _kind_rows(table: dict[str, Any], text: Callable[[dict[str, float]], str]) -> list[str]:
    """One markdown row per exploration kind: its label, then ``text`` of its cell per task."""
    tasks = [table["tasks"][env_id] for env_id in table["task_order"]]
    return [
        "| "
        + " | ".join([kind["label"], *(text(task["cells"][kind["name"]]) for task in tasks)])
        + " |"
        for kind in table["kinds"]
    ]


def markdown(table: dict[str, Any], command: str) -> str:
    """The table as a Markdown page, naming the ``command`` that wrote it."""
    tasks = {env_id: table["tasks"][env_id] for env_id in table["task_order"]}
    header = "| exploration | " + " | ".join(_short(t) for t in tasks) + " |"
    lines = [
        "# Exploration before any learning",
        "",
        "The chance that one pure-exploration episode reaches the goal (return >= "
        f"{table['threshold']:g}) on each task, with nothing stored yet, and its 95% Wilson "
        "interval. Written by",
        "",
        f"```bash\n{command}\n```",
        "",
        f"(seed {table['seed']}; the numbers are in `exploration.json` beside this page). "
        "Episode k of a cell is drawn as training episode k % 100 of iteration k // 100 of a "
        "run of that seed draws it while its buffer is empty, so the uniform row is exactly "
        "what the paper's variant explores with, and each noise row what `empty_buffer "
        "noise` with that noise explores with. Noise rows: the centre action (zero) plus the "
        "noise process alone, clipped to the action space; OU theta 0.15; sigma 0.2 is the "
        "protocol's, sigma 1 the full range of the normalised action. Holds are drawn as "
        "`explore_repeat_min`/`explore_repeat_max` draw them.",
        "",
        "Each row's `nnpolicy train` flags make training explore so while its buffer is "
        "empty (the noise rows with `--empty-buffer noise`, which leaves evaluation and "
        "everything after the first stored episode as it was).",
        "",
        "Episodes (horizon): "
        + ", ".join(f"{_short(t)} {v['episodes']} ({v['horizon']} steps)" for t, v in tasks.items())
        + ".",
        "",
        header,
        "|---|" + "---|" * len(tasks),
    ]
    lines += _kind_rows(table, lambda c: f"{c['rate']:.3f} [{c['low']:.3f}, {c['high']:.3f}]")
    lines += [
        "",
        "Mean episode length (steps; an episode ends early on leaving Cart Pole's track, on "
        "Mountain Car's flag or rims):",
        "",
        header,
        "|---|" + "---|" * len(tasks),
    ]
    lines += _kind_rows(table, lambda c: f"{c['length_mean']:.0f}")
    lines += ["", "| exploration | `nnpolicy train` flags |", "|---|---|"]
    for kind in table["kinds"]:
        flags = f"`{kind['flags']}`" if kind["flags"] else "(the default)"
        lines.append(f"| {kind['label']} | {flags} |")
    return "\n".join(lines) + "\n"


def write_table(table: dict[str, Any], path: Path, command: str) -> tuple[Path, Path]:
    """Write ``path`` (Markdown) and the JSON beside it (same name, .json); returns both."""
    if path.suffix != ".md":
        raise NNPolicyError(f"--out {path} must name a .md file (the JSON goes beside it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"command": command, **table}
    json_path = path.with_suffix(".json")
    write_json_atomic(json_path, data)
    write_text_atomic(path, markdown(table, command))
    return path, json_path
