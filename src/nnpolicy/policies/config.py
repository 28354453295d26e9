"""The settings of an NN policy and its training protocol, in one dataclass."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import INDEX_KINDS
from nnpolicy.policies.key_scale import KEY_SCALES
from nnpolicy.rollout.make import SIMULATORS
from nnpolicy.validation import BIG, COUNT, Field, field_problems

NOISE_KINDS = ("ou", "gaussian", "none", "coloured")
POLICY_KINDS = ("nn1", "nn2")
THRESHOLD_RULES = ("fixed", "top-k")
SUCCESS_SIGNALS = ("return", "info")
EMPTY_BUFFER_KINDS = ("uniform", "noise")
WEIGHTINGS = ("inverse-distance", "uniform")
CHOICE_RULES = ("nearest", "reliable", "least-effort")
PRUNE_AFTER_REPLAYS = 4
"""prune_unreliable judges a stored episode once it was replayed this many times."""


@dataclass(frozen=True)
class NNConfig:
    """Everything that decides what an NN-1 or NN-2 run does, apart from the environment."""

    threshold: float = 1.0
    """tau: an episode enters the buffer when its return is >= tau (with threshold_rule top-k,
    the floor of a bar that rises); success in the metrics is always return >= tau (with
    success return)."""
    success: str = "return"
    """What makes an episode successful, for the buffer and for the metrics: return (its return
    is >= tau, the paper) or info (the environment's info["is_success"] held on any step; tau is
    then unused, and an environment that gives no is_success is refused)."""
    threshold_rule: str = "fixed"
    """fixed: the bar for entering the buffer is tau throughout (the paper). top-k: after each
    batch the buffer keeps its threshold_k highest-return episodes (equal returns: the newest
    stay), the others leave it, and the bar becomes the higher of itself and the return of the
    k-th best stored episode once k are stored; an episode enters when its return is >= the bar
    at the start of its batch."""
    threshold_k: int = 10
    """top-k: how many episodes the buffer keeps (its best)."""
    train_episodes: int = 100
    """Training episodes (noise on, buffer updated) in one iteration."""
    train_steps: int | None = None
    """Unset (None): an iteration explores ``train_episodes`` episodes (the paper). A number
    makes it a budget of experience instead (``train_episodes`` is then unused): an iteration
    explores batches of up to ``batch_episodes`` episodes, each batch only as many as would fit
    in the steps left were each to run its full horizon, until not one would. It uses at most
    this many environment steps, and more than this many minus one horizon, so tasks whose
    episodes end early get as much experience as any other. It must be at least one horizon."""
    eval_episodes: int = 100
    """Evaluation episodes (noise off, buffer frozen) after each iteration's training."""
    noise: str = "ou"
    """Exploration noise while collecting: ou (Ornstein-Uhlenbeck), gaussian, none, or coloured
    (Gaussian with a 1/f^noise_beta power spectrum over the episode)."""
    noise_sigma: float = 0.2
    """Scale of the exploration noise, on the normalised action (gaussian and coloured: each
    step's standard deviation)."""
    noise_beta: float = 1.0
    """coloured: exponent beta of the 1/f^beta spectrum (1 pink, 0 white, 2 brown)."""
    ou_theta: float = 0.15
    """Mean reversion rate of the OU process (DDPG's common setting)."""
    ou_dt: float = 0.01
    """Time step of the OU process, x[t] = (1 - theta dt) x[t-1] + sigma sqrt(dt) e[t]. 0.01,
    DDPG's common setting: over a few hundred steps close to a random walk (std sigma sqrt(0.01
    t) after t steps, sigma/sqrt(2 theta) in the long run). 1, the per-step form x[t] = (1 -
    theta) x[t-1] + sigma e[t]: std sigma/sqrt(theta (2 - theta)) within about 1/theta steps."""
    explore_repeat_min: int = 1
    """Shortest hold of an exploration action (see explore_repeat_max)."""
    explore_repeat_max: int = 1
    """While exploring, hold each random action (empty buffer) and each noise value for a
    number of steps drawn uniformly from explore_repeat_min to this, inclusive, afresh for every
    hold; 1 holds nothing. Evaluation is unaffected."""
    empty_buffer: str = "uniform"
    """What training episodes do while the buffer is empty: uniform (uniform random actions,
    the paper) or noise (the centre of the action space plus the noise process of noise, at
    empty_buffer_sigma, held as explore_repeat holds it, clipped to the action space).
    Evaluation with an empty buffer still takes uniform random actions."""
    empty_buffer_sigma: float | None = None
    """empty_buffer noise: the noise's sigma while the buffer is empty; unset (None) uses
    noise_sigma. Once an episode is stored, exploration is the retrieved action plus noise at
    noise_sigma, as always."""
    empty_buffer_share: float = 1.0
    """empty_buffer noise: the chance that an exploring episode takes the noise alone while the
    buffer is empty (a draw from a sixth generator of the episode's own); the others take
    uniform random actions, as the paper's. 1: every one."""
    empty_buffer_ou_dt: float | None = None
    """empty_buffer noise with noise ou: the OU process's time step while the buffer is empty;
    unset (None) uses ou_dt. With empty_buffer_sigma it sets the exploration that finds the first
    success apart from the noise around retrieved actions once something is stored."""
    archive_size: int = 0
    """Return-then-explore while the buffer is empty: keep the archive_size exploring episodes
    that reached the most novel states (1 / sqrt(count) of the rarest coarse cell of the
    normalised observation space they visited), and start a share of the exploring episodes by
    replaying, open loop, the nearest archived episode's actions up to its rarest cell; 0: off
    (the paper). Evaluation is unaffected."""
    archive_share: float = 0.5
    """archive_size above 0: the chance that an exploring episode returns first, once the
    archive holds an episode."""
    archive_cell: float = 0.5
    """archive_size above 0: the width of a cell in each observation dimension, in that
    dimension's standard deviation over random episodes (measured from the seed)."""
    history: int = 4
    """NN-2: observations in a state history (the current one and the ones before it)."""
    buffer_size: int | None = None
    """Largest buffer (NN-1: episodes; NN-2: tuples); the oldest episodes leave first."""
    batch_episodes: int = 10
    """Episodes advanced together; the buffer takes in a batch's successes when it ends."""
    seed: int = 0
    """Root seed: fixes every episode's start, noise and random action."""
    index: str = "auto"
    """Nearest-neighbour search: auto (exact below 10,000 keys, an inverted file above), exact,
    ivf (the inverted file from the first key on), hnsw (a graph from the first key on: closer to
    exact and faster than ivf at a million keys) or bruteforce (the numpy reference)."""
    key_scale: str = "none"
    """Weights of the retrieval distance: none (plain Euclidean, as the paper) or std (each
    observation dimension divided by its spread on the task, measured from the seed)."""
    replan_drift: float | None = None
    """NN-1: unset (None) replays the retrieved episode open loop (the paper). A number makes
    NN-1 closed loop: it follows the retrieved episode time-aligned while the current
    observation stays within this Euclidean distance (in the key space, so divided by the
    key_scale spreads) of the stored observation at the step it follows; past it, or past the
    end of that episode, it re-retrieves the nearest stored observation of any episode at any
    step and continues that episode from there. 0 re-retrieves at every step."""
    choose: str = "nearest"
    """NN-1: which of its candidates nearest stored episodes (by initial observation) is
    replayed: nearest (the paper); reliable, the highest replay score (successes + 1) /
    (replays + 1) over the times exploring episodes replayed it, so an untried episode scores
    1 as a perfect one does (optimism) and each failure lowers it; least-effort, the smallest
    mean action norm. Ties go to the nearer. Not with replan_drift."""
    candidates: int = 5
    """NN-1 with choose reliable or least-effort: how many nearest stored episodes compete
    (all of them while fewer are stored)."""
    prune_unreliable: float = 0.0
    """NN-1: after each exploring batch, a stored episode replayed at least 4 times whose
    share of successful replays is below this leaves the buffer (0: none leaves; the paper)."""
    replace_within: float | None = None
    """NN-1: unset (None) keeps every stored success (the paper). A number: a newly stored
    episode whose initial observation lies within this Euclidean distance (in the key space)
    of a stored episode's, and whose mean action norm is smaller, replaces that episode."""
    neighbours: int = 1
    """NN-2: how many nearest state histories decide each action (1: the paper)."""
    weighting: str = "inverse-distance"
    """NN-2 with neighbours above 1: how their actions combine: inverse-distance (weights 1 /
    distance, normalised; neighbours at distance 0, if any, share all the weight) or uniform
    (the plain mean)."""
    history_decay: float = 1.0
    """NN-2: the weight in the squared history distance of an observation of age a (0: the
    current one) is history_decay^a, on top of key_scale; 1 weighs every observation alike
    (the paper)."""
    action_repeat: int = 1
    """Issue each action this many times (the paper's Cart Pole used 4)."""
    max_episode_steps: int | None = None
    """Horizon in environment steps; unset (None) keeps the environment's registered one."""
    simulator: str = "auto"
    """auto: MuJoCo's own batch for the MuJoCo tasks (the same episodes, faster); gymnasium:
    step every task through Gymnasium."""

    def __post_init__(self) -> None:
        problems = field_problems(dataclasses.asdict(self), CONFIG_FIELDS)
        if not problems and self.explore_repeat_min > self.explore_repeat_max:
            problems.append(
                f"explore_repeat_min {self.explore_repeat_min} is above explore_repeat_max "
                f"{self.explore_repeat_max}"
            )
        if not problems:
            problems.extend(self._empty_buffer_problems())
        if not problems and self.success == "info" and self.threshold_rule != "fixed":
            problems.append(
                f"threshold_rule {self.threshold_rule} ranks episodes by return; with success "
                "info use threshold_rule fixed"
            )
        if problems:
            raise NNPolicyError("NNConfig: " + "; ".join(problems))

    def _empty_buffer_problems(self) -> list[str]:
        if self.empty_buffer == "uniform":
            return [
                f"{name} applies only with empty_buffer noise"
                for name in self.changed(
                    "empty_buffer_sigma", "empty_buffer_ou_dt", "empty_buffer_share"
                )
            ]
        if self.empty_buffer_ou_dt is not None and self.noise != "ou":
            return [
                f"empty_buffer_ou_dt is the OU process's; with noise {self.noise} leave it unset"
            ]
        sigma = self.noise_sigma if self.empty_buffer_sigma is None else self.empty_buffer_sigma
        if self.noise == "none" or sigma == 0.0:
            return [
                "empty_buffer noise explores with the noise process alone, and noise "
                f"{self.noise} at sigma {sigma:g} is none; choose ou, gaussian or coloured "
                "and a sigma above 0"
            ]
        return []

    def changed(self, *names: str) -> list[str]:
        """Those of the fields ``names`` set away from their defaults (options to refuse)."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        return [name for name in names if getattr(self, name) != defaults[name]]

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return dataclasses.asdict(self)

    @classmethod
    def unknown_fields(cls, names: Iterable[str]) -> list[str]:
        """Those of ``names`` that are no field of the config, sorted."""
        return sorted(set(names) - {f.name for f in dataclasses.fields(cls)})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NNConfig:
        """Rebuild from ``to_dict`` output, refusing unknown fields."""
        if not isinstance(data, dict):
            raise NNPolicyError(f"a config must be a JSON object, got {type(data).__name__}")
        unknown = cls.unknown_fields(data)
        if unknown:
            raise NNPolicyError(f"unknown config fields: {', '.join(unknown)}")
        return cls(**data)


CONFIG_FIELDS: dict[str, Field] = {
    "threshold": Field("float"),
    "success": Field("str", choices=SUCCESS_SIGNALS),
    "threshold_rule": Field("str", choices=THRESHOLD_RULES),
    "threshold_k": Field("int", minimum=1, maximum=BIG),
    "train_episodes": COUNT,
    "train_steps": Field("int", minimum=1, maximum=BIG, optional=True),
    "eval_episodes": COUNT,
    "noise": Field("str", choices=NOISE_KINDS),
    "noise_sigma": Field("float", minimum=0.0, maximum=1e3),
    "noise_beta": Field("float", minimum=0.0, maximum=4.0),
    "ou_theta": Field("float", minimum=0.0, maximum=1e3),
    "ou_dt": Field("float", above=0.0, maximum=1e3),
    "explore_repeat_min": Field("int", minimum=1, maximum=10_000),
    "explore_repeat_max": Field("int", minimum=1, maximum=10_000),
    "empty_buffer": Field("str", choices=EMPTY_BUFFER_KINDS),
    "empty_buffer_sigma": Field("float", minimum=0.0, maximum=1e3, optional=True),
    "empty_buffer_ou_dt": Field("float", above=0.0, maximum=1e3, optional=True),
    "empty_buffer_share": Field("float", minimum=0.0, maximum=1.0),
    "archive_size": Field("int", minimum=0, maximum=10_000),
    "archive_share": Field("float", minimum=0.0, maximum=1.0),
    "archive_cell": Field("float", above=0.0, maximum=1e3),
    "history": Field("int", minimum=1, maximum=10_000),
    "buffer_size": Field("int", minimum=1, maximum=BIG, optional=True),
    "batch_episodes": Field("int", minimum=1, maximum=100_000),
    "seed": Field("int", minimum=0, below=2**63),
    "index": Field("str", choices=INDEX_KINDS),
    "action_repeat": Field("int", minimum=1, maximum=10_000),
    "max_episode_steps": Field("int", minimum=1, maximum=BIG, optional=True),
    "simulator": Field("str", choices=SIMULATORS),
    "key_scale": Field("str", choices=KEY_SCALES),
    "replan_drift": Field("float", minimum=0.0, optional=True),
    "choose": Field("str", choices=CHOICE_RULES),
    "candidates": Field("int", minimum=1, maximum=10_000),
    "prune_unreliable": Field("float", minimum=0.0, maximum=1.0),
    "replace_within": Field("float", minimum=0.0, optional=True),
    "neighbours": Field("int", minimum=1, maximum=10_000),
    "weighting": Field("str", choices=WEIGHTINGS),
    "history_decay": Field("float", above=0.0, maximum=1.0),
}
"""What each field of ``NNConfig`` must be: checked on every construction, so also on load."""


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of the dataclass ``cls``, by field name.

    These attribute docstrings are the one description of each setting: the API pages show
    them and the command line's ``--help`` is generated from them. Empty when the source of
    ``cls`` cannot be read (a build without ``.py`` files).
    """
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    body = ast.parse(source).body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, following in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = " ".join(inspect.cleandoc(following.value.value).split())
    return docs
