"""The paper's experiments as data: which runs, with which settings, at which scale.

Each ``RunRequest`` becomes one folder under the sweep's ``runs/``; the report reads them back.
Fig. 2 and Table 1 share the Sparse Reacher runs (Table 1 evaluates their final policies with
sticky actions), and Fig. 3 reads the action norms of the Fig. 2 runs.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nnpolicy.envs.registry import TASKS, TASKS_BY_NAME
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NNConfig
from nnpolicy.validation import COUNT, POSITIVE, Field, field_problems

EXPERIMENTS = ("fig2", "fig3", "fig4", "table1")
STICKY_LEVELS = (0.0, 0.05, 0.25, 0.5)
FIG2_TASKS = tuple(task.name for task in TASKS if task.paper_task)
"""The paper's five sparse tasks, in the order the registry (and every report) lists them."""


@dataclass(frozen=True)
class Scale:
    """How big the sweep is: seeds, iterations, episodes, parametric steps, thresholds."""

    seeds: int
    iterations: dict[str, int]
    """Fig. 2 iterations per task."""
    train_episodes: int = 100
    eval_episodes: int = 100
    capped_buffer: int = 200_000
    """The cap of Half-Cheetah's capped NN-2 variant, in tuples."""
    ppo_steps: dict[str, int] = field(default_factory=dict)
    """Fig. 3: PPO's training steps per task."""
    taus: dict[str, tuple[float, ...]] = field(default_factory=dict)
    """Fig. 4: the thresholds swept per dense task."""
    fig4_iterations: dict[str, int] = field(default_factory=dict)
    sticky_episodes: int = 100

    def __post_init__(self) -> None:
        problems = field_problems(
            {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}, SCALE_FIELDS
        )
        for name in ("iterations", "ppo_steps", "fig4_iterations"):
            for key, value in getattr(self, name).items():
                problem = POSITIVE.problem(value)
                if problem is not None:
                    problems.append(f"{name}[{key!r}] {problem}")
        for key, values in self.taus.items():
            if not isinstance(values, tuple) or not values:
                problems.append(f"taus[{key!r}] must be a non-empty list of numbers")
                continue
            problems += [
                f"taus[{key!r}] {problem}"
                for problem in (Field("float").problem(v) for v in values)
                if problem is not None
            ]
        if problems:
            raise NNPolicyError("sweep scale: " + "; ".join(problems))


