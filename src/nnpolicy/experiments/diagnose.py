"""Why a nearest-neighbour policy fails on a task: what it retrieves, and how far it drifts.

``diagnose`` runs a saved policy's evaluation episodes (the ones ``evaluate`` runs: noise off,
buffer frozen) and records, for each one, what retrieval gave it:

- NN-1: the distance from the new initial observation to the retrieved key, the retrieved
  episode's stored return, and the replay's *drift*: at every step, the distance between the
  state the replay reaches and the state the stored episode was in at that step;
- NN-2: at every step, the distance to the nearest stored state history, and whether the
  retrieved tuple comes from the same stored episode (and the next step of it) as the last one;
- both: which dimensions of the key make up the retrieval distance.

The summary answers the questions that decide what to change: does success fall with the key
distance (coverage), with the stored return (lucky memories), or with drift (open loop)?

This module measures; ``nnpolicy.analysis.diagnostics`` draws and writes what it measured.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NNPolicy
from nnpolicy.policies.nn2 import state_histories
from nnpolicy.policies.protocol import evaluation_episodes, succeeded
from nnpolicy.validation import POSITIVE, check_value

if TYPE_CHECKING:
    from nnpolicy.experiments.ablations import Study
    from nnpolicy.experiments.paper_runs import RunRequest

T = TypeVar("T")

DRIFT_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 1.0)
"""Points of the horizon where the summary reads the drift."""

DIAGNOSIS_EPISODES = 200
"""Evaluation episodes of each diagnosis of an ablation study."""


@dataclass(frozen=True)
class EpisodeDiagnosis:
    """What retrieval gave one evaluation episode."""

    success: bool
    episode_return: float
    key_distance: float
    """NN-1: to the retrieved initial observation; NN-2: mean over the episode's steps."""
    neighbour_return: float
    """NN-1: the retrieved episode's stored return; NN-2: mean return-to-go of the tuples."""
    drift: list[float]
    """NN-1: distance to the stored episode's state at each step; NN-2: each step's key distance."""
    same_episode_share: float
    """NN-2: share of steps whose tuple follows on from the last step's in the same stored
    episode (NaN for NN-1, which always follows one)."""


