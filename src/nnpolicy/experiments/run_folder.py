"""A training run on disk: its config, its metrics and its latest checkpoint.

Layout of a run folder::

    config.json      what was asked for (env, policy, NNConfig, target iterations)
    metrics.csv      one row per finished iteration (columns: METRIC_COLUMNS)
    metrics.jsonl    the same rows as JSON lines
    checkpoint/      the policy after the last finished iteration (policy.json, buffer.npz)

Metrics are appended before the checkpoint is written; on resume, rows past the checkpoint are
dropped and recomputed, which gives the same numbers because every episode's randomness depends
only on the seed and the episode's place in the run.
"""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import METRIC_COLUMNS, POLICY_CLASSES, NNConfig, NNPolicy
from nnpolicy.policies.storage import read_meta, write_json_atomic

CONFIG_FILE = "config.json"
METRICS_CSV = "metrics.csv"
METRICS_JSONL = "metrics.jsonl"
CHECKPOINT = "checkpoint"
RUN_FORMAT = "nnpolicy-run"


@dataclass(frozen=True)
class RunSpec:
    """What a run is: environment, policy kind, config and how many iterations in all."""

    env_id: str
    policy: str
    config: NNConfig
    iterations: int
    env_kwargs: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.json``."""
        return {
            "format": RUN_FORMAT,
            "env_id": self.env_id,
            "policy": self.policy,
            "iterations": self.iterations,
            "env_kwargs": self.env_kwargs,
            "config": self.config.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: Path) -> RunSpec:
        """Rebuild from ``config.json``, with errors that name the file."""
        if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
            raise NNPolicyError(f"{where} is not an nnpolicy run config")
        try:
            return cls(
                env_id=str(data["env_id"]),
                policy=str(data["policy"]),
                config=NNConfig.from_dict(data["config"]),
                iterations=int(data["iterations"]),
                env_kwargs=dict(data["env_kwargs"]),
            )
        except (KeyError, TypeError) as error:
            raise NNPolicyError(f"{where} lacks or mangles the field {error}") from None


def read_spec(folder: Path) -> RunSpec:
    """The spec of the run in ``folder``."""
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise NNPolicyError(f"{folder} is not a run folder: it has no {CONFIG_FILE}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{path} is not valid JSON ({error})") from None
    return RunSpec.from_dict(data, path)


def read_metrics(folder: Path) -> list[dict[str, float]]:
    """Every finished iteration's metrics, from ``metrics.jsonl``."""
    path = folder / METRICS_JSONL
    if not path.is_file():
        return []
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            raise NNPolicyError(f"{path} line {number} is not valid JSON") from None
    return rows


def _write_metrics(folder: Path, rows: list[dict[str, float]]) -> None:
    with (folder / METRICS_CSV).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=METRIC_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (folder / METRICS_JSONL).write_text("".join(json.dumps(row) + "\n" for row in rows))


def _append_metrics(folder: Path, row: dict[str, float]) -> None:
    with (folder / METRICS_CSV).open("a", newline="") as handle:
        csv.DictWriter(handle, fieldnames=METRIC_COLUMNS).writerow(row)
    with (folder / METRICS_JSONL).open("a") as handle:
        handle.write(json.dumps(row) + "\n")


def is_finished(folder: Path) -> bool:
    """Whether ``folder`` holds a run that did all its iterations."""
    try:
        spec = read_spec(folder)
        return int(read_meta(folder / CHECKPOINT)["iterations_done"]) >= spec.iterations
    except NNPolicyError:
        return False


def prepare(folder: Path, spec: RunSpec, *, resume: bool, force: bool) -> tuple[RunSpec, NNPolicy]:
    """Create a new run in ``folder`` or reopen the one there; returns its spec and policy.

    A folder that already holds files is never touched without ``resume`` (continue it, with
    its own config; ``spec.iterations`` may raise the target) or ``force`` (start again).
    """
    if folder.exists() and not folder.is_dir():
        raise NNPolicyError(f"{folder} exists and is not a folder")
    occupied = folder.is_dir() and any(folder.iterdir())
    if resume and (folder / CONFIG_FILE).is_file():
        stored = read_spec(folder)
        stored = RunSpec(
            stored.env_id,
            stored.policy,
            stored.config,
            max(stored.iterations, spec.iterations),
            stored.env_kwargs,
        )
        write_json_atomic(folder / CONFIG_FILE, stored.to_dict())
        if (folder / CHECKPOINT / "policy.json").is_file():
            policy = POLICY_CLASSES[stored.policy].load(folder / CHECKPOINT)
        else:
            policy = POLICY_CLASSES[stored.policy](
                stored.env_id, stored.config, env_kwargs=stored.env_kwargs
            )
        rows = read_metrics(folder)[: policy.iterations_done]
        _write_metrics(folder, rows)
        return stored, policy
    if occupied and not force:
        raise NNPolicyError(
            f"{folder} already holds files; pass --resume to continue the run there "
            "or --force to replace it"
        )
    if spec.policy not in POLICY_CLASSES:
        raise NNPolicyError(f"unknown policy {spec.policy!r}; choose nn1 or nn2")
    policy = POLICY_CLASSES[spec.policy](spec.env_id, spec.config, env_kwargs=spec.env_kwargs)
    if occupied:
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(folder / CONFIG_FILE, spec.to_dict())
    _write_metrics(folder, [])
    policy.save(folder / CHECKPOINT)
    return spec, policy


def train(
    folder: Path,
    spec: RunSpec,
    *,
    resume: bool = False,
    force: bool = False,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    on_episodes: Callable[[int], None] | None = None,
) -> NNPolicy:
    """Train the run in ``folder`` up to ``spec.iterations``, checkpointing every iteration."""
    spec, policy = prepare(folder, spec, resume=resume, force=force)
    return continue_training(
        folder, spec, policy, on_iteration=on_iteration, on_episodes=on_episodes
    )


def continue_training(
    folder: Path,
    spec: RunSpec,
    policy: NNPolicy,
    *,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    on_episodes: Callable[[int], None] | None = None,
) -> NNPolicy:
    """Run a prepared run's remaining iterations, saving metrics and checkpoint after each."""

    def record(metrics: dict[str, float]) -> None:
        _append_metrics(folder, metrics)
        policy.save(folder / CHECKPOINT)
        if on_iteration is not None:
            on_iteration(metrics)

    policy.learn(
        max(0, spec.iterations - policy.iterations_done), callback=record, on_episodes=on_episodes
    )
    return policy