def scale_from_json(path: Path) -> Scale:
    """A custom sweep size from a JSON object with ``Scale``'s fields (missing ones: QUICK's)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise NNPolicyError(f"cannot read the scale file {path}: {error}") from None
    known = {f.name for f in dataclasses.fields(Scale)}
    if not isinstance(data, dict) or set(data) - known:
        extra = sorted(set(data) - known) if isinstance(data, dict) else []
        raise NNPolicyError(
            f"{path} must be a JSON object with the fields {', '.join(sorted(known))}"
            + (f"; unknown: {', '.join(extra)}" if extra else "")
        )
    if isinstance(data.get("taus"), dict):
        data["taus"] = {
            task: tuple(values) if isinstance(values, list) else values
            for task, values in data["taus"].items()
        }
    merged = {**{f.name: getattr(QUICK, f.name) for f in dataclasses.fields(Scale)}, **data}
    if not isinstance(merged["iterations"], dict):
        raise NNPolicyError(f"{path}: iterations must be an object of task: iterations")
    missing = sorted(set(FIG2_TASKS) - set(merged["iterations"]))
    if missing:
        raise NNPolicyError(f"{path}: iterations lacks {', '.join(missing)}")
    try:
        return Scale(**merged)
    except NNPolicyError as error:
        raise NNPolicyError(f"{path}: {error}") from None


SCALE_FIELDS = {
    "seeds": Field("int", minimum=1, maximum=1000),
    "iterations": Field("dict"),
    "train_episodes": COUNT,
    "eval_episodes": COUNT,
    "capped_buffer": POSITIVE,
    "ppo_steps": Field("dict"),
    "taus": Field("dict"),
    "fig4_iterations": Field("dict"),
    "sticky_episodes": POSITIVE,
}


FULL = Scale(
    seeds=5,
    iterations={
        "SparseReacher": 30,
        "SparseHalfCheetah": 15,
        "SparseCartpoleSwingup": 20,
        "SparseDoublePendulum": 15,
        "SparseMountainCar": 15,
    },
    ppo_steps={"Reacher": 50_000, "HalfCheetah": 50_000},
    taus={
        "DenseReacher": (-40.0, -30.0, -20.0, -15.0, -10.0, -7.0),
        "DenseHalfCheetah": (-300.0, -200.0, -100.0, 0.0, 100.0),
    },
    fig4_iterations={"DenseReacher": 20, "DenseHalfCheetah": 6},
)

QUICK = Scale(
    seeds=2,
    iterations={
        "SparseReacher": 6,
        "SparseHalfCheetah": 3,
        "SparseCartpoleSwingup": 3,
        "SparseDoublePendulum": 3,
        "SparseMountainCar": 3,
    },
    train_episodes=30,
    eval_episodes=30,
    capped_buffer=20_000,
    ppo_steps={"Reacher": 4096, "HalfCheetah": 4096},
    taus={"DenseReacher": (-40.0, -25.0, -15.0), "DenseHalfCheetah": (-300.0, -200.0, -100.0)},
    fig4_iterations={"DenseReacher": 4, "DenseHalfCheetah": 2},
    sticky_episodes=50,
)


@dataclass(frozen=True)
class RunRequest:
    """One run of a sweep: an NN policy trained with ``nnpolicy train``, or a PPO baseline."""

    name: str
    """Folder under ``runs/``, unique in the sweep (e.g. ``fig2/SparseReacher/nn1/seed0``)."""
    experiment: str
    task: str
    variant: str
    seed: int
    env_id: str
    policy: str
    """``nn1``, ``nn2`` or ``ppo``."""
    config: NNConfig
    iterations: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    sticky: tuple[float, ...] = ()
    """Evaluate the final policy with these sticky-action probabilities (Table 1)."""
    sticky_episodes: int = 100
    ppo_steps: int = 0
    search_check: bool = False
    """Evaluate the final policy again with exact search over the same keys (``search.json``)."""

    @property
    def cost(self) -> float:
        """Rough environment steps the run takes, to weigh the progress estimate."""
        if self.policy == "ppo":
            return 3.0 * self.ppo_steps  # learning costs more than collecting
        spec = TASKS_BY_NAME.get(self.task)
        horizon = spec.max_episode_steps if spec is not None else 500
        episodes = self.config.train_episodes + self.config.eval_episodes
        return float(self.iterations * episodes * horizon)


def _nn(scale: Scale, seed: int, **overrides: Any) -> NNConfig:
    return NNConfig(
        train_episodes=scale.train_episodes,
        eval_episodes=scale.eval_episodes,
        seed=seed,
        **overrides,
    )


def paper_suite(scale: Scale, only: tuple[str, ...] = EXPERIMENTS) -> list[RunRequest]:
    """Every run the chosen experiments need, without duplicates, longest first."""
    unknown = sorted(set(only) - set(EXPERIMENTS))
    if unknown:
        raise NNPolicyError(
            f"unknown experiments {', '.join(unknown)}; choose from {', '.join(EXPERIMENTS)}"
        )
    requests: dict[str, RunRequest] = {}

    def add(request: RunRequest) -> None:
        previous = requests.get(request.name)
        if previous is not None and previous.sticky and not request.sticky:
            return
        requests[request.name] = request

    seeds = range(scale.seeds)
    fig2_tasks: tuple[str, ...] = FIG2_TASKS if ("fig2" in only or "fig3" in only) else ()
    if "table1" in only and not fig2_tasks:
        fig2_tasks = ("SparseReacher",)
    for task in fig2_tasks:
        variants: list[tuple[str, str, dict[str, Any]]] = [("nn1", "nn1", {}), ("nn2", "nn2", {})]
        if task == "SparseCartpoleSwingup":
            variants.append(("nn2-repeat4", "nn2", {"action_repeat": 4}))
        if task == "SparseHalfCheetah":
            variants.append(("nn2-capped", "nn2", {"buffer_size": scale.capped_buffer}))
        for variant, policy, overrides in variants:
            for seed in seeds:
                sticky = STICKY_LEVELS if ("table1" in only and task == "SparseReacher") else ()
                add(
                    RunRequest(
                        name=f"fig2/{task}/{variant}/seed{seed}",
                        experiment="fig2",
                        task=task,
                        variant=variant,
                        seed=seed,
                        env_id=f"nnpolicy/{task}-v0",
                        policy=policy,
                        config=_nn(scale, seed, **overrides),
                        iterations=scale.iterations[task],
                        sticky=sticky,
                        sticky_episodes=scale.sticky_episodes,
                    )
                )
    if "fig3" in only:
        for task, steps in scale.ppo_steps.items():
            settings = [
                ("ppo-penalty", f"nnpolicy/Dense{task}-v0", {}),
                ("ppo-no-penalty", f"nnpolicy/Dense{task}-v0", NO_PENALTY[task]),
                ("ppo-sparse", f"nnpolicy/Sparse{task}-v0", {}),
            ]
            for variant, env_id, kwargs in settings:
                for seed in seeds:
                    add(
                        RunRequest(
                            name=f"fig3/{task}/{variant}/seed{seed}",
                            experiment="fig3",
                            task=task,
                            variant=variant,
                            seed=seed,
                            env_id=env_id,
                            policy="ppo",
                            config=_nn(scale, seed),
                            env_kwargs=kwargs,
                            ppo_steps=steps,
                        )
                    )
    if "fig4" in only:
        for task, taus in scale.taus.items():
            for tau in taus:
                for seed in seeds:
                    add(
                        RunRequest(
                            name=f"fig4/{task}/tau{tau:g}/seed{seed}",
                            experiment="fig4",
                            task=task,
                            variant=f"tau={tau:g}",
                            seed=seed,
                            env_id=f"nnpolicy/{task}-v0",
                            policy="nn1",
                            config=_nn(scale, seed, threshold=tau),
                            iterations=scale.fig4_iterations[task],
                        )
                    )
    # Longest first: a pool then finishes the sweep soonest.
    return sorted(requests.values(), key=lambda r: -r.cost)


NO_PENALTY = {"Reacher": {"reward_control_weight": 0.0}, "HalfCheetah": {"ctrl_cost_weight": 0.0}}
