"""Minari datasets out of a run and back into NN-1 and NN-2 (real Minari, a temporary folder)."""

import json
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")

from minari.data_collector import EpisodeBuffer  # noqa: E402

from nnpolicy.cli import main  # noqa: E402
from nnpolicy.envs import ActionRepeat  # noqa: E402
from nnpolicy.errors import NNPolicyError  # noqa: E402
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy  # noqa: E402
from nnpolicy.rollout.make import make_env  # noqa: E402

REACHER = ["--env", "nnpolicy/SparseReacher-v0", "--train-episodes", "30", "--eval-episodes", "20"]
POINT = "nnpolicy/PointMass-v0"


@pytest.fixture
def store(tmp_path, monkeypatch):
    folder = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(folder))
    return folder


def one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize("kind", ["nn1", "nn2"])
def test_exported_run_imports_to_the_same_evaluation(kind, tmp_path, store, capsys):
    run, imported = tmp_path / "run", tmp_path / "imported"
    args = ["train", *REACHER, "--policy", kind, "--iterations", "2", "--seed", "3"]
    assert main([*args, "--out", str(run)]) == 0
    dataset_id = f"nnpolicy/reacher-{kind}-v0"
    assert main(["export-dataset", str(run), "--id", dataset_id, "--datasets", str(store)]) == 0
    original = NNPolicy.load(run / "checkpoint")

    dataset = minari.load_dataset(dataset_id)
    assert dataset.total_episodes == original.buffer.episodes
    assert dataset.total_steps == original.buffer.steps
    env = dataset.recover_environment()
    assert env.spec.id == "nnpolicy/SparseReacher-v0" and env.spec.max_episode_steps == 50
    meta = dataset.storage.metadata
    assert meta["nnpolicy_policy"] == kind and meta["nnpolicy_success"] == "return"
    assert float(meta["nnpolicy_threshold"]) == original.config.threshold
    assert json.loads(meta["nnpolicy_config"]) == original.config.to_dict()
    first = dataset[0]
    length = int(original.buffer.lengths[0])
    assert first.observations.shape == (length + 1, original.observation_size)
    np.testing.assert_array_equal(first.observations[:-1], original.buffer.observations[:length])
    np.testing.assert_array_equal(first.actions, original.buffer.actions[:length])
    assert first.terminations[-1] or first.truncations[-1]
    # each episode's recorded seed and actions give back its observations, the last included
    replay = dataset.recover_environment()
    observation, _ = replay.reset(seed=_seed(dataset, 0))
    for step, action in enumerate(first.actions):
        np.testing.assert_allclose(observation, first.observations[step], rtol=1e-9, atol=1e-9)
        observation, *_ = replay.step(action)
    np.testing.assert_allclose(observation, first.observations[-1], rtol=1e-9, atol=1e-9)

    cls = NN1 if kind == "nn1" else NN2
    rebuilt = cls.from_dataset(dataset_id, original.config, datasets_path=store)
    np.testing.assert_array_equal(rebuilt.buffer.observations, original.buffer.observations)
    np.testing.assert_array_equal(rebuilt.buffer.actions, original.buffer.actions)
    assert rebuilt.evaluate(20).success_rate == original.evaluate(20).success_rate
    # the command line: a run built from the dataset, evaluated as any run is
    train = ["train", "--dataset", dataset_id, "--policy", kind, "--iterations", "0"]
    assert main([*train, "--seed", "3", "--out", str(imported)]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(imported), "--episodes", "20"]) == 0
    assert main(["evaluate", str(run), "--episodes", "20"]) == 0
    mine, theirs = (
        json.loads((folder / "evaluations.jsonl").read_text().splitlines()[-1])
        for folder in (imported, run)
    )
    assert mine["success_rate"] == theirs["success_rate"]
    assert mine["return_mean"] == theirs["return_mean"]


def _seed(dataset, number):
    import h5py

    path = dataset.storage.data_path / "main_data.hdf5"
    with h5py.File(path, "r") as file:
        return int(file[f"episode_{number}"].attrs["seed"])


def test_action_repeat_and_time_limit_travel_with_the_dataset(tmp_path, store):
    config = NNConfig().with_options(
        train_episodes=30, eval_episodes=5, action_repeat=2, max_episode_steps=60
    )
    policy = NN2("nnpolicy/SparseReacher-v0", config).learn(2)
    assert policy.buffer.episodes > 0
    policy.export_dataset("reacher-repeat-v0", datasets_path=store)
    env = minari.load_dataset("reacher-repeat-v0").recover_environment()
    assert isinstance(env, ActionRepeat) and env.repeat == 2
    assert env.spec.max_episode_steps == 60
    rebuilt = NN2.from_dataset("reacher-repeat-v0", NNConfig(eval_episodes=5), datasets_path=store)
    assert rebuilt.config.action_repeat == 2 and rebuilt.config.max_episode_steps == 60
    assert rebuilt.evaluate(10).success_rate == policy.evaluate(10).success_rate


def random_dataset(dataset_id, episodes=12, seed=0, env_id=POINT, **overrides):
    """A dataset of another origin: uniform random actions, recorded step by step."""
    env = make_env(env_id)
    rng = np.random.default_rng(seed)
    buffers = []
    for number in range(episodes):
        observation, _ = env.reset(seed=seed * 1000 + number)
        observations, actions, rewards, ends = [observation], [], [], []
        done = False
        while not done:
            action = rng.uniform(env.action_space.low, env.action_space.high)
            observation, reward, terminated, truncated, _ = env.step(action)
            observations.append(observation)
            actions.append(action)
            rewards.append(reward)
            ends.append((terminated, truncated))
            done = terminated or truncated
        buffers.append(
            EpisodeBuffer(
                id=number,
                seed=seed * 1000 + number,
                observations=np.array(observations),
                actions=np.array(actions),
                rewards=np.array(rewards),
                terminations=np.array([t for t, _ in ends]),
                truncations=np.array([t for _, t in ends]),
                infos={},
            )
        )
    for patch in overrides.get("patch", ()):
        patch(buffers)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # no eval_env
        return minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=overrides.get("env", env),
            observation_space=overrides.get("observation_space"),
            algorithm_name="uniform random",
            author="nnpolicy tests",
            author_email="tests@example.org",
            code_permalink="https://example.org",
            description="random actions",
        )


