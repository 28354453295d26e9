"""The settings of an NN policy and its training protocol, in one dataclass."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from nnpolicy.errors import NNPolicyError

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
    """Nearest-neighbour backend (see ``nnpolicy.index``)."""
    action_repeat: int = 1
    """Issue each action this many times (the paper's Cart Pole used 4)."""
    max_episode_steps: int | None = None
    """Horizon in environment steps; None keeps the environment's registered one."""
    simulator: str = "auto"
    """auto: MuJoCo's own batch for the MuJoCo tasks (same episodes, faster); gymnasium."""

    def __post_init__(self) -> None:
        problems = []
        if not math.isfinite(self.threshold):
            problems.append(f"threshold must be a finite number, got {self.threshold}")
        for name in ("train_episodes", "eval_episodes"):
            if getattr(self, name) < 0:
                problems.append(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("history", "batch_episodes", "action_repeat"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.noise not in NOISE_KINDS:
            problems.append(f"noise must be one of {', '.join(NOISE_KINDS)}, got {self.noise!r}")
        if self.noise_sigma < 0 or self.ou_theta < 0 or self.ou_dt <= 0:
            problems.append("noise_sigma and ou_theta must be >= 0 and ou_dt > 0")
        if self.buffer_size is not None and self.buffer_size < 1:
            problems.append(f"buffer_size must be >= 1 or None, got {self.buffer_size}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            problems.append(f"max_episode_steps must be >= 1, got {self.max_episode_steps}")
        if self.simulator not in ("auto", "gymnasium"):
            problems.append(f"simulator must be auto or gymnasium, got {self.simulator!r}")
        if self.seed < 0:
            problems.append(f"seed must be >= 0, got {self.seed}")
        if problems:
            raise NNPolicyError("; ".join(problems))

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NNConfig:
        """Rebuild from ``to_dict`` output, refusing unknown fields."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise NNPolicyError(f"unknown config fields: {', '.join(unknown)}")
        return cls(**data)
