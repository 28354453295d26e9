"""A policy's stored episodes as a Minari dataset, and a policy built from one.

Needs ``nnpolicy[minari]``. Out: ``export_dataset`` writes the buffer's episodes
(observations, actions, rewards) as a local Minari dataset with the environment's spec, so that
``minari.load_dataset(id).recover_environment()`` makes the environment they ran in (its time
limit and action repeat included). Minari keeps an episode's last observation, which the buffer
does not: each stored episode is traced to the reset seed it ran from (the seeds the run's
training episodes drew) and replayed on the policy's environment, which gives its last
observation, how it ended and its ``info["is_success"]``; the replay must give back the stored
observations and rewards, so a dataset holds only what the run saw.

In: ``read_dataset`` loads a dataset from anywhere and checks it before use (spaces, dtypes,
shapes, finite values, an environment that can be made); ``fill_from_dataset`` stores its
episodes in a policy through the policy's admission rule (return >= tau, or
``info["is_success"]``), or all of them.

Minari keeps datasets under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``); every
function here takes ``datasets_path`` to choose another folder for the call.
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from nnpolicy.envs import suites
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.config import NNConfig
from nnpolicy.rollout.episodes import TRAIN, Episode, reset_seed

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy

INSTALL = "pip install 'nnpolicy[minari]'"
DATASETS_VARIABLE = "MINARI_DATASETS_PATH"
METADATA_PREFIX = "nnpolicy_"
"""Keys of the metadata nnpolicy adds to an exported dataset (policy, success rule, tau, ...)."""
CARRIED_WRAPPERS = ("ActionRepeat", "FlattenObservation")
"""Wrappers of a dataset's environment spec that a policy's environment rebuilds itself."""


def minari_module() -> Any:
    """The ``minari`` package, or a one-line error naming the extra that installs it."""
    try:
        import minari
    except ImportError:
        raise NNPolicyError(f"Minari datasets need minari: {INSTALL}") from None
    return minari


@contextlib.contextmanager
def datasets_folder(path: str | Path | None) -> Iterator[Path]:
    """``MINARI_DATASETS_PATH`` set to ``path`` for the duration (unchanged when None); yields
    the folder Minari keeps local datasets in.
    """
    minari_module()
    from minari.storage.datasets_root_dir import get_dataset_path

    before = os.environ.get(DATASETS_VARIABLE)
    if path is not None:
        if str(path).strip() == "":
            raise NNPolicyError("the datasets folder is empty; name a folder")
        os.environ[DATASETS_VARIABLE] = str(Path(path).expanduser().absolute())
    try:
        yield Path(get_dataset_path())
    finally:
        if path is not None:
            if before is None:
                os.environ.pop(DATASETS_VARIABLE, None)
            else:
                os.environ[DATASETS_VARIABLE] = before


# ----- out ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TracedEpisode:
    """A stored episode as its run ran it: its reset seed and what the buffer leaves out."""

    seed: int
    final_observation: np.ndarray
    terminated: bool
    truncated: bool
    successes: np.ndarray | None
    """(L + 1,) ``info["is_success"]`` after the reset and after each step; None when the
    environment reports none."""


def trace_episodes(policy: NNPolicy) -> list[TracedEpisode]:
    """Each stored episode's reset seed and last observation, found by replaying it.

    The run's training episodes reset with seeds drawn from (seed, iteration, number); each
    seed's first observation is looked up among the stored episodes' first observations, and a
    match is replayed with the stored actions: it must give back every stored observation and
    reward. An episode that no seed of the run gives back (one that started elsewhere than a
    reset, or a policy built from a dataset) is refused.
    """
    buffer, config = policy.buffer, policy.config
    starts, lengths = buffer.starts, buffer.lengths
    pending: dict[bytes, list[int]] = {}
    for episode, start in enumerate(starts):
        key = np.ascontiguousarray(buffer.observations[start], dtype=np.float64).tobytes()
        pending.setdefault(key, []).append(episode)
    traced: dict[int, TracedEpisode] = {}
    per_iteration = config.train_episodes if config.train_steps is None else config.train_steps
    env = policy.make_env()
    try:
        for iteration in range(policy.iterations_done):
            for number in range(per_iteration):
                if not pending:
                    break
                seed = reset_seed(config.seed, TRAIN, iteration, number)
                first, _ = env.reset(seed=seed)
                key = np.ascontiguousarray(first, dtype=np.float64).tobytes()
                for episode in list(pending.get(key, ())):
                    start, length = int(starts[episode]), int(lengths[episode])
                    found = _replay(policy, env, seed, start, length)
                    if found is not None:
                        traced[episode] = found
                        pending[key].remove(episode)
                        if not pending[key]:
                            del pending[key]
                        break
    finally:
        env.close()
    missing = sorted(e for episodes in pending.values() for e in episodes)
    if missing:
        raise NNPolicyError(
            f"{len(missing)} of {buffer.episodes} stored episodes (the first: episode "
            f"{missing[0]}) are not given back by any reset seed of the run's "
            f"{policy.iterations_done} iterations, so their last observation is unknown; only "
            "episodes a run collected itself can be exported"
        )
    return [traced[e] for e in range(buffer.episodes)]


def _replay(
    policy: NNPolicy, env: gym.Env[np.ndarray, np.ndarray], seed: int, start: int, length: int
) -> TracedEpisode | None:
    """The stored episode at rows ``start``.. replayed from ``seed``, or None if it differs."""
    buffer = policy.buffer
    observation, info = env.reset(seed=seed)
    flags = [info.get("is_success")]
    terminated = truncated = False
    for step in range(length):
        if terminated or truncated:
            return None
        if not _same(observation, buffer.observations[start + step]):
            return None
        observation, reward, terminated, truncated, info = env.step(buffer.actions[start + step])
        if not _same(np.float64(reward), buffer.rewards[start + step]):
            return None
        flags.append(info.get("is_success"))
    reported = any(flag is not None for flag in flags)
    successes = np.array([bool(flag) for flag in flags]) if reported else None
    return TracedEpisode(
        seed, np.asarray(observation, dtype=np.float64), terminated, truncated, successes
    )


def _same(replayed: Any, stored: np.ndarray) -> bool:
    """Whether a replayed value is the stored one (to rounding, 1e-9 of its size)."""
    replayed = np.asarray(replayed, dtype=np.float64)
    return bool(np.allclose(replayed, stored, rtol=1e-9, atol=1e-9))


def export_dataset(
    policy: NNPolicy,
    dataset_id: str,
    *,
    datasets_path: str | Path | None = None,
    description: str | None = None,
    author: str | None = None,
    author_email: str | None = None,
    code_permalink: str | None = None,
    origin: dict[str, Any] | None = None,
) -> Path:
    """Write ``policy``'s stored episodes as the local Minari dataset ``dataset_id``.

    The dataset records the environment's spec (with the policy's time limit and action repeat),
    each episode's reset seed, and in its metadata the policy's kind, success rule, threshold
    and config (keys ``nnpolicy_...``); ``origin`` adds keys of its own (``nnpolicy_`` added to
    each). The actions are stored as the buffer holds them (float64, as executed). Returns the
    dataset's folder.
    """
    minari = minari_module()
    from minari.data_collector import EpisodeBuffer

    if policy.buffer.episodes == 0:
        raise NNPolicyError("the policy's buffer holds no episode; there is nothing to export")
    with datasets_folder(datasets_path) as root:
        _check_new_id(minari, dataset_id, root)
        traced = trace_episodes(policy)
        reports_success = all(t.successes is not None for t in traced)
        buffer = policy.buffer
        episodes = []
        for number, (start, length, trace) in enumerate(
            zip(buffer.starts, buffer.lengths, traced, strict=True)
        ):
            rows = slice(int(start), int(start) + int(length))
            ends = np.zeros(int(length), dtype=bool)
            episodes.append(
                EpisodeBuffer(
                    id=number,
                    seed=trace.seed,
                    observations=np.vstack([buffer.observations[rows], trace.final_observation]),
                    actions=buffer.actions[rows].copy(),
                    rewards=buffer.rewards[rows].copy(),
                    terminations=_last(ends, trace.terminated),
                    truncations=_last(ends, trace.truncated),
                    infos={"is_success": trace.successes} if reports_success else {},
                )
            )
        env = policy.make_env()
        c = policy.config
        rule = (
            "info['is_success'] held on a step"
            if c.success == "info"
            else f"return >= {c.threshold:g}"
        )
        from nnpolicy import __version__

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # for the fields left unset
                dataset = minari.create_dataset_from_buffers(
                    dataset_id=dataset_id,
                    buffer=episodes,
                    env=env,
                    algorithm_name=f"nnpolicy {policy.kind.upper().replace('NN', 'NN-')}",
                    author=author,
                    author_email=author_email,
                    code_permalink=code_permalink,
                    description=description
                    or (
                        f"The {buffer.episodes} successful episodes ({rule}) that nnpolicy's "
                        f"{policy.kind} stored on {policy.env_id} in {policy.iterations_done} "
                        f"iterations, seed {c.seed}"
                    ),
                    requirements=[f"nnpolicy>={__version__}"],
                    data_format="hdf5",
                    jpeg_encoding=False,
                )
        except ValueError as error:  # a malformed id, as Minari words it
            raise NNPolicyError(f"cannot create Minari dataset {dataset_id!r}: {error}") from None
        finally:
            env.close()
        metadata = {
            "policy": policy.kind,
            "env_id": policy.env_id,
            "success": c.success,
            "threshold": float(c.threshold),
            "admission_threshold": float(policy.admission_threshold),
            "iterations_done": int(policy.iterations_done),
            "env_steps": int(policy.env_steps),
            "config": json.dumps(c.to_dict(), sort_keys=True),
            "version": __version__,
            **(origin or {}),
        }
        dataset.storage.update_metadata({METADATA_PREFIX + k: v for k, v in metadata.items()})
        return Path(dataset.storage.data_path).parent


def _last(flags: np.ndarray, value: bool) -> np.ndarray:
    out = flags.copy()
    out[-1] = value
    return out


def _check_new_id(minari: Any, dataset_id: str, root: Path) -> None:
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        parse_dataset_id(dataset_id)
        where = Path(get_dataset_path(dataset_id))
    except (ValueError, AssertionError) as error:
        raise NNPolicyError(f"{dataset_id!r} is no Minari dataset id ({error})") from None
    if where.exists():
        raise NNPolicyError(
            f"a Minari dataset {dataset_id!r} already exists in {root}; choose another id "
            f"(e.g. a higher -vN) or remove {where}"
        )


# ----- in -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DatasetEpisodes:
    """A Minari dataset's episodes, checked: what a policy can be built from."""

    dataset_id: str
    env_spec: gym.envs.registration.EnvSpec
    observations: list[np.ndarray]
    """Per episode, (L + 1, obs) float64: the observations, the last one after the last step."""
    actions: list[np.ndarray]
    """Per episode, (L, act) float64."""
    rewards: list[np.ndarray]
    """Per episode, (L,) float64."""
    successes: list[bool] | None
    """Per episode, whether ``info["is_success"]`` held on a step; None when the dataset's
    infos hold no ``is_success``."""
    metadata: dict[str, Any]
    """The ``nnpolicy_...`` metadata of a dataset nnpolicy exported, without the prefix."""

    @property
    def returns(self) -> np.ndarray:
        """Each episode's return."""
        return np.array([float(r.sum()) for r in self.rewards])


