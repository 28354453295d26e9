"""The settings of an NN policy and its training protocol, in one dataclass."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
from dataclasses import dataclass
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import INDEX_KINDS
from nnpolicy.policies.key_scale import KEY_SCALES
from nnpolicy.rollout.make import SIMULATORS
from nnpolicy.validation import BIG, COUNT, Field, field_problems

NOISE_KINDS = ("ou", "gaussian", "none")
POLICY_KINDS = ("nn1", "nn2")


@dataclass(frozen=True)
class NNConfig:
    """Everything that decides what an NN-1 or NN-2 run does, apart from the environment."""

    threshold: float = 1.0
    """tau: an episode enters the buffer when its return is >= tau."""
    train_episodes: int = 100
    """Training episodes (noise on, buffer updated) in one iteration."""
    eval_episodes: int = 100
    """Evaluation episodes (noise off, buffer frozen) after each iteration's training."""
    noise: str = "ou"
    """Exploration noise while collecting: ou (Ornstein-Uhlenbeck), gaussian or none."""
    noise_sigma: float = 0.2
    """Scale of the exploration noise, on the normalised action."""
    ou_theta: float = 0.15
    """Mean reversion rate of the OU process (DDPG's common setting)."""
    ou_dt: float = 0.01
    """Time step of the OU process (DDPG's common setting)."""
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
    ivf (the inverted file from the first key on) or bruteforce (the numpy reference)."""
    key_scale: str = "none"
    """Weights of the retrieval distance: none (plain Euclidean, as the paper) or std (each
    observation dimension divided by its spread on the task, measured from the seed)."""
    action_repeat: int = 1
    """Issue each action this many times (the paper's Cart Pole used 4)."""
    max_episode_steps: int | None = None
    """Horizon in environment steps; unset (None) keeps the environment's registered one."""
    simulator: str = "auto"
    """auto: MuJoCo's own batch for the MuJoCo tasks (the same episodes, faster); gymnasium:
    step every task through Gymnasium."""

    def __post_init__(self) -> None:
        problems = field_problems(dataclasses.asdict(self), CONFIG_FIELDS)
        if problems:
            raise NNPolicyError("NNConfig: " + "; ".join(problems))

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NNConfig:
        """Rebuild from ``to_dict`` output, refusing unknown fields."""
        known = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict):
            raise NNPolicyError(f"a config must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - known)
        if unknown:
            raise NNPolicyError(f"unknown config fields: {', '.join(unknown)}")
        return cls(**data)


CONFIG_FIELDS: dict[str, Field] = {
    "threshold": Field("float"),
    "train_episodes": COUNT,
    "eval_episodes": COUNT,
    "noise": Field("str", choices=NOISE_KINDS),
    "noise_sigma": Field("float", minimum=0.0, maximum=1e3),
    "ou_theta": Field("float", minimum=0.0, maximum=1e3),
    "ou_dt": Field("float", above=0.0, maximum=1e3),
    "history": Field("int", minimum=1, maximum=10_000),
    "buffer_size": Field("int", minimum=1, maximum=BIG, optional=True),
    "batch_episodes": Field("int", minimum=1, maximum=100_000),
    "seed": Field("int", minimum=0, below=2**63),
    "index": Field("str", choices=INDEX_KINDS),
    "action_repeat": Field("int", minimum=1, maximum=10_000),
    "max_episode_steps": Field("int", minimum=1, maximum=BIG, optional=True),
    "simulator": Field("str", choices=SIMULATORS),
    "key_scale": Field("str", choices=KEY_SCALES),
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
