"""The ablation study: which protocol choices move NN-1 and NN-2 away from the paper's numbers.

Each ``Ablation`` is one setting changed from the protocol's defaults on one task and policy,
run on the same seeds as the baseline; ``nnpolicy ablate`` runs them all (finished runs are
kept, interrupted ones resume) and writes ``ablations.md`` with intervals over seeds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.policies import NNConfig


@dataclass(frozen=True)
class Ablation:
    """One setting changed from the defaults, on one task and policy."""

    task: str
    policy: str
    variant: str
    """A short name; ``default`` is the protocol as ``nnpolicy reproduce`` runs it."""
    question: str
    """What the comparison with the default answers."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """``NNConfig`` fields that differ from the defaults."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    iterations: int | None = None
    """Run longer than the group's iterations (to see where a curve flattens); the comparison
    with the default is made at the group's iterations."""
    search_check: bool = False
    """Also evaluate each final policy with exact search over its keys (``search.json``)."""
    seeds: int | None = None
    """Fewer seeds than the study's (the first ones), for a setting too slow for all."""


@dataclass(frozen=True)
class Study:
    """The ablations and how long each is run."""

    seeds: int
    iterations: dict[tuple[str, str], int]
    """Iterations per (task, policy): long enough for the default's curve to flatten."""
    ablations: tuple[Ablation, ...]
    train_episodes: int = 100
    eval_episodes: int = 100


def _standard(task: str, policy: str) -> list[Ablation]:
    return [
        Ablation(task, policy, "default", "the protocol as reproduced (OU, dt 0.01, per batch)"),
        Ablation(task, policy, "ou-dt1", "OU with per-step theta (dt 1)", {"ou_dt": 1.0}),
        Ablation(task, policy, "gaussian", "Gaussian noise instead of OU", {"noise": "gaussian"}),
    ]


ABLATIONS: tuple[Ablation, ...] = (
    *_standard("SparseReacher", "nn1"),
    Ablation(
        "SparseReacher",
        "nn1",
        "per-episode",
        "buffer updated after every episode, as the paper's sequential description",
        {"batch_episodes": 1},
    ),
    Ablation(
        "SparseReacher",
        "nn1",
        "key-std",
        "each key dimension divided by its spread over initial observations",
        {"key_scale": "std"},
    ),
    Ablation("SparseReacher", "nn2", "default", "the protocol as reproduced"),
    Ablation(
        "SparseReacher", "nn2", "gaussian", "Gaussian noise instead of OU", {"noise": "gaussian"}
    ),
    Ablation(
        "SparseReacher",
        "nn2",
        "key-std",
        "each key dimension divided by its spread over random episodes",
        {"key_scale": "std"},
    ),
    Ablation("SparseReacher", "nn2", "history1", "the current observation only", {"history": 1}),
    Ablation("SparseReacher", "nn2", "history8", "eight observations", {"history": 8}),
    Ablation("SparseHalfCheetah", "nn1", "default", "the protocol as reproduced", iterations=30),
    Ablation(
        "SparseHalfCheetah",
        "nn1",
        "gaussian",
        "Gaussian noise instead of OU",
        {"noise": "gaussian"},
    ),
    Ablation(
        "SparseHalfCheetah",
        "nn1",
        "horizon500",
        "VIME's 500-step horizon instead of Gymnasium's 1000",
        {"max_episode_steps": 500},
    ),
    Ablation(
        "SparseHalfCheetah",
        "nn2",
        "default",
        "the protocol as first reproduced (`--index auto-ivf`: exact search below 10,000 "
        "tuples, the inverted file above, as `--index auto` was before its recall floor); each "
        "final policy evaluated with both searches",
        {"index": "auto-ivf"},
        search_check=True,
        seeds=3,  # about 35 s an iteration and 10 minutes of exact search per seed on one core
    ),
    Ablation(
        "SparseHalfCheetah",
        "nn2",
        "hnsw",
        "trained and evaluated with faiss's graph index from the first tuple on (`--index "
        "hnsw`), as the reproduction now runs it",
        {"index": "hnsw"},
        seeds=3,
    ),
    Ablation(
        "SparseCartpoleSwingup",
        "nn2",
        "default",
        "the protocol as reproduced (action repeat 4, as the paper's)",
        {"action_repeat": 4},
        iterations=40,
    ),
    Ablation(
        "SparseCartpoleSwingup",
        "nn2",
        "key-std",
        "each key dimension divided by its spread over random episodes",
        {"action_repeat": 4, "key_scale": "std"},
    ),
)

