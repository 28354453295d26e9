"""Beyond the paper: options that go past its policies, each beside the paper's variant.

Each ``Comparison`` is one row of the report's beyond section: a setting of NN-1 or NN-2 on one
task, run on the same seeds as the paper's variant of its group (the variant named ``paper``), so
that the difference is paired by seed. ``nnpolicy reproduce --only beyond`` runs them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.presets import KEY_STD, OU_FIRST, OU_HALF, OU_HALF_RETURN

PAPER = "paper"
"""The variant of a group that is the paper's own, the baseline of the others."""
MEASURES = {"success": "eval_success_rate", "return": "eval_return_mean"}
"""What a group compares, and the metrics column it reads."""


@dataclass(frozen=True)
class Comparison:
    """One setting of a group, compared with the group's paper variant on the same seeds."""

    group: str
    """What the group asks, as the report's heading names it (e.g. ``the first success``)."""
    task: str
    """A registered task's name (``SparseMountainCar``, ``DenseReacher``)."""
    policy: str
    variant: str
    """A short name, unique in its group; ``paper`` is the group's baseline."""
    question: str
    """What changes, in words."""
    iterations: int
    overrides: dict[str, Any] = field(default_factory=dict)
    """``NNConfig`` fields that differ from the defaults."""
    measure: str = "success"
    """success: evaluation success; return: mean evaluation return (the dense tasks)."""
    sticky: tuple[float, ...] = ()
    """Also evaluate the final policy with these sticky-action chances (as Table 1)."""

    @property
    def policy_name(self) -> str:
        """``NN-1`` or ``NN-2``, as the report writes them."""
        return _name(self.policy)

    def __post_init__(self) -> None:
        if self.measure not in MEASURES:
            raise NNPolicyError(
                f"comparison {self.variant}: measure must be one of {', '.join(MEASURES)}"
            )


OU_FIRST_TEXT = "while the buffer is empty: OU alone at sigma 1, dt 1, not uniform actions"
"""What ``OU_FIRST`` changes, in the report's words."""
NO_FLOOR = -1e9
"""A threshold below any return: with top-k, the buffer holds the best k episodes from the start."""
STICKY = (0.05, 0.25, 0.5)
"""Table 1's sticky-action chances, asked of the retrieval comparisons' final policies."""


def _name(policy: str) -> str:
    return policy.upper().replace("NN", "NN-")


def _first_success(task: str, policy: str, iterations: int) -> tuple[Comparison, ...]:
    group = "the first success"
    return (
        Comparison(group, task, policy, PAPER, f"the paper's {_name(policy)}", iterations),
        Comparison(
            group,
            task,
            policy,
            "ou-first",
            OU_FIRST_TEXT,
            iterations,
            OU_FIRST,
        ),
        Comparison(
            group,
            task,
            policy,
            "ou-half",
            "while the buffer is empty: half of the episodes as ou-first, half uniform",
            iterations,
            OU_HALF,
        ),
        Comparison(
            group,
            task,
            policy,
            "ou-half-return",
            "ou-half, and half of the episodes first return to an archived novel state",
            iterations,
            OU_HALF_RETURN,
        ),
    )


def _climbing(task: str, tau: float, k: int, iterations: int) -> tuple[Comparison, ...]:
    group = "a threshold that climbs"
    top_k = {"threshold": NO_FLOOR, "threshold_rule": "top-k", "threshold_k": k}
    text = f"the buffer keeps its {k} best episodes; the bar rises to the {k}th's return"
    return (
        Comparison(
            group,
            task,
            "nn1",
            PAPER,
            f"the paper's NN-1 at Fig. 4's best fixed tau, {tau:g}",
            iterations,
            {"threshold": tau},
            measure="return",
        ),
        Comparison(group, task, "nn1", "top-k", text, iterations, top_k, measure="return"),
        Comparison(group, task, "nn2", "top-k-nn2", text, iterations, top_k, measure="return"),
    )


