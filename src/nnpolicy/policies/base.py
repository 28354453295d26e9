"""What NN-1 and NN-2 share: the buffer, its index, one-step prediction and saving.

Subclasses say only how keys are derived from the buffer and how actions are retrieved; the
training protocol that drives any of them (iterations, evaluation, metrics) is
``nnpolicy.policies.protocol``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.index import NeighbourIndex, make_index
from nnpolicy.policies import protocol
from nnpolicy.policies.archive import NoveltyArchive, observation_spread
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.config import NNConfig
from nnpolicy.policies.hooks import Hooks, hooks_for
from nnpolicy.policies.instances import settings_from_instance
from nnpolicy.policies.key_scale import key_weights
from nnpolicy.policies.noise import STEPWISE_KINDS, episode_noise
from nnpolicy.policies.protocol import METRIC_COLUMNS, EvaluationResult
from nnpolicy.rollout import streams
from nnpolicy.rollout.episodes import Episode
from nnpolicy.rollout.make import (
    check_success_info,
    horizon,
    make_env,
    make_simulator,
    simulator_class,
)
from nnpolicy.rollout.simulators import BatchSimulator

__all__ = ["METRIC_COLUMNS", "EvaluationResult", "NNPolicy", "PredictState"]


@dataclass(frozen=True)
class PredictState:
    """What ``NNPolicy.predict`` carries from one step to the next: one row per episode.

    Its arrays are read-only; ``predict`` returns a new state and never changes one passed in.
    """

    retrieval: np.ndarray
    """The policy's retrieval state (NN-1: the retrieved actions, (n, horizon, act); NN-2:
    the state histories, (n, history * obs), then with guidance each row's guidance state;
    NN-1 with replan_drift: the stored step each row
    follows next and the end of its stored episode, (n, 2) buffer rows)."""
    steps: np.ndarray
    """(n,) steps each row's episode has taken."""
    noise: np.ndarray
    """(n, act) each row's last exploration noise (zero at an episode's start)."""

    def __post_init__(self) -> None:
        for array in (self.retrieval, self.steps, self.noise):
            array.flags.writeable = False


