"""The paper's experiments as data: which runs, with which settings, at which scale.

Each ``RunRequest`` becomes one folder under the sweep's ``runs/``; the report reads them back.
Fig. 2 and Table 1 share the Sparse Reacher runs (Table 1 evaluates their final policies with
sticky actions), and Fig. 3 reads the action norms of the Fig. 2 runs.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nnpolicy.envs.registry import TASKS, TASKS_BY_NAME
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import beyond, confirmation, selection
from nnpolicy.policies import NNConfig
from nnpolicy.validation import COUNT, POSITIVE, Field, field_problems

if TYPE_CHECKING:
    from nnpolicy.experiments.run_folder import RunSpec

EXPERIMENTS = ("fig2", "fig3", "fig4", "table1", "beyond", "selection", "confirmation")
PAPER_EXPERIMENTS = EXPERIMENTS[:4]
"""What ``nnpolicy reproduce`` runs unless ``--only`` names others: the paper's own."""
STICKY_LEVELS = (0.0, 0.05, 0.25, 0.5)
"""The sticky-action probabilities final policies are evaluated at (0 for reference): Table 1's,
and every probe's."""
FIG2_TASKS = tuple(task.name for task in TASKS if task.paper_task)
"""The paper's five sparse tasks, in the order the registry (and every report) lists them."""
GRAPH_SEARCH_TASKS = ("SparseHalfCheetah",)
"""Fig. 2 tasks whose NN-2 runs search faiss's graph (``index="hnsw"``) from the first tuple on.

On Half-Cheetah, at a million tuples, the inverted file finds the exact nearest history for
about 78% of the states NN-2 meets and the graph for 99%; the graph is the closer stand-in for
the paper's exact search (docs/results.md). ``index="auto"`` would search the inverted file
until its recall floor (at 160,000 tuples on some seeds there, docs/speed.md): the graph from
the first tuple on is what the committed report's runs searched."""


@dataclass(frozen=True)
class Scale:
    """How big the sweep is: seeds, iterations, episodes, parametric steps, thresholds."""

    seeds: int
    iterations: dict[str, int]
    """Fig. 2 iterations per task; a ``task/variant`` key (``SparseHalfCheetah/nn1``) sets one
    variant's apart."""
    train_episodes: int = 100
    eval_episodes: int = 100
    capped_buffer: int = 200_000
    """The cap of Half-Cheetah's capped NN-2 variant, in tuples."""
    ppo_steps: dict[str, int] = field(default_factory=dict)
    """Fig. 3: PPO's training steps per task (short names: ``Reacher``, ``CartpoleSwingup``)."""
    ppo_seeds: int | None = None
    """Fig. 3: PPO's seeds (the first ones), if fewer than ``seeds``."""
    taus: dict[str, tuple[float, ...]] = field(default_factory=dict)
    """Fig. 4: the thresholds swept per dense task, unless ``tau_quantiles`` places them."""
    fig4_iterations: dict[str, int] = field(default_factory=dict)
    tau_quantiles: tuple[float, ...] = ()
    """Fig. 4: place each dense task's thresholds at these quantiles of the returns of
    ``tau_episodes`` exploring episodes, measured before the sweep (``experiments.thresholds``)."""
    tau_episodes: int = 200
    sticky_episodes: int = 100
    beyond_iterations: int | None = None
    """Beyond the paper and the selection: cap every setting's iterations at this (None: each
    its own)."""

    def __post_init__(self) -> None:
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        problems = field_problems(values, SCALE_FIELDS)
        # The checks of keys and entries below read only the fields of the right kind.
        mapping: dict[str, Any] = {
            name: values[name] if SCALE_FIELDS[name].problem(values[name]) is None else {}
            for name in ("iterations", "ppo_steps", "taus", "fig4_iterations")
        }
        short_names = {task.removeprefix("Sparse") for task in FIG2_TASKS}
        problems += [
            f"ppo_steps[{key!r}]: unknown task; choose from {', '.join(sorted(short_names))}"
            for key in mapping["ppo_steps"]
            if key not in short_names
        ]
        for name in ("iterations", "ppo_steps", "fig4_iterations"):
            for key, value in mapping[name].items():
                problem = POSITIVE.problem(value)
                if problem is not None:
                    problems.append(f"{name}[{key!r}] {problem}")
        if not isinstance(self.tau_quantiles, tuple):
            problems.append(f"tau_quantiles must be a list of numbers, got {self.tau_quantiles!r}")
        for quantile in self.tau_quantiles if isinstance(self.tau_quantiles, tuple) else ():
            problem = Field("float", minimum=0.0, maximum=1.0).problem(quantile)
            if problem is not None:
                problems.append(f"tau_quantiles {problem}")
        if self.tau_quantiles and not self.fig4_iterations:
            problems.append("tau_quantiles needs fig4_iterations for the tasks to sweep")
        for key in mapping["iterations"]:
            task = key.split("/", 1)[0]
            if task not in FIG2_TASKS:
                problems.append(f"iterations[{key!r}]: unknown task {task!r}")
        dense_names = sorted(name for name in TASKS_BY_NAME if name.startswith("Dense"))
        problems += [
            f"fig4_iterations[{key!r}]: unknown task; choose from {', '.join(dense_names)}"
            for key in mapping["fig4_iterations"]
            if key not in dense_names
        ]
        for key, taus in mapping["taus"].items():
            if not isinstance(taus, tuple) or not taus:
                shown = list(taus) if isinstance(taus, tuple) else taus
                problems.append(f"taus[{key!r}] must be a non-empty list of numbers, got {shown!r}")
                continue
            if key not in mapping["fig4_iterations"] and isinstance(self.fig4_iterations, dict):
                problems.append(f"taus[{key!r}]: fig4_iterations has no {key!r}")
            problems += [
                f"taus[{key!r}] {problem}"
                for problem in (Field("float").problem(v) for v in taus)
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
    if isinstance(data.get("tau_quantiles"), list):
        data["tau_quantiles"] = tuple(data["tau_quantiles"])
    if isinstance(data.get("taus"), dict):
        data["taus"] = {
            task: tuple(values) if isinstance(values, list) else values
            for task, values in data["taus"].items()
        }
    merged = {**{f.name: getattr(QUICK, f.name) for f in dataclasses.fields(Scale)}, **data}
    if not isinstance(merged["iterations"], dict):
        raise NNPolicyError(
            f"{path}: iterations must be an object of task: iterations, "
            f"got {merged['iterations']!r}"
        )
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
    "ppo_seeds": Field("int", minimum=1, maximum=1000, optional=True),
    "taus": Field("dict"),
    "fig4_iterations": Field("dict"),
    "tau_episodes": POSITIVE,
    "sticky_episodes": POSITIVE,
    "beyond_iterations": Field("int", minimum=1, maximum=100_000, optional=True),
}