def read_dataset(dataset_id: str, *, datasets_path: str | Path | None = None) -> DatasetEpisodes:
    """Load the local Minari dataset ``dataset_id`` and check it (never downloads)."""
    minari = minari_module()
    with datasets_folder(datasets_path) as root:
        local = minari.list_local_datasets()
        if dataset_id not in local:
            known = ", ".join(sorted(local)[:5]) or "none"
            raise NNPolicyError(
                f"no Minari dataset {dataset_id!r} in {root} (local datasets: {known}); "
                f"{DATASETS_VARIABLE} or --datasets chooses the folder"
            )
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                dataset = minari.load_dataset(dataset_id)
        except Exception as error:  # a damaged dataset may fail anywhere in h5py or minari
            raise NNPolicyError(
                f"cannot read Minari dataset {dataset_id!r}: {type(error).__name__}: {error}"
            ) from None
        spec = dataset.env_spec
        if spec is None:
            raise NNPolicyError(
                f"Minari dataset {dataset_id!r} records no environment spec, so its environment "
                "cannot be recovered to act and evaluate in"
            )
        observation_space = _flat_box(dataset.observation_space, dataset_id, "observation")
        action_space = _flat_box(dataset.action_space, dataset_id, "action")
        if not np.all(np.isfinite(action_space.low)) or not np.all(np.isfinite(action_space.high)):
            raise NNPolicyError(f"Minari dataset {dataset_id!r} has an unbounded action space")
        obs, act = observation_space.shape[0], action_space.shape[0]
        observations, actions, rewards, successes = [], [], [], []
        reports = True
        try:
            episodes = list(dataset.iterate_episodes())
        except Exception as error:
            raise NNPolicyError(
                f"cannot read the episodes of Minari dataset {dataset_id!r}: "
                f"{type(error).__name__}: {error}"
            ) from None
        if not episodes:
            raise NNPolicyError(f"Minari dataset {dataset_id!r} holds no episode")
        for episode in episodes:
            where = f"Minari dataset {dataset_id!r}, episode {episode.id}"
            length = len(_numbers(episode.rewards, where, "rewards", 1))
            if length < 1:
                raise NNPolicyError(f"{where} has no step")
            observations.append(
                _shaped(episode.observations, (length + 1, obs), where, "observations")
            )
            actions.append(_shaped(episode.actions, (length, act), where, "actions"))
            rewards.append(_shaped(episode.rewards, (length,), where, "rewards"))
            flags = (episode.infos or {}).get("is_success")
            if flags is None:
                reports = False
            else:
                flags = np.asarray(flags)
                if flags.dtype.kind not in "biu" or flags.ndim != 1:
                    raise NNPolicyError(f"{where}: infos['is_success'] is not a list of flags")
                successes.append(bool(flags.any()))
        metadata = {
            key[len(METADATA_PREFIX) :]: _plain(value)
            for key, value in dataset.storage.metadata.items()
            if key.startswith(METADATA_PREFIX)
        }
        return DatasetEpisodes(
            dataset_id,
            spec,
            observations,
            actions,
            rewards,
            successes if reports else None,
            metadata,
        )