def _retrieval(
    task: str,
    policy: str,
    iterations: int,
    options: dict[str, tuple[str, dict[str, Any]]],
    protocol: dict[str, Any] | None = None,
) -> tuple[Comparison, ...]:
    """The paper's variant and each option on ``task``; ``protocol`` (an action repeat) is
    shared by all of them, the paper's variant included.
    """
    group = f"retrieval under drift and sticky actions, {_name(policy)}"
    shared = protocol or {}
    baseline = f"the paper's {_name(policy)}" + (
        f", action repeat {shared['action_repeat']}" if "action_repeat" in shared else ""
    )
    return tuple(
        Comparison(
            group, task, policy, variant, text, iterations, {**shared, **overrides}, sticky=STICKY
        )
        for variant, (text, overrides) in {PAPER: (baseline, {}), **options}.items()
    )


UNTIL_SUCCESS_TEXT = "each admitted episode stored only up to its success (--until-success)"
STORING = "storing up to the success"
"""The group of ``_storing``: the paper's variants as Fig. 2 runs them, so that the paper's
runs of the committed Fig. 2 serve as its baseline (``FIG2_BASELINES``)."""


def _storing(
    task: str, policy: str, iterations: int, protocol: dict[str, Any] | None = None
) -> tuple[Comparison, ...]:
    """The paper's variant as Fig. 2 runs it on ``task``, and the same storing each admitted
    episode only up to its success; ``protocol`` (an action repeat, Half-Cheetah's graph
    index) is shared by both.
    """
    group = f"{STORING}, {_name(policy)}"
    shared = protocol or {}
    return (
        Comparison(group, task, policy, PAPER, f"the paper's {_name(policy)}", iterations, shared),
        Comparison(
            group,
            task,
            policy,
            "until-success",
            UNTIL_SUCCESS_TEXT,
            iterations,
            {**shared, "until_success": True},
        ),
    )


RELIABLE = (
    "replay the most reliable of the 5 nearest episodes (optimistic counts)",
    {"choose": "reliable"},
)
RELIABLE_PRUNED = (
    "reliable, and episodes replayed 4 times or more that succeed in under half leave the buffer",
    {"choose": "reliable", "prune_unreliable": 0.5},
)
NN2_OPTIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "key-std": ("each key dimension divided by its spread", KEY_STD),
    "key-std-k3": (
        "key-std, and the 3 nearest histories' actions weighted by inverse distance",
        {**KEY_STD, "neighbours": 3},
    ),
    "key-std-k5-mean": (
        "key-std, and the plain mean of the 5 nearest histories' actions",
        {**KEY_STD, "neighbours": 5, "weighting": "uniform"},
    ),
    "key-std-decay": (
        "key-std, and each older observation of the history weighted by half the newer's",
        {**KEY_STD, "history_decay": 0.5},
    ),
    "key-std-decay-k5-mean": (
        "key-std-decay, and the plain mean of the 5 nearest histories' actions",
        {**KEY_STD, "history_decay": 0.5, "neighbours": 5, "weighting": "uniform"},
    ),
}
"""NN-2's retrieval options, each beside the paper's NN-2."""

