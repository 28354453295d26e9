"""The options beyond the paper, one typed group per part of the method they change.

Every group is absent from an ``NNConfig`` by default, and an absent group is the paper's
behaviour: ``NNConfig()`` is the paper's NN-1 and NN-2. Each field carries its command-line
name (``flag``, the name ``nnpolicy train --FLAG`` and JSON option lists use), its help text
and its rule (``nnpolicy.validation.Field``) in its metadata, so that the flags, their help,
the checks and the docs all read one declaration.

This module is a leaf: it imports nothing of the policies, so anything may import it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from nnpolicy.index import INDEX_KINDS
from nnpolicy.rollout.make import SIMULATORS
from nnpolicy.validation import BIG, Field

NOISE_KINDS = ("ou", "gaussian", "none", "coloured")
THRESHOLD_RULES = ("fixed", "top-k")
SUCCESS_SIGNALS = ("return", "info")
WEIGHTINGS = ("inverse-distance", "uniform")
CHOICE_RULES = ("nearest", "reliable", "least-effort")
KEY_SCALES = ("none", "std")
PRUNE_AFTER_REPLAYS = 4
"""prune_unreliable judges a stored episode once it was replayed this many times."""


def option(default: Any, help: str, rule: Field, flag: str | None = None) -> Any:
    """A dataclass field with its help text, its rule and its flag name (default: its name)."""
    return dataclasses.field(
        default=default, metadata={"help": " ".join(help.split()), "rule": rule, "flag": flag}
    )


def group(cls: type, title: str, switch: tuple[str, Any, Any] | None = None, help: str = "") -> Any:
    """A field that holds an option group of class ``cls``, absent (None) by default.

    ``switch``: the flag that turns the group on, as (flag, its value when the group is
    absent, its value when present); None for that value where the flag is a field of the
    group. Without one, the group is present when any of its flags is set away from its
    default.
    """
    metadata = {"group": cls, "title": title, "switch": switch, "help": " ".join(help.split())}
    return dataclasses.field(default=None, metadata=metadata)


def flag_of(field: dataclasses.Field[Any]) -> str:
    """The command-line name of a field (underscores; ``--`` and dashes are the parser's)."""
    return field.metadata.get("flag") or field.name


@dataclass(frozen=True)
class EmptyBufferNoise:
    """While the buffer is empty, explore with the noise process alone, not uniform actions.

    Exploring episodes take the centre of the action space plus the noise process (at
    ``sigma``, held as ``Hold`` holds it, clipped to the action space). Once an episode is
    stored, exploration is the retrieved action plus the noise at ``noise_sigma``, as always.
    Evaluation with an empty buffer still takes uniform random actions.
    """

    sigma: float | None = option(
        None,
        "empty_buffer noise: the noise's sigma while the buffer is empty; unset uses noise_sigma.",
        Field("float", minimum=0.0, maximum=1e3, optional=True),
        flag="empty_buffer_sigma",
    )
    share: float = option(
        1.0,
        "empty_buffer noise: the chance that an exploring episode takes the noise alone while "
        "the buffer is empty (a draw from a sixth generator of the episode's own); the others "
        "take uniform random actions, as the paper's. 1: every one.",
        Field("float", minimum=0.0, maximum=1.0),
        flag="empty_buffer_share",
    )
    ou_dt: float | None = option(
        None,
        "empty_buffer noise with noise ou: the OU process's time step while the buffer is "
        "empty; unset uses ou_dt.",
        Field("float", above=0.0, maximum=1e3, optional=True),
        flag="empty_buffer_ou_dt",
    )


@dataclass(frozen=True)
class Archive:
    """Return-then-explore while the buffer is empty (``nnpolicy.policies.archive``).

    Keep the ``size`` exploring episodes that reached the most novel states (1 / sqrt(count)
    of the rarest coarse cell of the normalised observation space they visited), and start a
    share of the exploring episodes by replaying, open loop, the nearest archived episode's
    actions up to its rarest cell. Evaluation is unaffected.
    """

    size: int = option(
        100,
        "Return-then-explore while the buffer is empty: how many of the most novel exploring "
        "episodes the archive keeps; 0: no archive (the paper).",
        Field("int", minimum=1, maximum=10_000),
        flag="archive_size",
    )
    share: float = option(
        0.5,
        "archive_size above 0: the chance that an exploring episode returns first, once the "
        "archive holds an episode.",
        Field("float", minimum=0.0, maximum=1.0),
        flag="archive_share",
    )
    cell: float = option(
        0.5,
        "archive_size above 0: the width of a cell in each observation dimension, in that "
        "dimension's standard deviation over random episodes (measured from the seed).",
        Field("float", above=0.0, maximum=1e3),
        flag="archive_cell",
    )


@dataclass(frozen=True)
class Exploration:
    """Exploration beyond the paper's: other noise, held actions, and what to do while the
    buffer is empty (the paper: OU noise around the retrieved action, uniform random actions
    while nothing is stored).
    """

    noise: str = option(
        "ou",
        "Exploration noise while collecting: ou (Ornstein-Uhlenbeck, the paper), gaussian, "
        "none, or coloured (Gaussian with a 1/f^noise_beta power spectrum over the episode).",
        Field("str", choices=NOISE_KINDS),
    )
    noise_beta: float = option(
        1.0,
        "coloured: exponent beta of the 1/f^beta spectrum (1 pink, 0 white, 2 brown).",
        Field("float", minimum=0.0, maximum=4.0),
    )
    repeat_min: int = option(
        1,
        "Shortest hold of an exploration action (see explore_repeat_max).",
        Field("int", minimum=1, maximum=10_000),
        flag="explore_repeat_min",
    )
    repeat_max: int = option(
        1,
        "While exploring, hold each random action (empty buffer) and each noise value for a "
        "number of steps drawn uniformly from explore_repeat_min to this, inclusive, afresh for "
        "every hold; 1 holds nothing. Evaluation is unaffected.",
        Field("int", minimum=1, maximum=10_000),
        flag="explore_repeat_max",
    )
    empty_buffer: EmptyBufferNoise | None = group(
        EmptyBufferNoise,
        "exploration",
        switch=("empty_buffer", "uniform", "noise"),
        help="What training episodes do while the buffer is empty: uniform (uniform random "
        "actions, the paper) or noise (the centre of the action space plus the noise process, "
        "at empty_buffer_sigma, held as explore_repeat holds it, clipped to the action space).",
    )
    """While the buffer is empty: the noise process alone (absent: uniform random actions)."""
    archive: Archive | None = group(Archive, "exploration", switch=("archive_size", 0, None))
    """Return-then-explore while the buffer is empty (absent: none)."""


@dataclass(frozen=True)
class Admission:
    """Which finished exploring episodes enter the buffer, and how much experience is spent."""

    success: str = option(
        "return",
        "What makes an episode successful, for the buffer and for the metrics: return (its "
        "return is >= tau, the paper) or info (the environment's info['is_success'] held on "
        "any step; tau is then unused, and an environment that gives no is_success is refused).",
        Field("str", choices=SUCCESS_SIGNALS),
    )
    rule: str = option(
        "fixed",
        "fixed: the bar for entering the buffer is tau throughout (the paper). top-k: after each "
        "batch the buffer keeps its threshold_k highest-return episodes (equal returns: the "
        "newest stay), the others leave it, and the bar becomes the higher of itself and the "
        "return of the k-th best stored episode once k are stored; an episode enters when its "
        "return is >= the bar at the start of its batch.",
        Field("str", choices=THRESHOLD_RULES),
        flag="threshold_rule",
    )
    k: int = option(
        10,
        "top-k: how many episodes the buffer keeps (its best).",
        Field("int", minimum=1, maximum=BIG),
        flag="threshold_k",
    )
    train_steps: int | None = option(
        None,
        "Unset: an iteration explores train_episodes episodes (the paper). A number makes it a "
        "budget of experience instead: an iteration explores batches of up to batch_episodes "
        "episodes, each batch only as many as would fit in the steps left were each to run its "
        "full horizon, until not one would. It must be at least one horizon.",
        Field("int", minimum=1, maximum=BIG, optional=True),
    )
    until_success: bool = option(
        False,
        "Store each admitted episode only up to its success: its steps until the return first "
        "reaches tau, not the ones after, which the threshold never judged (NN-1 then replays "
        "the stored steps and issues the centre action past them). Not with success info or "
        "threshold_rule top-k.",
        Field("bool"),
    )


@dataclass(frozen=True)
class NN1Retrieval:
    """How NN-1 chooses, keeps and follows its stored episodes (``nnpolicy.policies.nn1``)."""

    choose: str = option(
        "nearest",
        "NN-1: which of its candidates nearest stored episodes (by initial observation) is "
        "replayed: nearest (the paper); reliable, the highest replay score (successes + 1) / "
        "(replays + 1) over the times exploring episodes replayed it (an untried episode scores "
        "1, as a perfect one does); least-effort, the smallest mean action norm. Ties go to the "
        "nearer. Not with replan_drift.",
        Field("str", choices=CHOICE_RULES),
    )
    candidates: int = option(
        5,
        "NN-1 with choose reliable or least-effort: how many nearest stored episodes compete "
        "(all of them while fewer are stored).",
        Field("int", minimum=1, maximum=10_000),
    )
    prune_unreliable: float = option(
        0.0,
        f"NN-1: after each exploring batch, a stored episode replayed at least "
        f"{PRUNE_AFTER_REPLAYS} times whose share of successful replays is below this leaves "
        "the buffer (0: none leaves; the paper).",
        Field("float", minimum=0.0, maximum=1.0),
    )
    replan_drift: float | None = option(
        None,
        "NN-1: unset replays the retrieved episode open loop (the paper). A number makes NN-1 "
        "closed loop: it follows the retrieved episode time-aligned while the current "
        "observation stays within this Euclidean distance (in the key space) of the stored "
        "observation at the step it follows; past it, or past the end of that episode, it "
        "re-retrieves the nearest stored observation of any episode at any step and continues "
        "that episode from there. 0 re-retrieves at every step.",
        Field("float", minimum=0.0, optional=True),
    )
    replace_within: float | None = option(
        None,
        "NN-1: unset keeps every stored success (the paper). A number: a newly stored episode "
        "whose initial observation lies within this Euclidean distance (in the key space) of a "
        "stored episode's, and whose mean action norm is smaller, replaces that episode.",
        Field("float", minimum=0.0, optional=True),
    )


@dataclass(frozen=True)
class NN2Retrieval:
    """How NN-2 turns its nearest state histories into an action (``nnpolicy.policies.nn2``)."""

    neighbours: int = option(
        1,
        "NN-2: how many nearest state histories decide each action (1: the paper).",
        Field("int", minimum=1, maximum=10_000),
    )
    weighting: str = option(
        "inverse-distance",
        "NN-2 with neighbours above 1: how their actions combine: inverse-distance (weights 1 / "
        "distance, normalised; neighbours at distance 0, if any, share all the weight) or "
        "uniform (the plain mean).",
        Field("str", choices=WEIGHTINGS),
    )
    history_decay: float = option(
        1.0,
        "NN-2: the weight in the squared history distance of an observation of age a (0: the "
        "current one) is history_decay^a; 1 weighs every observation alike (the paper).",
        Field("float", above=0.0, maximum=1.0),
    )


@dataclass(frozen=True)
class KeyScale:
    """Weights of the retrieval distance, measured on the task (``nnpolicy.policies.key_scale``)."""

    scale: str = option(
        "std",
        "Weights of the retrieval distance: none (plain Euclidean distance, the paper) or std "
        "(each observation dimension divided by its spread on the task, measured from the seed).",
        Field("str", choices=KEY_SCALES[1:]),
        flag="key_scale",
    )


@dataclass(frozen=True)
class Engine:
    """How the search and the simulation run: the same method, at another speed or fidelity."""

    index: str = option(
        "auto",
        "Nearest-neighbour search: auto (exact below 10,000 keys, an inverted file above, the "
        "graph instead once a build measures the inverted file's recall below 0.99), auto-ivf "
        "(the same, keeping the inverted file whatever its recall), exact, ivf (the inverted "
        "file from the first key on), hnsw (a graph from the first key on: closer to exact and "
        "faster than ivf at a million keys) or bruteforce (the numpy reference).",
        Field("str", choices=INDEX_KINDS),
    )
    simulator: str = option(
        "auto",
        "auto: MuJoCo's own batch for the MuJoCo tasks (the same episodes, faster); gymnasium: "
        "step every task through Gymnasium.",
        Field("str", choices=SIMULATORS),
    )
    guidance: int | None = option(
        None,
        "NN-2: successor-guided search. Unset: on wherever the index searches the graph (hnsw, "
        "or auto once it has chosen it), with the setting measured best there (k 8, guide_gap "
        "2.5, guide_tolerance 100, guide_ef 24); every step searches exact search and the "
        "inverted file, as the paper does. 0: every step searches the index. k above 0: a "
        "step first scores the "
        "successors (the next tuple of the same stored episode) of the previous step's k "
        "nearest histories, and takes the nearest of them when its distance is at most (1 + "
        "guide_tolerance) times the previous step's nearest distance; otherwise it searches "
        "the index (with guide_gap, also when the next nearest successor is not guide_gap "
        "times as far). Not with neighbours above 1.",
        Field("int", minimum=0, maximum=1_000, optional=True),
    )
    guide_tolerance: float = option(
        0.0,
        "guidance above 0: how much further than the previous step's nearest history a "
        "successor may lie and still be taken (0: no further; -1: only at distance 0, so that "
        "every other step searches the index).",
        Field("float", minimum=-1.0, maximum=100.0),
    )
    guide_gap: float = option(
        0.0,
        "guidance above 1: a successor is taken only when the next nearest successor lies at "
        "least this many times as far, as well as within guide_tolerance (a guide_tolerance of "
        "100 leaves the gap alone to decide). 0: no such test.",
        Field("float", minimum=0.0, maximum=100.0),
    )
    guide_ef: int = option(
        0,
        "guidance above 0, on the graph index (hnsw, or auto once it builds the graph): a step "
        "the successors do not answer searches the graph's bottom layer from them, keeping "
        "this many candidates (faiss's efSearch). 0: it searches the whole graph from its top "
        "with the graph's own 32.",
        Field("int", minimum=0, maximum=10_000),
    )


SWITCH_RULES: dict[str, Field] = {
    "empty_buffer": Field("str", choices=("uniform", "noise")),
    "archive_size": Field("int", minimum=0, maximum=10_000),
    "key_scale": Field("str", choices=KEY_SCALES),
}
"""The rules of the flags that turn a group on, in their flat form (where the off value is
allowed too)."""