FULL_STUDY = Study(
    seeds=5,
    iterations={
        ("SparseReacher", "nn1"): 60,
        ("SparseReacher", "nn2"): 30,
        ("SparseHalfCheetah", "nn1"): 15,
        ("SparseHalfCheetah", "nn2"): 15,
        ("SparseCartpoleSwingup", "nn2"): 20,
    },
    ablations=ABLATIONS,
)
QUICK_STUDY = dataclasses.replace(
    FULL_STUDY,
    seeds=2,
    iterations={key: 3 for key in FULL_STUDY.iterations},
    train_episodes=20,
    eval_episodes=20,
)


def study_requests(study: Study) -> list[RunRequest]:
    """One run per ablation and seed, longest first."""
    requests = []
    for ablation in study.ablations:
        key = (ablation.task, ablation.policy)
        if key not in study.iterations:
            raise NNPolicyError(
                f"the study sets no iterations for {ablation.task} {ablation.policy}"
            )
        for seed in range(min(study.seeds, ablation.seeds or study.seeds)):
            config = NNConfig().with_options(
                train_episodes=study.train_episodes,
                eval_episodes=study.eval_episodes,
                seed=seed,
                **ablation.overrides,
            )
            requests.append(
                RunRequest(
                    name=f"ablation/{ablation.task}/{ablation.policy}/{ablation.variant}/seed{seed}",
                    experiment="ablation",
                    task=ablation.task,
                    variant=f"{ablation.policy}/{ablation.variant}",
                    seed=seed,
                    env_id=f"nnpolicy/{ablation.task}-v0",
                    policy=ablation.policy,
                    config=config,
                    iterations=ablation.iterations or study.iterations[key],
                    env_kwargs=dict(ablation.env_kwargs),
                    search_check=ablation.search_check,
                )
            )
    return sorted(requests, key=lambda r: -r.cost)


def run_study(
    out: Path,
    study: Study,
    *,
    workers: int = 2,
    on_plan: Any = None,
    on_start: Any = None,
    on_done: Any = None,
) -> list[RunRequest]:
    """Run every ablation not yet finished in ``out`` (its runs and ``plan.json``)."""
    from nnpolicy.experiments.backends import check_workers, run_requests, write_plan
    from nnpolicy.experiments.reproduce import check_compatible, check_sweep_out
    from nnpolicy.files import locked

    check_workers(workers, "local")
    requests = study_requests(study)
    check_sweep_out(out)
    out.mkdir(parents=True, exist_ok=True)
    with locked(out):
        check_compatible(out, requests, force=False)
        write_plan(requests, out / "plan.json")
        if on_plan is not None:
            on_plan(requests)
        run_requests(requests, out / "runs", workers=workers, on_start=on_start, on_done=on_done)
    return requests


STUDIES = {"full": FULL_STUDY, "quick": QUICK_STUDY}
"""The studies ``nnpolicy ablate`` runs: the full one, and ``--quick``'s."""


def is_study(folder: Path) -> bool:
    """Whether ``folder`` holds an ablation study: a ``plan.json`` of ablation runs only."""
    import json

    try:
        records = json.loads((folder / "plan.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return (
        isinstance(records, list)
        and bool(records)
        and all(isinstance(r, dict) and r.get("experiment") == "ablation" for r in records)
    )


def study_of(folder: Path) -> Study:
    """The study (of ``STUDIES``) whose runs the ``plan.json`` in ``folder`` lists: the one
    with the most runs of the same names and training settings.
    """
    from nnpolicy.experiments.backends import read_plan, request_record
    from nnpolicy.experiments.reproduce import TRAINING_FIELDS

    planned = {r.name: request_record(r) for r in read_plan(folder / "plan.json")}

    def matching(study: Study) -> int:
        return sum(
            1
            for r in study_requests(study)
            if r.name in planned
            and all(planned[r.name][key] == request_record(r)[key] for key in TRAINING_FIELDS)
        )

    counts = {name: matching(study) for name, study in STUDIES.items()}
    best = max(counts, key=lambda name: counts[name])
    if counts[best] == 0:
        raise NNPolicyError(
            f"{folder} holds an ablation plan that matches neither the full study nor --quick's"
        )
    return STUDIES[best]