COMPARISONS: tuple[Comparison, ...] = (
    # the two tasks the paper's exploration never solves, then the three it does
    *_first_success("SparseMountainCar", "nn2", 30),
    *_first_success("SparseCartpoleSwingup", "nn2", 30),
    *_first_success("SparseReacher", "nn2", 20),
    *_first_success("SparseHalfCheetah", "nn1", 8),
    *_first_success("SparseDoublePendulum", "nn2", 15),
    *_climbing("DenseReacher", -33.5, 100, 100),
    *_climbing("DenseHalfCheetah", -124.0, 10, 10)[:2],  # NN-2 here costs an hour a seed
    *_retrieval(
        "SparseReacher",
        "nn1",
        60,
        {
            "replan-drift": (
                "closed loop: re-retrieve any stored step once 5 away from the followed one",
                {"replan_drift": 5.0},
            ),
            "reliable": RELIABLE,
            "reliable-pruned": RELIABLE_PRUNED,
            "least-effort": (
                "replay the one of smallest mean action norm among the 5 nearest episodes",
                {"choose": "least-effort"},
            ),
            "replace-within": (
                "a new success replaces the nearest stored one (within 0.05) of more effort",
                {"replace_within": 0.05},
            ),
        },
    ),
    *_retrieval("SparseReacher", "nn2", 30, NN2_OPTIONS),
    *_retrieval(
        "SparseHalfCheetah",
        "nn1",
        20,
        {
            "replan-drift": (
                "closed loop: re-retrieve any stored step once 1 away from the followed one",
                {"replan_drift": 1.0},
            ),
            "reliable": RELIABLE,
            "reliable-pruned": RELIABLE_PRUNED,
        },
    ),
    *_retrieval(
        "SparseCartpoleSwingup",
        "nn1",
        40,
        {"reliable": RELIABLE, "reliable-pruned": RELIABLE_PRUNED},
        {"action_repeat": 4},
    ),
    *_retrieval(
        "SparseCartpoleSwingup",
        "nn2",
        40,
        {
            **{k: NN2_OPTIONS[k] for k in ("key-std", "key-std-k3", "key-std-decay")},
            "decay": (
                "each older observation of the history weighted by half the newer's",
                {"history_decay": 0.5},
            ),
            "history-1": ("the key is the current observation alone", {"history": 1}),
            "ou-first": (
                OU_FIRST_TEXT,
                OU_FIRST,
            ),
        },
        {"action_repeat": 4},
    ),
    # Fig. 2's iterations, so that its committed paper runs are the baselines
    *_storing("SparseReacher", "nn2", 60),
    *_storing("SparseHalfCheetah", "nn2", 25, {"index": "hnsw"}),
    *_storing("SparseCartpoleSwingup", "nn2", 40, {"action_repeat": 4}),
    *_storing("SparseDoublePendulum", "nn2", 15),
    *_storing("SparseReacher", "nn1", 100),
    *_storing("SparseHalfCheetah", "nn1", 40),
    *_storing("SparseDoublePendulum", "nn1", 15),
)
"""Every comparison of ``nnpolicy reproduce --only beyond``, in the report's order."""

FIG2_BASELINES = {
    ("SparseReacher", "nn2"): "nn2",
    ("SparseHalfCheetah", "nn2"): "nn2",
    ("SparseCartpoleSwingup", "nn2"): "nn2-repeat4",
    ("SparseDoublePendulum", "nn2"): "nn2",
    ("SparseReacher", "nn1"): "nn1",
    ("SparseHalfCheetah", "nn1"): "nn1",
    ("SparseDoublePendulum", "nn1"): "nn1",
}
"""The storing group's paper variant per (task, policy): the Fig. 2 variant whose committed
runs (``runs/fig2/TASK/VARIANT``) have the same settings and iterations."""


def check_comparisons(comparisons: tuple[Comparison, ...]) -> None:
    """Refuse groups without their paper variant and variants named twice."""
    seen: set[tuple[str, str, str]] = set()
    groups = {(c.group, c.task) for c in comparisons}
    for comparison in comparisons:
        key = (comparison.group, comparison.task, comparison.variant)
        if key in seen:
            raise NNPolicyError(f"comparison {key} is listed twice")
        seen.add(key)
    for group, task in sorted(groups):
        if (group, task, PAPER) not in seen:
            raise NNPolicyError(f"the group {group!r} on {task} has no {PAPER!r} variant")


def slug(group: str) -> str:
    """A group's name as a folder name (``the first success``: ``first-success``)."""
    words = group.removeprefix("the ").removeprefix("a ").lower()
    return re.sub(r"[^a-z0-9]+", "-", words).strip("-")


def run_name(comparison: Comparison, seed: int) -> str:
    """The run's folder under ``runs/``."""
    return f"beyond/{slug(comparison.group)}/{comparison.task}/{comparison.variant}/seed{seed}"


def comparison_of(name: str) -> Comparison | None:
    """The comparison whose run folder is ``name`` (any seed), if one is listed."""
    prefix = name.rsplit("/seed", 1)[0]
    for comparison in COMPARISONS:
        if run_name(comparison, 0).rsplit("/seed", 1)[0] == prefix:
            return comparison
    return None


def listed_order(group: str, task: str) -> int:
    """Where a group first appears in ``COMPARISONS`` (the report's order)."""
    listed = [(c.group, c.task) for c in COMPARISONS]
    return listed.index((group, task)) if (group, task) in listed else len(listed)
