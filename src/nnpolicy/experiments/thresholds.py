"""What an exploring episode returns before anything is stored, and Fig. 4's thresholds from it.

While the buffer is empty every episode takes uniform random actions, so the returns of those
episodes say which thresholds exploration can meet at all: a tau above all of them leaves the
buffer empty and NN-1 random. ``nnpolicy reproduce`` measures them on each dense task it
needs, places Fig. 4's thresholds on their quantiles, and keeps them for the report (Fig. 3
sets PPO's dense return beside the random one).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.paper_runs import Scale
from nnpolicy.files import write_json_atomic

RETURNS_FILE = "exploration_returns.json"
SEED = 0
"""The episodes are ``evaluate``'s episodes of seed 0 with an empty buffer."""


def exploration_returns(env_id: str, episodes: int, seed: int = SEED) -> np.ndarray:
    """The returns of ``episodes`` uniform-random episodes, as an empty buffer explores."""
    from nnpolicy.experiments.exploration import explore_empty
    from nnpolicy.policies import NN1, NNConfig
    from nnpolicy.policies.protocol import EVALUATION_WIDTH
    from nnpolicy.rollout.episodes import EVALUATE_SAVED

    policy = NN1(env_id, NNConfig(seed=seed))
    ran = explore_empty(policy, episodes, EVALUATE_SAVED, 0, width=EVALUATION_WIDTH)
    return np.array([e.total_return for e in ran])


def measured_returns(folder: Path, tasks: Iterable[str], episodes: int) -> dict[str, list[float]]:
    """Each task's exploration returns, measured once and kept in ``folder/RETURNS_FILE``."""
    path = folder / RETURNS_FILE
    known = read_returns(folder) or {}
    wanted = sorted(set(tasks))
    measured = {
        task: known[task]
        if len(known.get(task, [])) == episodes
        else exploration_returns(f"nnpolicy/{task}-v0", episodes).tolist()
        for task in wanted
    }
    if measured != {task: known.get(task) for task in wanted}:
        write_json_atomic(path, {**known, **measured})
    return measured


def read_returns(folder: Path) -> dict[str, list[float]] | None:
    """The returns a sweep measured, or None; a damaged file is an error that names it."""
    path = folder / RETURNS_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise NNPolicyError(
            f"{path} is not valid JSON ({error}); remove it to measure again"
        ) from None
    if not isinstance(data, dict) or not all(
        isinstance(v, list) and v and all(isinstance(x, int | float) for x in v)
        for v in data.values()
    ):
        raise NNPolicyError(f"{path} must map each task to a list of returns; remove it")
    return {str(task): [float(x) for x in values] for task, values in data.items()}


def place_thresholds(returns: Sequence[float], quantiles: Sequence[float]) -> tuple[float, ...]:
    """Thresholds at ``quantiles`` of ``returns``, to three significant digits, distinct."""
    values = np.quantile(np.asarray(returns, dtype=np.float64), list(quantiles))
    return tuple(sorted({float(f"{value:.3g}") for value in values}))


def with_measured_thresholds(folder: Path, scale: Scale, only: Sequence[str]) -> Scale:
    """``scale`` with Fig. 4's thresholds placed on measured returns, where it asks for that.

    Measures (or reads back) the exploration returns of every dense task the chosen experiments
    need: Fig. 4's when its thresholds are placed by quantile, Fig. 3's PPO tasks for the
    random return the report sets beside PPO's.
    """
    place = "fig4" in only and bool(scale.tau_quantiles)
    tasks = list(scale.fig4_iterations) if place else []
    if "fig3" in only:
        tasks += [f"Dense{task}" for task in scale.ppo_steps]
    if not tasks:
        return scale
    returns = measured_returns(folder, tasks, scale.tau_episodes)
    if not place:
        return scale
    taus = {
        task: place_thresholds(returns[task], scale.tau_quantiles) for task in scale.fig4_iterations
    }
    return dataclasses.replace(scale, taus=taus)