FULL = Scale(
    seeds=5,
    iterations={
        "SparseReacher": 60,
        "SparseReacher/nn1": 100,
        "SparseHalfCheetah": 20,
        "SparseHalfCheetah/nn1": 40,
        "SparseHalfCheetah/nn2": 25,
        "SparseCartpoleSwingup": 20,
        "SparseCartpoleSwingup/nn2-repeat4": 40,
        "SparseDoublePendulum": 15,
        "SparseMountainCar": 15,
    },
    ppo_steps={
        "Reacher": 200_000,
        "HalfCheetah": 300_000,
        "CartpoleSwingup": 200_000,
        "DoublePendulum": 100_000,
        "MountainCar": 100_000,
    },
    ppo_seeds=3,
    fig4_iterations={"DenseReacher": 20, "DenseHalfCheetah": 10},
    tau_quantiles=(0.25, 0.5, 0.75, 0.9, 0.99),
    tau_episodes=500,
)
"""The paper's experiments at the paper's 5 seeds. Iterations: past where the ablation study
found each default's curve flat (Reacher's NN-1 still gained at 60 and Half-Cheetah's NN-1 at
30), and Half-Cheetah's NN-2 until the reproduction's own curves were flat (25, capped 20)."""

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
    ppo_steps={task.removeprefix("Sparse"): 4096 for task in FIG2_TASKS},
    fig4_iterations={"DenseReacher": 4, "DenseHalfCheetah": 2},
    tau_quantiles=(0.5, 0.9, 0.99),
    tau_episodes=50,
    sticky_episodes=50,
    beyond_iterations=2,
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

    def spec(self) -> RunSpec:
        """The run folder's spec (``run_folder.RunSpec``) of an NN run: what its
        ``config.json`` holds.
        """
        from nnpolicy.experiments.run_folder import RunSpec

        return RunSpec(self.env_id, self.policy, self.config, self.iterations, self.env_kwargs)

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
    return NNConfig().with_options(
        train_episodes=scale.train_episodes,
        eval_episodes=scale.eval_episodes,
        seed=seed,
        **overrides,
    )


def check_experiments(only: tuple[str, ...]) -> None:
    """Refuse an experiment name that is not one of ``EXPERIMENTS``."""
    unknown = sorted(set(only) - set(EXPERIMENTS))
    if unknown:
        raise NNPolicyError(
            f"unknown experiments {', '.join(unknown)}; choose from {', '.join(EXPERIMENTS)}"
        )


