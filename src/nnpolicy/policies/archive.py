"""Return-then-explore while the buffer is empty: an archive of the most novel episodes.

Until an exploring episode reaches the threshold, nothing is stored and every episode starts
from scratch. With ``archive_size`` above 0 the policy also keeps, while its buffer is empty,
the ``archive_size`` exploring episodes that reached the most novel states, under a score that
needs no task knowledge: observations are cut into coarse cells (each dimension divided by its
spread on the task, measured from the seed as ``key_scale`` std measures it, in cells
``archive_cell`` spreads wide), every exploring episode counts once in each cell it visits,
and an episode's novelty is 1 / sqrt(count) of the rarest cell it reached. Some exploring
episodes (``archive_share``) then return first: they replay, open loop, the actions of the
archived episode whose initial observation is nearest theirs up to the step where it first
entered its rarest cell (of equally rare ones, the cell it entered last), then explore as an
empty buffer does (``empty_buffer``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.exploring import BatchPlan
from nnpolicy.rollout.episodes import Episode, episode_draw

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy


class NoveltyArchive:
    """Visit counts over coarse cells and the ``size`` most novel exploring episodes.

    An archived episode keeps its actions, its cells (one row a step) and its initial
    observation; ``ages`` number the episodes in the order they were offered, so that of equal
    novelty the newest stay.
    """

    def __init__(self, size: int, width: np.ndarray):
        self.size = int(size)
        self.width = np.asarray(width, dtype=np.float64)
        """(obs,) each dimension's cell width (0: the dimension is ignored)."""
        self.counts: dict[tuple[int, ...], int] = {}
        self.actions: list[np.ndarray] = []
        self.cells: list[np.ndarray] = []
        self.firsts: list[np.ndarray] = []
        self.ages: list[int] = []
        self.offered = 0

    def __len__(self) -> int:
        return len(self.actions)

    def cells_of(self, observations: np.ndarray) -> np.ndarray:
        """(L, obs) the cell of each observation (a dimension of width 0 is always cell 0)."""
        safe = np.where(self.width > 0, self.width, 1.0)
        cells = np.floor(observations / safe).astype(np.int64)
        return np.where(self.width > 0, cells, 0)

    def novelty(self, cells: np.ndarray) -> tuple[float, int]:
        """An episode's novelty (1 / sqrt(count) of its rarest cell) and its first step there.

        Of equally rare cells, the one the episode entered last (the furthest to return to).
        """
        rows = [tuple(row) for row in cells.tolist()]
        counts = np.array([self.counts.get(row, 0) for row in rows])
        counts = np.maximum(counts, 1)  # a cell no counted episode visited: as rare as can be
        entered: dict[tuple[int, ...], int] = {}
        for step in np.flatnonzero(counts == counts.min()).tolist():
            entered.setdefault(rows[step], step)
        return 1.0 / float(np.sqrt(counts.min())), max(entered.values())

    def prefix(self, index: int) -> int:
        """Steps of archived episode ``index`` to replay: until it first enters its rarest cell."""
        return self.novelty(self.cells[index])[1]

    def offer(self, episodes: list[Episode]) -> None:
        """Count ``episodes`` in the cells they visit, then keep the ``size`` most novel.

        Each episode counts once in each distinct cell it visited. The archived episodes and
        the new ones are then ranked by novelty under the new counts, highest first and of
        equal novelty the newest first; the first ``size`` stay, in that order.
        """
        new_cells = [self.cells_of(e.observations) for e in episodes]
        for cells in new_cells:
            for row in {tuple(row) for row in cells.tolist()}:
                self.counts[row] = self.counts.get(row, 0) + 1
        actions = self.actions + [e.actions.copy() for e in episodes]
        cells_all = self.cells + new_cells
        firsts = self.firsts + [e.observations[0].copy() for e in episodes]
        ages = self.ages + list(range(self.offered, self.offered + len(episodes)))
        self.offered += len(episodes)
        scores = np.array([self.novelty(cells)[0] for cells in cells_all])
        order = np.lexsort((-np.array(ages), -scores))[: self.size]
        self.actions = [actions[i] for i in order]
        self.cells = [cells_all[i] for i in order]
        self.firsts = [firsts[i] for i in order]
        self.ages = [ages[i] for i in order]

    def nearest(self, first_observations: np.ndarray) -> np.ndarray:
        """The archived episode whose initial observation is nearest each one (in cell units)."""
        safe = np.where(self.width > 0, self.width, np.inf)
        stored = np.stack(self.firsts) / safe
        queries = first_observations / safe
        distances = ((queries[:, None, :] - stored[None, :, :]) ** 2).sum(axis=2)
        return np.argmin(distances, axis=1)

    def returned(
        self, first_observations: np.ndarray, actions: np.ndarray, returning: np.ndarray
    ) -> np.ndarray:
        """``actions`` (b, T, act) with the rows ``returning`` starting by an archived prefix."""
        actions = actions.copy()
        rows = np.flatnonzero(returning)
        if len(rows) == 0 or len(self) == 0:
            return actions
        for row, index in zip(rows, self.nearest(first_observations[rows]), strict=True):
            length = min(self.prefix(int(index)), actions.shape[1])
            actions[row, :length] = self.actions[int(index)][:length]
        return actions

    # ----- saving -------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Plain data for ``policy.json``: every number exactly (floats round-trip in JSON)."""
        cells = sorted(self.counts)
        return {
            "offered": self.offered,
            "count_cells": [list(cell) for cell in cells],
            "counts": [self.counts[cell] for cell in cells],
            "episodes": [
                {
                    "age": age,
                    "actions": actions.tolist(),
                    "cells": cells_.tolist(),
                    "first": first.tolist(),
                }
                for age, actions, cells_, first in zip(
                    self.ages, self.actions, self.cells, self.firsts, strict=True
                )
            ],
        }

    def restore(self, state: Any, observation_size: int, action_size: int, where: str) -> None:
        """Take up a saved ``state``, checking every part of it (NNPolicyError naming ``where``)."""

        def bad(what: str) -> NNPolicyError:
            return NNPolicyError(f"{where}: archive {what}")

        if not isinstance(state, dict) or set(state) != {
            "offered",
            "count_cells",
            "counts",
            "episodes",
        }:
            raise bad("must hold offered, count_cells, counts and episodes")
        try:
            offered = state["offered"]
            cells = np.array(state["count_cells"], dtype=np.int64).reshape(-1, observation_size)
            counts = np.array(state["counts"], dtype=np.int64)
            episodes = list(state["episodes"])
        except (TypeError, ValueError, OverflowError):
            raise bad("holds values of the wrong kind or shape") from None
        if not isinstance(offered, int) or isinstance(offered, bool) or offered < 0:
            raise bad("offered must be a count")
        if len(cells) != len(counts) or np.any(counts < 1):
            raise bad("needs one count >= 1 per cell")
        if len(episodes) > self.size:
            raise bad(f"holds {len(episodes)} episodes, above archive_size {self.size}")
        self.counts = {tuple(cell): int(n) for cell, n in zip(cells.tolist(), counts, strict=True)}
        self.offered = offered
        self.actions, self.cells, self.firsts, self.ages = [], [], [], []
        for episode in episodes:
            try:
                if not isinstance(episode, dict) or set(episode) != {
                    "age",
                    "actions",
                    "cells",
                    "first",
                }:
                    raise ValueError
                actions = np.array(episode["actions"], dtype=np.float64)
                cells_ = np.array(episode["cells"], dtype=np.int64)
                first = np.array(episode["first"], dtype=np.float64)
                age = episode["age"]
            except (TypeError, ValueError, OverflowError):
                raise bad("holds an episode of the wrong kind or shape") from None
            steps = len(actions)
            if (
                actions.shape != (steps, action_size)
                or cells_.shape != (steps, observation_size)
                or first.shape != (observation_size,)
                or steps < 1
                or not np.all(np.isfinite(actions))
                or not np.all(np.isfinite(first))
                or not isinstance(age, int)
                or not 0 <= age < max(offered, 1)
            ):
                raise bad("holds an episode of the wrong kind or shape")
            self.actions.append(actions)
            self.cells.append(cells_)
            self.firsts.append(first)
            self.ages.append(age)