@dataclass(frozen=True)
class Diagnosis:
    """Every evaluation episode's diagnosis, and the numbers that summarise them."""

    kind: str
    env_id: str
    episodes: list[EpisodeDiagnosis]
    dimension_share: list[float]
    """Mean share of each observation dimension in the squared retrieval distance."""

    def summary(self) -> dict[str, Any]:
        """Success by key-distance quartile and by neighbour-return tercile; drift by outcome."""
        success = np.array([e.success for e in self.episodes], dtype=np.float64)
        distance = np.array([e.key_distance for e in self.episodes])
        stored = np.array([e.neighbour_return for e in self.episodes])
        result: dict[str, Any] = {
            "kind": self.kind,
            "env_id": self.env_id,
            "episodes": len(self.episodes),
            "success_rate": float(success.mean()),
            "success_by_key_distance_quartile": _by_bins(distance, success, 4),
            "success_by_neighbour_return_tercile": _by_bins(stored, success, 3),
            "dimension_share": [round(v, 4) for v in self.dimension_share],
        }
        for outcome, wanted in (("success", True), ("failure", False)):
            drifts = [e.drift for e in self.episodes if e.success == wanted and e.drift]
            result[f"median_drift_{outcome}"] = _drift_at(drifts)
        if self.kind == "nn2":
            result["same_episode_share"] = float(
                np.mean([e.same_episode_share for e in self.episodes])
            )
        return result

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the summary and every episode."""
        return {
            "summary": self.summary(),
            "episodes": [dataclasses.asdict(e) for e in self.episodes],
        }


def _by_bins(values: np.ndarray, success: np.ndarray, bins: int) -> list[dict[str, float]]:
    """Success rate within equal-count bins of ``values`` (lowest first)."""
    order = np.argsort(values, kind="stable")
    parts = np.array_split(order, bins)
    return [
        {
            "from": float(values[part].min()),
            "to": float(values[part].max()),
            "success_rate": float(success[part].mean()),
            "episodes": int(len(part)),
        }
        for part in parts
        if len(part)
    ]


def _drift_at(drifts: list[list[float]]) -> list[dict[str, float]]:
    """Median drift across episodes at fractions of the longest episode, earliest first."""
    if not drifts:
        return []
    longest = max(len(d) for d in drifts)
    result = []
    for fraction in DRIFT_FRACTIONS:
        step = max(0, int(round(fraction * longest)) - 1)
        values = [d[step] for d in drifts if len(d) > step]
        if values:
            result.append({"step": step + 1, "median": float(np.median(values))})
    return result


def diagnose(policy: NNPolicy, episodes: int = 200) -> Diagnosis:
    """Diagnose ``policy`` on the first ``episodes`` evaluation episodes that ``evaluate`` runs."""
    check_value(episodes, POSITIVE, "episodes")
    if len(policy.index) == 0:
        raise NNPolicyError("the policy's buffer is empty: there is no retrieval to diagnose")
    ran = evaluation_episodes(policy, episodes)
    if policy.kind == "nn1":
        return _diagnose_nn1(policy, ran)
    return _diagnose_nn2(policy, ran)


def _dimension_share(queries: np.ndarray, keys: np.ndarray, size: int) -> list[float]:
    squared = (queries - keys) ** 2
    per_dimension = squared.reshape(len(squared), -1, size).sum(axis=1)
    totals = per_dimension.sum(axis=1, keepdims=True)
    shares = np.divide(per_dimension, totals, out=np.zeros_like(per_dimension), where=totals > 0)
    return [float(v) for v in shares.mean(axis=0)]


def _diagnose_nn1(policy: NNPolicy, ran: list[Any]) -> Diagnosis:
    buffer, threshold = policy.buffer, policy.config.threshold
    firsts = np.stack([e.observations[0] for e in ran])
    distances, neighbours = policy.search(firsts)
    starts, lengths = buffer.starts, buffer.lengths
    totals = np.add.reduceat(buffer.rewards, starts)
    keys = buffer.observations[starts[neighbours]]
    result = []
    for episode, distance, neighbour in zip(ran, distances, neighbours, strict=True):
        start, length = int(starts[neighbour]), int(lengths[neighbour])
        stored = buffer.observations[start : start + length]
        steps = min(len(stored), len(episode.observations))
        drift = np.linalg.norm(episode.observations[:steps] - stored[:steps], axis=1)
        result.append(
            EpisodeDiagnosis(
                success=succeeded(episode, threshold, policy.config.success),
                episode_return=episode.total_return,
                key_distance=float(np.sqrt(max(float(distance), 0.0))),
                neighbour_return=float(totals[neighbour]),
                drift=[float(v) for v in drift],
                same_episode_share=float("nan"),
            )
        )
    share = _dimension_share(
        policy.weighted(firsts), policy.weighted(keys), policy.observation_size
    )
    return Diagnosis(policy.kind, policy.env_id, result, share)


def _diagnose_nn2(policy: NNPolicy, ran: list[Any]) -> Diagnosis:
    buffer, threshold = policy.buffer, policy.config.threshold
    history = policy.config.history
    episode_of = np.repeat(np.arange(buffer.episodes), buffer.lengths)
    to_go = buffer.returns_to_go()
    result, queries_all, keys_all = [], [], []
    stored_keys = policy.index_keys(0)
    for episode in ran:
        queries = state_histories(episode.observations, history)
        distances, rows = policy.search(queries)
        follows = (episode_of[rows[1:]] == episode_of[rows[:-1]]) & (rows[1:] == rows[:-1] + 1)
        result.append(
            EpisodeDiagnosis(
                success=succeeded(episode, threshold, policy.config.success),
                episode_return=episode.total_return,
                key_distance=float(np.sqrt(np.maximum(distances, 0.0)).mean()),
                neighbour_return=float(to_go[rows].mean()),
                drift=[float(v) for v in np.sqrt(np.maximum(distances, 0.0))],
                same_episode_share=float(follows.mean()) if len(follows) else 1.0,
            )
        )
        queries_all.append(policy.weighted(queries))
        keys_all.append(stored_keys[rows])
    share = _dimension_share(
        np.concatenate(queries_all), np.concatenate(keys_all), policy.observation_size
    )
    return Diagnosis(policy.kind, policy.env_id, result, share)


def diagnose_saved(run: Path, episodes: int, then: Callable[[Diagnosis, int], T]) -> T:
    """Diagnose the saved policy of the run folder ``run`` on ``episodes`` evaluation episodes,
    holding the run's lock; returns ``then(diagnosis, iterations)``, called while the lock is
    still held (``iterations``: those the saved policy has done).
    """
    from nnpolicy.experiments.run_folder import CHECKPOINT, locked_run

    with locked_run(run):
        policy = NNPolicy.load(run / CHECKPOINT)
        return then(diagnose(policy, episodes), policy.iterations_done)


def diagnose_study(
    out: Path, study: Study, episodes: int = DIAGNOSIS_EPISODES
) -> Iterator[tuple[RunRequest, Diagnosis, int]]:
    """Diagnose the final policy of each default run of seed 0 of the study in ``out``, one
    after the other: each run's request, its diagnosis and the iterations its policy has done.

    A run without its checkpoint (an exported one) or whose buffer is empty (nothing was ever
    stored: no retrieval to diagnose) is passed over.
    """
    from nnpolicy.experiments.ablations import study_requests
    from nnpolicy.experiments.run_folder import CHECKPOINT, has_checkpoint

    for request in study_requests(study):
        if request.seed != 0 or not request.variant.endswith("/default"):
            continue
        run = out / "runs" / request.name
        if not has_checkpoint(run):
            continue
        policy = NNPolicy.load(run / CHECKPOINT)
        if len(policy.index) == 0:
            continue
        yield request, diagnose(policy, episodes), policy.iterations_done