def paper_suite(scale: Scale, only: tuple[str, ...] = PAPER_EXPERIMENTS) -> list[RunRequest]:
    """Every run the chosen experiments need, without duplicates, longest first."""
    check_experiments(only)
    unplaced = sorted(set(scale.fig4_iterations) - set(scale.taus)) if scale.tau_quantiles else []
    if "fig4" in only and unplaced:
        raise NNPolicyError(
            f"Fig. 4's thresholds for {', '.join(unplaced)} are placed on measured returns: "
            "pass the scale through experiments.thresholds.with_measured_thresholds first"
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
        if task in GRAPH_SEARCH_TASKS:
            variants = [
                (variant, policy, {**overrides, "index": "hnsw"} if policy == "nn2" else overrides)
                for variant, policy, overrides in variants
            ]
        sticky = STICKY_LEVELS if ("table1" in only and task == "SparseReacher") else ()
        for variant, policy, overrides in variants:
            iterations = scale.iterations.get(f"{task}/{variant}", scale.iterations[task])
            for request in _per_seed(
                scale,
                "fig2",
                (task, variant, policy),
                overrides,
                (iterations, sticky),
                functools.partial("fig2/{}/{}/seed{}".format, task, variant),
                capped=False,
            ):
                add(request)
    if "fig3" in only:
        ppo_seeds = range(min(scale.seeds, scale.ppo_seeds or scale.seeds))
        for task, steps in scale.ppo_steps.items():
            if task in NO_PENALTY:
                settings = [
                    ("ppo-penalty", f"nnpolicy/Dense{task}-v0", {}),
                    ("ppo-no-penalty", f"nnpolicy/Dense{task}-v0", NO_PENALTY[task]),
                    ("ppo-sparse", f"nnpolicy/Sparse{task}-v0", {}),
                ]
            else:  # rllab's dense rewards of the Box2D tasks carry no action penalty
                settings = [("ppo-no-penalty", f"nnpolicy/Dense{task}-v0", {})]
            for variant, env_id, kwargs in settings:
                for seed in ppo_seeds:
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
    if "beyond" in only:
        for request in beyond_requests(scale):
            add(request)
    if "selection" in only:
        for request in selection_requests(scale):
            add(request)
    if "confirmation" in only:
        for request in selection_requests(scale, confirmation.settings(), confirmation.SEEDS):
            add(request)
    # Longest first: a pool then finishes the sweep soonest.
    return sorted(requests.values(), key=lambda r: -r.cost)


NO_PENALTY = {"Reacher": {"reward_control_weight": 0.0}, "HalfCheetah": {"ctrl_cost_weight": 0.0}}


def beyond_requests(scale: Scale) -> list[RunRequest]:
    """The runs of every comparison beyond the paper (``experiments.beyond``), per seed."""
    beyond.check_comparisons(beyond.COMPARISONS)
    return [
        request
        for c in beyond.COMPARISONS
        for request in _per_seed(
            scale,
            "beyond",
            (c.task, c.variant, c.policy),
            c.overrides,
            (c.iterations, c.sticky),
            functools.partial(beyond.run_name, c),
        )
    ]


def selection_requests(
    scale: Scale,
    settings: tuple[selection.Setting, ...] | None = None,
    seeds: range | None = None,
) -> list[RunRequest]:
    """The runs of the recommended presets' selection (``experiments.selection``), per seed;
    or of other ``settings`` of its rows (the confirmation's) from the first of ``seeds`` on,
    as many seeds as the scale gives.
    """
    first = 0 if seeds is None else seeds.start
    return [
        request
        for s in (selection.SETTINGS if settings is None else settings)
        for request in _per_seed(
            scale,
            s.experiment,
            (s.row.task, s.variant, s.policy),
            s.overrides,
            (s.iterations, s.row.sticky),
            s.run_name,
            first_seed=first,
        )
    ]


def _per_seed(
    scale: Scale,
    experiment: str,
    what: tuple[str, str, str],
    overrides: dict[str, Any],
    how_long: tuple[int, tuple[float, ...]],
    name: Callable[[int], str],
    capped: bool = True,
    first_seed: int = 0,
) -> list[RunRequest]:
    """One setting's run on each of the scale's seeds (``first_seed`` on): ``what`` is its
    (task, variant, policy), ``how_long`` its (iterations, sticky chances); with ``capped``
    the scale's ``beyond_iterations`` caps the iterations.
    """
    (task, variant, policy), (iterations, sticky) = what, how_long
    return [
        RunRequest(
            name=name(seed),
            experiment=experiment,
            task=task,
            variant=variant,
            seed=seed,
            env_id=f"nnpolicy/{task}-v0",
            policy=policy,
            config=_nn(scale, seed, **overrides),
            iterations=min(iterations, scale.beyond_iterations or iterations)
            if capped
            else iterations,
            sticky=sticky,
            sticky_episodes=scale.sticky_episodes,
        )
        for seed in range(first_seed, first_seed + scale.seeds)
    ]