class NNPolicy(ABC):
    """A nearest-neighbour policy over a buffer of successful episodes (abstract)."""

    kind: ClassVar[str]
    kinds: ClassVar[dict[str, type[NNPolicy]]] = {}
    """Every policy class by its ``kind``, as each subclass registers itself (for ``load``)."""
    open_loop: bool = False
    """Whether a whole episode's actions are fixed at its start (NN-1)."""
    batch_free: ClassVar[bool] = False
    """Whether ``begin`` and ``act`` keep nothing on the policy itself, everything in the
    state they are given, so that streams of one batch may run them side by side (NN-2)."""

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
            # its time limit and action repeat enter the config; other wrappers are refused
            self.env_id, self.env_kwargs, self.config = settings_from_instance(
                env, self.config, env_kwargs
            )
        probe = self.make_env()
        self.observation_size = int(np.prod(probe.observation_space.shape or (0,)))
        self.action_space: gym.spaces.Box = probe.action_space  # type: ignore[assignment]
        self.action_size = int(self.action_space.shape[0])
        self.horizon = horizon(probe, self.config.action_repeat)
        self._steps_unlocked = simulator_class(probe, self.config.engine.simulator).releases_lock
        """Whether this policy's simulator steps with Python's lock released (its streams)."""
        probe.close()
        refusal = self.config.refusal(self.kind)
        if refusal is not None:
            raise NNPolicyError(refusal)
        if self.config.success == "info":
            check_success_info(
                self.env_id, self.env_kwargs, max_episode_steps=self.config.max_episode_steps
            )
        self.buffer = Buffer(self.observation_size, self.action_size)
        self.step_index: NeighbourIndex | None = None
        """An index over every stored observation, one row a step (NN-1 with replan_drift)."""
        self.configure()
        self.index: NeighbourIndex = make_index(self.config.engine.index, self.key_size)
        self.key_weights = (
            None
            if self.config.keys is None
            else key_weights(self.make_env(), self.action_space, self.config.seed, self.open_loop)
        )
        self.archive: NoveltyArchive | None = None  # return-then-explore (archive_size)
        settings = self.config.exploring.archive
        if settings is not None:
            env = self.make_env()
            spread = observation_spread(env, self.config.seed)
            env.close()
            varies = spread > 1e-9 * max(float(spread.max()), 1e-300)
            width = np.where(varies, spread * settings.cell, 0.0)
            self.archive = NoveltyArchive(settings.size, width)
        self.hooks: Hooks = hooks_for(self)
        """What the collect loop does beyond the paper's plans (``policies.hooks``)."""
        # the bar a training episode's return must reach to enter the buffer: tau, or under
        # threshold_rule top-k the bar that rises with the buffer (``admission.TopK``)
        self.admission_threshold = float(self.config.threshold)
        self.index_provenance = "built"
        """How the index came to be: built here, or on loading restored from a saved index this
        installation signed, or rebuilt from the buffer's keys (``nnpolicy.trust``)."""
        self.iterations_done = 0
        self.env_steps = 0  # environment steps of the training episodes so far
        self.eval_env_steps = 0  # and of the protocol's evaluation episodes
        self._simulators: dict[int, BatchSimulator] = {}
        self._stream_simulators: dict[tuple[int, int], list[BatchSimulator]] = {}
        self._predict_rng = np.random.default_rng([self.config.seed, 3])

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:
            NNPolicy.kinds[cls.kind] = cls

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

    def configure(self) -> None:
        """Refuse the config options of other variants; set what depends on the options."""
        return None

    def record_replays(self, succeeded: np.ndarray) -> None:
        """Learn how the exploring batch that just ended fared, one bool per episode.

        Called before the batch's successes are stored; NN-1 counts each replayed episode's
        outcome (``choose`` reliable, ``prune_unreliable``). Others learn nothing from it.
        """
        return None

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

    def _simulator(self, width: int) -> BatchSimulator:
        """A batch of ``width`` episodes to run the protocol on: MuJoCo's own where it applies."""
        if width not in self._simulators:
            self._simulators[width] = self.simulator_of([self.make_env() for _ in range(width)])
        return self._simulators[width]

    def streams_of(self, width: int) -> list[BatchSimulator]:
        """A batch of ``width`` closed-loop episodes as streams (``rollout.streams``): one
        simulator a stream, each stepping on one thread; a single one where streams do not
        apply (a policy that keeps batch state, a search whose answers depend on their batch,
        a simulator stepped in Python, or too few episodes: ``streams.stream_count``).
        """
        alone = self.batch_free and self.index.answers_alone
        count = streams.stream_count(width, self._steps_unlocked) if alone else 1
        if count == 1:
            return [self._simulator(width)]
        if (width, count) not in self._stream_simulators:
            with threads.pinned(1):  # the MuJoCo batch takes the thread count it is made with
                self._stream_simulators[width, count] = [
                    self.simulator_of([self.make_env() for _ in range(part)])
                    for part in streams.stream_widths(width, count)
                ]
        return self._stream_simulators[width, count]

    def simulator_of(self, envs: list[gym.Env[np.ndarray, np.ndarray]]) -> BatchSimulator:
        """A batch over ``envs``, stepped as the config's engine says."""
        return make_simulator(envs, self.config.engine.simulator)

    # ----- the protocol (nnpolicy.policies.protocol), as methods ---------------------------
    run_episodes = protocol.run_episodes
    """Episodes of one phase of the protocol, in batches (see ``protocol.run_episodes``)."""

    def learn(
        self,
        iterations: int,
        callback: Callable[[dict[str, float]], None] | None = None,
        on_episodes: Callable[[int], None] | None = None,
        tensorboard_log: str | Path | None = None,
    ) -> NNPolicy:
        """More iterations of the protocol; returns the policy (see ``protocol.learn``).

        ``tensorboard_log``: a folder to log each iteration's metrics in as TensorBoard scalars,
        at step = the iteration, after ``callback`` has seen them (``nnpolicy[tensorboard]``).
        """
        if tensorboard_log is None:
            return protocol.learn(self, iterations, callback, on_episodes)
        from nnpolicy.tensorboard import ScalarLog

        with ScalarLog(tensorboard_log) as log:

            def logged(metrics: dict[str, float]) -> None:
                if callback is not None:
                    callback(metrics)
                log.write(metrics)

            return protocol.learn(self, iterations, logged, on_episodes)

    evaluate = protocol.evaluate
    """Noise off, buffer frozen, optionally sticky actions (see ``protocol.evaluate``)."""

    # ----- the buffer -----------------------------------------------------------------------
    def store(self, episodes: list[Episode]) -> None:
        """Add successful ``episodes`` to the buffer and index, then prune and evict.

        The admission rule then acts on the buffer (``threshold_rule`` top-k keeps its best);
        then the oldest episodes leave while the buffer is over ``buffer_size``.
        """
        if not episodes:
            return
        first_new = self.buffer.episodes
        for episode in episodes:
            self.buffer.add(episode.observations, episode.actions, episode.rewards)
        self.index.add(self.index_keys(first_new))
        if self.step_index is not None:
            self.step_index.add(self.step_keys(first_new))
        self.hooks.admit.after_store(self)
        limit = self.config.buffer_size
        if limit is not None and self.buffer_units() > limit:
            # Each episode holds as many index rows as it counts towards the cap.
            per_episode = self._units_per_episode().copy()  # the buffer shifts under a view
            excess = self.buffer_units() - limit
            drop = min(int(np.searchsorted(np.cumsum(per_episode), excess)) + 1, len(per_episode))
            dropped_steps = int(self.buffer.lengths[:drop].sum())
            self.buffer.drop_oldest(drop)
            self.index.remove_first(int(per_episode[:drop].sum()))
            if self.step_index is not None:
                self.step_index.remove_first(dropped_steps)

    def _units_per_episode(self) -> np.ndarray:
        return np.ones(self.buffer.episodes, dtype=np.int64)

    def rebuild_index(self) -> None:
        """Re-key the whole buffer (after eviction or loading)."""
        self.index.reset()
        if self.buffer.episodes:
            self.index.add(self.index_keys(0))
        self.rebuild_step_index()

    def rebuild_step_index(self) -> None:
        """Re-key the index over every stored observation, when the policy keeps one."""
        if self.step_index is not None:
            self.step_index.reset()
            if self.buffer.episodes:
                self.step_index.add(self.step_keys(0))

    def step_keys(self, first_episode: int) -> np.ndarray:
        """Every stored observation of episodes ``first_episode`` on, weighted by key_scale."""
        first_row = int(self.buffer.lengths[:first_episode].sum())
        return self.weighted_observations(self.buffer.observations[first_row:])

    def weighted_observations(self, observations: np.ndarray) -> np.ndarray:
        """``observations`` (n, obs) scaled as ``key_scale`` scales each observation."""
        if self.key_weights is None:
            return observations
        return observations * self.key_weights

    def key_multipliers(self) -> np.ndarray | None:
        """What each number of a key is multiplied by before distances (None: nothing).

        key_scale's weight of the observation dimension it holds (NN-2 adds history_decay).
        """
        if self.key_weights is None:
            return None
        return np.tile(self.key_weights, self.key_size // self.observation_size)

    def weighted(self, keys: np.ndarray) -> np.ndarray:
        """``keys`` (or queries) in the space the index measures distance in (``key_scale``)."""
        multipliers = self.key_multipliers()
        if multipliers is None:
            return keys
        return keys * multipliers

    def index_keys(self, first_episode: int) -> np.ndarray:
        """The keys of episodes ``first_episode`` on, as the index holds them."""
        return self.weighted(self.keys(first_episode))

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and rows of the nearest stored key of each query (unweighted)."""
        return self.index.search(self.weighted(queries))

    def search_k(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and rows, (b, min(k, keys)), of each query's nearest stored keys."""
        return self.index.knn(self.weighted(queries), min(int(k), len(self.index)))

    # ----- one step at a time -------------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: PredictState | None = None,
        episode_start: bool | np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, PredictState | None]:
        """Actions for one observation (obs,) or a batch (n, obs), Stable-Baselines3 style.

        Each row of a batch is an episode of its own (a vector env's sub-environment). ``state``
        is what the previous call returned, None to start every row; ``episode_start`` (a bool,
        or one per row) marks the rows whose episode starts with this observation: NN-1
        retrieves their episode, NN-2 fills their history with it. Returns the actions (act,)
        or (n, act), clipped to the action space, and a new ``PredictState``: the state passed
        in is never changed, so it can be kept and passed again.

        The action is the retrieved one, as in evaluation (uniform random while the buffer is
        empty). NN-1 past the end of its retrieved episode, as past the horizon, issues the
        centre of the action space. ``deterministic=False`` adds the configured exploration
        noise (``config.noise``), as in training: each row carries its own noise process (OU
        by default), which starts at zero when that row's episode starts and continues from
        its last value otherwise; the shocks come from the policy's own generator (seeded by
        ``config.seed``), so the same calls on a new or loaded policy give the same actions.
        Coloured noise, drawn for a whole episode, is refused here, and the exploration holds
        (``explore_repeat_max``) are not applied.
        """
        batch = np.asarray(observation, dtype=np.float64)
        single = batch.ndim == 1
        if single:
            batch = batch.reshape(1, -1)
        if batch.ndim != 2 or batch.shape[1] != self.observation_size:
            raise NNPolicyError(
                f"observation has shape {np.shape(observation)}, expected {self.observation_size} "
                f"numbers or a batch of them, ({self.observation_size},) or "
                f"(n, {self.observation_size})"
            )
        if not np.all(np.isfinite(batch)):
            raise NNPolicyError("observation holds NaN or infinite values; no neighbour is near it")
        rows = len(batch)
        low, high = self.action_space.low, self.action_space.high
        if len(self.index) == 0:
            actions = self._predict_rng.uniform(low, high, size=(rows, self.action_size))
            return (actions[0] if single else actions), state
        given = np.asarray(False if episode_start is None else episode_start, dtype=bool)
        if given.size not in (1, rows):
            raise NNPolicyError(
                f"episode_start has {given.size} values for {rows} observation row(s)"
            )
        starts = np.broadcast_to(given.reshape(-1), (rows,))
        if state is None:
            retrieval = self.begin(batch)
            steps = np.zeros(rows, dtype=np.int64)
            noise = np.zeros((rows, self.action_size))
        else:
            if not isinstance(state, PredictState) or len(state.steps) != rows:
                raise NNPolicyError(
                    f"state must be what predict returned for {rows} observation row(s); "
                    "pass state=None to start every row"
                )
            retrieval, steps, noise = state.retrieval.copy(), state.steps.copy(), state.noise.copy()
            if starts.any():
                retrieval[starts] = self.begin(batch[starts])
                steps[starts] = 0
                noise[starts] = 0.0
        actions = np.empty((rows, self.action_size))
        for step in np.unique(steps):  # ``act`` takes the rows that are at one step
            at = np.flatnonzero(steps == step)
            actions[at] = self.act(retrieval, batch[at], int(step), at)
        if not deterministic:
            c = self.config
            kind = c.exploring.noise
            if kind not in STEPWISE_KINDS:
                raise NNPolicyError(
                    f"predict(deterministic=False) draws noise a step at a time, and {kind} "
                    "noise is drawn for a whole episode; use ou, gaussian or none here"
                )
            noise = episode_noise(
                kind,
                self._predict_rng,
                1,
                noise.size,
                c.noise_sigma,
                c.ou_theta,
                c.ou_dt,
                start=noise.reshape(-1),
            ).reshape(noise.shape)
            actions = actions + noise
        actions = np.clip(actions, low, high)
        new_state = PredictState(retrieval, steps + 1, noise)
        return (actions[0] if single else actions), new_state

    # ----- Minari datasets (nnpolicy[minari]) ---------------------------------------------
    @classmethod
    def from_dataset(
        cls,
        dataset_id: str,
        config: NNConfig | None = None,
        *,
        take_all: bool = False,
        datasets_path: str | Path | None = None,
    ) -> NNPolicy:
        """A policy on a local Minari dataset's environment holding the dataset's episodes.

        The episodes enter the buffer through the config's admission rule (return >= tau, or
        ``info["is_success"]`` with success info), or all of them with ``take_all``; the
        environment is the one the dataset's spec recovers, with its time limit and action
        repeat. ``datasets_path``: the folder of local datasets (else ``MINARI_DATASETS_PATH``,
        else ``~/.minari/datasets``). See ``nnpolicy.policies.datasets``.
        """
        from nnpolicy.policies.datasets import policy_from_dataset

        if cls is NNPolicy:
            raise NNPolicyError("build a dataset's policy as NN1.from_dataset or NN2.from_dataset")
        return policy_from_dataset(
            cls, dataset_id, config, take_all=take_all, datasets_path=datasets_path
        )

    def export_dataset(self, dataset_id: str, **options: Any) -> Path:
        """Write the buffer's episodes as the local Minari dataset ``dataset_id`` (returns its
        folder; options: ``nnpolicy.policies.datasets.export_dataset``'s).
        """
        from nnpolicy.policies.datasets import export_dataset

        return export_dataset(self, dataset_id, **options)

    # ----- saving ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the policy to the folder ``path`` (plain JSON and an .npz without pickle)."""
        from nnpolicy.policies.storage import save_policy

        return save_policy(self, Path(path))

    @classmethod
    def load(cls, path: str | Path, env: str | None = None) -> NNPolicy:
        """Load a saved policy, checking it against ``env`` (default: the env it was saved with)."""
        from nnpolicy.policies.storage import load_policy

        policy = load_policy(Path(path), NNPolicy.kinds, env_id=env)
        if cls is not NNPolicy and not isinstance(policy, cls):
            raise NNPolicyError(f"{path} holds an {policy.kind} policy, not {cls.kind}")
        return policy