def _plain(value: Any) -> Any:
    """A metadata value as plain Python (HDF5 gives numpy scalars and bytes)."""
    if isinstance(value, np.generic):
        value = value.item()
    return value.decode() if isinstance(value, bytes) else value


def _flat_box(space: Any, dataset_id: str, what: str) -> spaces.Box:
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise NNPolicyError(
            f"Minari dataset {dataset_id!r} has a {what} space {space}; NN policies need a flat Box"
        )
    return space


def _numbers(values: Any, where: str, name: str, ndim: int) -> np.ndarray:
    array = np.asarray(values)
    if array.dtype.kind not in "fiub" or array.ndim != ndim:
        raise NNPolicyError(
            f"{where}: {name} must be {ndim}-dimensional numbers, got dtype {array.dtype} "
            f"and shape {array.shape}"
        )
    return array


def _shaped(values: Any, shape: tuple[int, ...], where: str, name: str) -> np.ndarray:
    array = _numbers(values, where, name, len(shape))
    if array.shape != shape:
        raise NNPolicyError(f"{where}: {name} has shape {array.shape}, expected {shape}")
    array = array.astype(np.float64)
    if not np.all(np.isfinite(array)):
        raise NNPolicyError(f"{where}: {name} holds NaN or infinite values")
    return array


