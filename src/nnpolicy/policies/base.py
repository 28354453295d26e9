"""What NN-1 and NN-2 share: the buffer, its index, one-step prediction and saving.

Subclasses say only how keys are derived from the buffer and how actions are retrieved; the
training protocol that drives any of them (iterations, evaluation, metrics) is
``nnpolicy.policies.protocol``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import NeighbourIndex, make_index
from nnpolicy.policies import protocol
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.config import NNConfig
from nnpolicy.policies.protocol import METRIC_COLUMNS, EvaluationResult
from nnpolicy.rollout.episodes import Episode
from nnpolicy.rollout.make import horizon, make_env, make_simulator
from nnpolicy.rollout.simulators import BatchSimulator

__all__ = ["METRIC_COLUMNS", "EvaluationResult", "NNPolicy"]


class NNPolicy(ABC):
    """A nearest-neighbour policy over a buffer of successful episodes (abstract)."""

    kind: ClassVar[str]
    open_loop: bool = False
    """Whether a whole episode's actions are fixed at its start (NN-1)."""

    def __init__(
        self,
        env: str | gym.Env[np.ndarray, np.ndarray],
        config: NNConfig | None = None,
        *,
        env_kwargs: dict[str, Any] | None = None,
    ):
        self.config = config or NNConfig()
        if isinstance(env, str):
            self.env_id = env
            self.env_kwargs = dict(env_kwargs or {})
        else:
            self.env_id = _env_id(env)
            self.env_kwargs = {**_spec_kwargs(env), **(env_kwargs or {})}
        probe = self.make_env()
        self.observation_size = int(np.prod(probe.observation_space.shape or (0,)))
        self.action_space: gym.spaces.Box = probe.action_space  # type: ignore[assignment]
        self.action_size = int(self.action_space.shape[0])
        self.horizon = horizon(probe, self.config.action_repeat)
        probe.close()
        self.buffer = Buffer(self.observation_size, self.action_size)
        self.index: NeighbourIndex = make_index(self.config.index, self.key_size)
        self.iterations_done = 0
        self.env_steps = 0
        self._default_simulator: BatchSimulator | None = None
        self._predict_rng = np.random.default_rng([self.config.seed, 3])

    # ----- what a subclass supplies -------------------------------------------------------
    @property
    @abstractmethod
    def key_size(self) -> int:
        """Length of a retrieval key."""

    @abstractmethod
    def keys(self, first_episode: int) -> np.ndarray:
        """Keys of the buffer's episodes from ``first_episode`` on, in index row order."""

    @abstractmethod
    def buffer_units(self) -> int:
        """What ``buffer_size`` counts (NN-1: episodes; NN-2: tuples)."""

    @abstractmethod
    def begin(self, first_observations: np.ndarray) -> Any:
        """Retrieval state for a batch starting from ``first_observations``."""

    @abstractmethod
    def act(self, state: Any, observations: np.ndarray, step: int, rows: np.ndarray) -> np.ndarray:
        """Retrieved actions for the batch rows ``rows`` at ``step``."""

    # ----- environments -------------------------------------------------------------------
    def make_env(self, sticky: float = 0.0) -> gym.Env[np.ndarray, np.ndarray]:
        """A fresh copy of the policy's environment, with the protocol's wrappers."""
        return make_env(
            self.env_id,
            self.env_kwargs,
            action_repeat=self.config.action_repeat,
            max_episode_steps=self.config.max_episode_steps,
            sticky=sticky,
        )

    def _simulator(self) -> BatchSimulator:
        """The batch that training and evaluation run on: MuJoCo's own where it applies."""
        if self._default_simulator is None:
            envs = [self.make_env() for _ in range(self.config.batch_episodes)]
            self._default_simulator = make_simulator(envs, self.config.simulator)
        return self._default_simulator

    # ----- the protocol (nnpolicy.policies.protocol) ---------------------------------------
    def run_episodes(
        self,
        count: int,
        phase: int,
        iteration: int,
        *,
        explore: bool,
        envs: list[gym.Env[np.ndarray, np.ndarray]] | None = None,
        on_episodes: Callable[[int], None] | None = None,
    ) -> list[Episode]:
        """``count`` episodes of the protocol's ``phase`` (see ``protocol.run_episodes``)."""
        return protocol.run_episodes(
            self, count, phase, iteration, explore=explore, envs=envs, on_episodes=on_episodes
        )

    def learn(
        self,
        iterations: int,
        callback: Callable[[dict[str, float]], None] | None = None,
        on_episodes: Callable[[int], None] | None = None,
    ) -> NNPolicy:
        """Run ``iterations`` more iterations of the protocol (``protocol.learn``); returns self."""
        protocol.learn(self, iterations, callback, on_episodes)
        return self

    def evaluate(self, episodes: int = 100, sticky: float = 0.0) -> EvaluationResult:
        """Noise off, buffer frozen, optionally sticky actions (see ``protocol.evaluate``)."""
        return protocol.evaluate(self, episodes, sticky)

    # ----- the buffer -----------------------------------------------------------------------
    def store(self, episodes: list[Episode]) -> None:
        """Add successful ``episodes`` to the buffer and index, evicting the oldest if full."""
        if not episodes:
            return
        first_new = self.buffer.episodes
        for episode in episodes:
            self.buffer.add(episode.observations, episode.actions, episode.rewards)
        self.index.add(self.keys(first_new))
        limit = self.config.buffer_size
        if limit is not None and self.buffer_units() > limit:
            # Each episode holds as many index rows as it counts towards the cap.
            per_episode = self._units_per_episode().copy()  # the buffer shifts under a view
            excess = self.buffer_units() - limit
            drop = min(int(np.searchsorted(np.cumsum(per_episode), excess)) + 1, len(per_episode))
            self.buffer.drop_oldest(drop)
            self.index.remove_first(int(per_episode[:drop].sum()))

    def _units_per_episode(self) -> np.ndarray:
        return np.ones(self.buffer.episodes, dtype=np.int64)

    def rebuild_index(self) -> None:
        """Re-key the whole buffer (after eviction or loading)."""
        self.index.reset()
        if self.buffer.episodes:
            self.index.add(self.keys(0))

    # ----- one step at a time -------------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: bool | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The action for one observation, Stable-Baselines3 style.

        ``state`` carries the episode so far (NN-1's retrieved episode and step, NN-2's state
        history); pass None or ``episode_start=True`` on an episode's first step. The action is
        the retrieved one (uniform random while the buffer is empty); ``deterministic=False``
        adds Gaussian noise of ``noise_sigma``.
        """
        observation = np.asarray(observation, dtype=np.float64).reshape(1, -1)
        if observation.shape[1] != self.observation_size:
            raise NNPolicyError(
                f"observation has {observation.shape[1]} numbers, expected {self.observation_size}"
            )
        if not np.all(np.isfinite(observation)):
            raise NNPolicyError("observation holds NaN or infinite values; no neighbour is near it")
        rng = self._predict_rng
        if len(self.index) == 0:
            return rng.uniform(self.action_space.low, self.action_space.high), state
        if state is None or episode_start:
            state = (self.begin(observation), 0)
        batch_state, step = state
        action = self.act(batch_state, observation, step, np.zeros(1, dtype=np.int64))[0]
        if not deterministic:
            action = action + self.config.noise_sigma * rng.standard_normal(self.action_size)
        action = np.clip(action, self.action_space.low, self.action_space.high)
        return action, (batch_state, step + 1)

    # ----- saving ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the policy to the folder ``path`` (plain JSON and an .npz without pickle)."""
        from nnpolicy.policies.storage import save_policy

        return save_policy(self, Path(path))

    @classmethod
    def load(cls, path: str | Path, env: str | None = None) -> NNPolicy:
        """Load a saved policy, checking it against ``env`` (default: the env it was saved with)."""
        from nnpolicy.policies.storage import load_policy

        policy = load_policy(Path(path), env_id=env)
        if cls is not NNPolicy and not isinstance(policy, cls):
            raise NNPolicyError(f"{path} holds an {policy.kind} policy, not {cls.kind}")
        return policy


def _spec_kwargs(env: gym.Env[Any, Any]) -> dict[str, Any]:
    assert env.spec is not None
    registered = gym.spec(env.spec.id).kwargs
    return {
        k: v
        for k, v in env.spec.kwargs.items()
        if registered.get(k, object()) != v and k != "render_mode"
    }


def _env_id(env: gym.Env[Any, Any]) -> str:
    if env.spec is None:
        raise NNPolicyError(
            "the environment has no registered spec; register it with gymnasium.register and "
            "pass its id, so that the policy can make copies for batched collection"
        )
    return env.spec.id