class Shell(gym.Env):
    """An environment's spaces under a spec of our choosing (what another library may record)."""

    def __init__(self, env, spec):
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.spec = spec


def test_a_dataset_of_another_origin_goes_through_the_admission_rule(store):
    dataset = random_dataset("point-random-v0", episodes=30)
    returns = [float(e.rewards.sum()) for e in dataset.iterate_episodes()]
    tau = float(np.median(returns))
    admitted = sum(r >= tau for r in returns)
    policy = NN2.from_dataset("point-random-v0", NNConfig(threshold=tau), datasets_path=store)
    assert policy.buffer.episodes == admitted
    everything = NN1.from_dataset("point-random-v0", NNConfig(threshold=tau), take_all=True)
    assert everything.buffer.episodes == 30
    again = NN2.from_dataset("point-random-v0", NNConfig(threshold=tau))
    assert again.evaluate(10).success_rate == policy.evaluate(10).success_rate  # deterministic


def test_bad_datasets_are_refused_in_one_line(tmp_path, store, capsys):
    random_dataset("point-random-v0", episodes=3)
    wide = gym.spaces.Box(-np.inf, np.inf, (5,), np.float64)

    def widen(buffers):
        for b in buffers:
            object.__setattr__(
                b, "observations", np.hstack([b.observations, b.observations[:, :1]])
            )

    random_dataset("point-wide-v0", episodes=2, observation_space=wide, patch=[widen])

    def poison(buffers):
        buffers[1].observations[3, 0] = np.nan

    random_dataset("point-nan-v0", episodes=2, patch=[poison])
    lost = gym.envs.registration.EnvSpec(
        "nnpolicy/Vanished-v0", entry_point="nnpolicy.envs.nowhere:Nothing", max_episode_steps=10
    )
    random_dataset("point-lost-v0", episodes=2, env=Shell(make_env(POINT), lost))
    random_dataset("point-unknown-v0", episodes=2, env=Shell(make_env(POINT), None))
    out = tmp_path / "run"
    cases = {
        "point-missing-v0": "no Minari dataset",
        "point-wide-v0": "observations of 5",
        "point-nan-v0": "NaN or infinite",
        "point-lost-v0": "cannot be recovered",
        "point-unknown-v0": "records no environment spec",
    }
    for dataset_id, words in cases.items():
        with pytest.raises(NNPolicyError, match=words):
            NN2.from_dataset(dataset_id, datasets_path=store)
        code = main(["train", "--dataset", dataset_id, "--iterations", "0", "--out", str(out)])
        assert code == 2 and words in one_line_error(capsys)
        assert not out.exists()
    strict = NNConfig(threshold=1e9)
    with pytest.raises(NNPolicyError, match="none of the 3 episodes"):
        NN2.from_dataset("point-random-v0", strict)
    with pytest.raises(NNPolicyError, match="records no info"):
        NN2.from_dataset("point-random-v0", NNConfig().with_options(success="info"))
    code = main(["train", "--dataset", "point-random-v0", "--resume", "--out", str(out)])
    assert code == 2 and "--resume" in one_line_error(capsys)
    code = main(
        [
            "train",
            "--dataset",
            "point-random-v0",
            "--env",
            "nnpolicy/SparseReacher-v0",
            "--out",
            str(out),
        ]
    )
    assert code == 2 and "leave --env out" in one_line_error(capsys)


def test_export_refusals(tmp_path, store, capsys):
    run, empty = tmp_path / "run", tmp_path / "empty"
    args = ["train", "--env", POINT, "--train-episodes", "20", "--eval-episodes", "5"]
    assert main([*args, "--iterations", "1", "--threshold", "1e9", "--out", str(empty)]) == 0
    capsys.readouterr()
    assert main(["export-dataset", str(empty), "--id", "point-v0"]) == 2
    assert "holds no episode" in one_line_error(capsys)
    assert main([*args, "--iterations", "1", "--threshold=-1e9", "--out", str(run)]) == 0
    assert main(["export-dataset", str(run), "--id", "point-v0"]) == 0
    capsys.readouterr()
    assert main(["export-dataset", str(run), "--id", "point-v0"]) == 2
    assert "already exists" in one_line_error(capsys)
    assert main(["export-dataset", str(run), "--id", "no version"]) == 2
    assert "no Minari dataset id" in one_line_error(capsys)
    assert main(["export-dataset", str(tmp_path / "none"), "--id", "other-v0"]) == 2
    one_line_error(capsys)
    # a policy built from a dataset has no run of its own to trace its episodes to
    imported = NN2.from_dataset("point-v0")
    with pytest.raises(NNPolicyError, match="not given back by any reset seed"):
        imported.export_dataset("point-again-v0")


def test_without_the_extra_the_commands_name_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "minari", None)
    assert main(["export-dataset", str(tmp_path), "--id", "x-v0"]) == 2
    assert "pip install 'nnpolicy[minari]'" in one_line_error(capsys)
    assert main(["train", "--dataset", "x-v0", "--out", str(tmp_path / "r")]) == 2
    assert "pip install 'nnpolicy[minari]'" in one_line_error(capsys)