def observation_spread(env: Any, seed: int, episodes: int = 10) -> np.ndarray:
    """Each observation dimension's standard deviation over ``episodes`` random episodes.

    As ``key_scale`` std measures it for NN-2, from a generator of its own ([seed, 5]), so it
    is a function of the environment and the seed alone.
    """
    rng = np.random.default_rng([seed, 5])
    low, high = env.action_space.low, env.action_space.high
    seen = []
    for _ in range(episodes):
        observation, _ = env.reset(seed=int(rng.integers(2**31)))
        seen.append(observation)
        done = False
        while not done:
            observation, _, terminated, truncated, _ = env.step(rng.uniform(low, high))
            seen.append(observation)
            done = terminated or truncated
    return np.std(np.asarray(seen, dtype=np.float64), axis=0)


def return_draw(seed: int, phase: int, iteration: int, number: int) -> float:
    """An episode's draw, uniform on [0, 1), of whether it returns (below ``archive_share``).

    From a fifth generator of the episode's own, so its other draws are as without the archive.
    """
    return episode_draw(seed, phase, iteration, number, 4)


class Returning:
    """The retriever of a batch that an empty buffer explores with an archive (open loop)."""

    open_loop = True

    def __init__(self, archive: NoveltyArchive, actions: np.ndarray, returning: np.ndarray):
        self.archive, self.actions, self.returning = archive, actions, returning

    def begin(self, first_observations: np.ndarray) -> np.ndarray:
        """Each episode's exploration actions, the returning ones after an archived prefix."""
        return self.archive.returned(first_observations, self.actions, self.returning)

    def act(self, state: Any, observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        """The fixed actions at ``step`` (``begin`` fixes them all)."""
        return np.asarray(state)[rows, step]


def return_then_explore(
    policy: NNPolicy, batch: BatchPlan, phase: int, iteration: int
) -> BatchPlan:
    """While the buffer is empty, a share of the batch replays an archived prefix first."""
    archive, settings = policy.archive, policy.config.exploring.archive
    if batch.runner is not None or archive is None or settings is None or len(archive) == 0:
        return batch
    seed = policy.config.seed
    returning = np.array(
        [return_draw(seed, phase, iteration, n) < settings.share for n in batch.numbers]
    )
    actions = np.stack([plan.random_actions for plan in batch.plans])
    plans = [replace(plan, noise=np.zeros_like(plan.noise)) for plan in batch.plans]
    return replace(batch, plans=plans, runner=Returning(archive, actions, returning))


def offer_to_archive(policy: NNPolicy, batch: BatchPlan, episodes: list[Episode]) -> None:
    """Count the episodes an empty buffer explored, and keep the most novel."""
    if policy.archive is not None and not batch.from_buffer:
        policy.archive.offer(episodes)