def dataset_environment(
    data: DatasetEpisodes, config: NNConfig
) -> tuple[str, dict[str, Any], NNConfig]:
    """The env id, env arguments and config a policy of ``data``'s environment runs on.

    The spec's time limit and ``ActionRepeat`` enter the config (a config that asks for other
    ones is refused); an id this process has not registered is registered from the spec. The
    environment is made once, and its spaces must be the dataset's.
    """
    spec = data.env_spec
    name = f"Minari dataset {data.dataset_id!r}"
    repeat = 1
    for wrapper in spec.additional_wrappers:
        if wrapper.name not in CARRIED_WRAPPERS:
            raise NNPolicyError(
                f"{name}'s environment is wrapped in {wrapper.name}, which a policy cannot carry "
                f"into its copies of the environment (it carries {', '.join(CARRIED_WRAPPERS)})"
            )
        if wrapper.name == "ActionRepeat":
            repeat *= int((wrapper.kwargs or {}).get("repeat", 1))
    suites.prepare(spec.id)
    if spec.id not in gym.registry:
        gym.register(
            id=spec.id,
            entry_point=spec.entry_point,
            kwargs=dict(spec.kwargs),
            max_episode_steps=spec.max_episode_steps,
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make(spec)
    except Exception as error:
        raise NNPolicyError(
            f"{name}'s environment {spec.id!r} cannot be recovered: {type(error).__name__}: {error}"
        ) from None
    try:
        observation_size = data.observations[0].shape[1]
        action_size = data.actions[0].shape[1]
        got_obs = int(np.prod(env.observation_space.shape or (0,)))
        got_act = env.action_space.shape
        if got_obs != observation_size or got_act != (action_size,):
            raise NNPolicyError(
                f"{name} holds observations of {observation_size} and actions of {action_size} "
                f"numbers, but its environment {spec.id!r} has spaces {env.observation_space} and "
                f"{env.action_space}"
            )
    finally:
        env.close()
    registered = gym.spec(spec.id)
    kwargs = {
        k: v
        for k, v in spec.kwargs.items()
        if registered.kwargs.get(k, object()) != v and k != "render_mode"
    }
    limit = spec.max_episode_steps
    changes: dict[str, Any] = {}
    if repeat > 1:
        if config.action_repeat not in (1, repeat):
            raise NNPolicyError(
                f"{name}'s environment repeats each action {repeat} times but the config asks "
                f"for action_repeat={config.action_repeat}; leave it out"
            )
        changes["action_repeat"] = repeat
    if limit is not None and limit != registered.max_episode_steps:
        if config.max_episode_steps not in (None, limit):
            raise NNPolicyError(
                f"{name}'s environment has a time limit of {limit} steps but the config asks "
                f"for max_episode_steps={config.max_episode_steps}; leave it out"
            )
        changes["max_episode_steps"] = limit
    return spec.id, kwargs, replace(config, **changes)


def check_fits(policy: NNPolicy, data: DatasetEpisodes) -> None:
    """Refuse a dataset whose observations or actions are not the policy's."""
    observation_size = data.observations[0].shape[1]
    action_size = data.actions[0].shape[1]
    if (observation_size, action_size) != (policy.observation_size, policy.action_size):
        raise NNPolicyError(
            f"Minari dataset {data.dataset_id!r} holds observations of {observation_size} and "
            f"actions of {action_size} numbers; the policy's environment {policy.env_id} has "
            f"{policy.observation_size} and {policy.action_size}"
        )


def fill_from_dataset(policy: NNPolicy, data: DatasetEpisodes, take_all: bool = False) -> int:
    """Store ``data``'s episodes in ``policy``: those its admission rule admits, or all.

    The episodes go through the rule as one batch of training episodes would (return >= tau,
    ``info["is_success"]`` with success info, the top-k bar), in the dataset's order. Returns
    how many were stored; none is refused with the best return the dataset holds.
    """
    check_fits(policy, data)
    if policy.config.success == "info" and data.successes is None and not take_all:
        raise NNPolicyError(
            f"Minari dataset {data.dataset_id!r} records no info['is_success']; judge success "
            "by return (success return, with a threshold) or take every episode"
        )
    flags = data.successes or [False] * len(data.rewards)
    episodes = [
        Episode(obs[:-1], actions, rewards, success)
        for obs, actions, rewards, success in zip(
            data.observations, data.actions, data.rewards, flags, strict=True
        )
    ]
    chosen = episodes if take_all else policy.hooks.admit.admit(policy, episodes)
    if not chosen:
        c = policy.config
        rule = (
            "info['is_success']"
            if c.success == "info"
            else f"return >= {policy.admission_threshold:g}; the best return is "
            f"{float(data.returns.max()):g}"
        )
        raise NNPolicyError(
            f"none of the {len(episodes)} episodes of Minari dataset {data.dataset_id!r} "
            f"meets the admission rule ({rule}); lower the threshold or take every episode"
        )
    before = policy.buffer.episodes
    policy.store(chosen)
    return policy.buffer.episodes - before


def recorded_rule(data: DatasetEpisodes) -> dict[str, Any]:
    """The success rule and threshold a dataset nnpolicy exported records (flag names; {} for
    a dataset of another origin).
    """
    found = {}
    if isinstance(data.metadata.get("success"), str):
        found["success"] = data.metadata["success"]
    if isinstance(data.metadata.get("threshold"), int | float):
        found["threshold"] = float(data.metadata["threshold"])
    return found


def policy_from_dataset(
    cls: type[NNPolicy],
    dataset_id: str,
    config: NNConfig | None = None,
    *,
    take_all: bool = False,
    datasets_path: str | Path | None = None,
) -> NNPolicy:
    """A ``cls`` policy on ``dataset_id``'s environment holding the dataset's admitted episodes.

    ``config`` None: the paper's config, with the success rule and threshold a dataset that
    nnpolicy exported records (``recorded_rule``).
    """
    data = read_dataset(dataset_id, datasets_path=datasets_path)
    if config is None:
        config = NNConfig().with_options(**recorded_rule(data))
    env_id, env_kwargs, config = dataset_environment(data, config)
    policy = cls(env_id, config, env_kwargs=env_kwargs)
    fill_from_dataset(policy, data, take_all)
    return policy


__all__ = [
    "DatasetEpisodes",
    "TracedEpisode",
    "check_fits",
    "dataset_environment",
    "export_dataset",
    "fill_from_dataset",
    "minari_module",
    "policy_from_dataset",
    "read_dataset",
    "recorded_rule",
    "trace_episodes",
]
