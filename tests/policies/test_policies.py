import json

import gymnasium as gym
import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import BruteForceIndex
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy, state_histories
from nnpolicy.rollout.episodes import EVALUATE

POINT = "nnpolicy/PointMass-v0"


def success_curve(cls, seed, iterations=6):
    curve = []
    config = NNConfig(train_episodes=50, eval_episodes=50, seed=seed)
    cls(POINT, config).learn(iterations, callback=lambda m: curve.append(m["eval_success_rate"]))
    return curve


@pytest.mark.parametrize("cls", [NN1, NN2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_both_policies_solve_the_point_mass_within_a_few_iterations(cls, seed):
    curve = success_curve(cls, seed)
    assert max(curve) == 1.0
    assert min(curve[2:]) >= 0.9


def test_nn1_replays_the_episode_keyed_by_the_nearest_initial_state():
    policy = NN1(POINT, NNConfig())
    starts = np.array([[0.0, 0.0, 0.0, 0.0], [0.05, 0.0, 0.0, 0.0], [0.0, 0.05, 0.0, 0.0]])
    for number, start in enumerate(starts):
        length = 3 + number
        observations = np.vstack([start, np.full((length - 1, 4), 9.0)])
        actions = np.full((length, 2), 0.1 * (number + 1))
        policy.buffer.add(observations, actions, np.ones(length))
    policy.rebuild_index()
    assert policy.retrieve(starts).tolist() == [0, 1, 2]
    plans = policy.begin(starts[[2]] + 0.001)
    assert plans.shape == (1, policy.horizon, 2)
    assert np.allclose(plans[0, :5], 0.3) and np.all(plans[0, 5:] == 0.0)  # centre after the end


def test_nn2_takes_the_action_of_the_nearest_state_history():
    policy = NN2(POINT, NNConfig(history=2))
    observations = np.array([[0.0, 0, 0, 0], [1.0, 0, 0, 0], [2.0, 0, 0, 0]])
    actions = np.array([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    policy.buffer.add(observations, actions, np.ones(3))
    policy.rebuild_index()
    assert np.array_equal(policy.keys(0), state_histories(observations, 2))
    state = policy.begin(observations[[0]])
    rows = np.zeros(1, dtype=np.int64)
    assert np.allclose(policy.act(state, observations[[0]], 0, rows), [[0.1, 0.1]])
    assert np.allclose(policy.act(state, observations[[1]], 1, rows), [[0.2, 0.2]])
    assert np.allclose(policy.act(state, observations[[2]], 2, rows), [[0.3, 0.3]])


def test_nn2_in_an_episode_queries_the_same_histories_the_buffer_stores():
    policy = NN2(POINT, NNConfig(train_episodes=50, eval_episodes=0, seed=4))
    policy.learn(2)
    episode = policy.run_episodes(1, EVALUATE, 99, explore=False)[0]
    reference = BruteForceIndex(policy.key_size)
    reference.add(policy.keys(0))
    _, rows = reference.search(state_histories(episode.observations, 4))
    assert np.allclose(episode.actions, policy.buffer.actions[rows])


def test_same_seed_same_metrics_and_batching_does_not_change_evaluation():
    def metrics(**overrides):
        rows = []
        config = NNConfig().with_options(train_episodes=30, eval_episodes=30, seed=7, **overrides)
        policy = NN2(POINT, config).learn(3, callback=rows.append)
        for row in rows:
            row.pop("wall_time_s")
        return rows, policy

    first, policy = metrics()
    second, _ = metrics()
    assert first == second
    wide = NN2(POINT, NNConfig(batch_episodes=25, seed=7))
    wide.buffer = policy.buffer
    wide.rebuild_index()
    assert wide.evaluate(40) == policy.evaluate(40)


def test_uniform_actions_while_the_buffer_is_empty():
    policy = NN1(POINT, NNConfig(seed=0))
    episode = policy.run_episodes(1, EVALUATE, 0, explore=False)[0]
    assert len(policy.index) == 0
    assert np.abs(episode.actions).max() <= 1.0 and episode.actions.std() > 0.3


def test_capped_buffer_evicts_whole_oldest_episodes():
    policy = NN2(POINT, NNConfig(train_episodes=50, eval_episodes=0, buffer_size=200, seed=1))
    policy.learn(3)
    assert 0 < policy.buffer_units() <= 200
    assert len(policy.index) == policy.buffer.steps
    reference = BruteForceIndex(policy.key_size)  # rows still point at the right tuples
    reference.add(policy.keys(0))
    queries = policy.keys(0)[::7] + 1e-4
    assert np.array_equal(policy.index.search(queries)[1], reference.search(queries)[1])
    capped = NN1(POINT, NNConfig(train_episodes=50, eval_episodes=0, buffer_size=5, seed=1))
    capped.learn(3)
    assert capped.buffer.episodes == 5 == len(capped.index)


def test_predict_follows_an_episode_step_by_step():
    policy = NN1(POINT, NNConfig(train_episodes=50, eval_episodes=0, seed=0)).learn(2)
    env = gym.make(POINT)
    observation, _ = env.reset(seed=123)
    plan = policy.begin(observation[None])[0]
    state = None
    for step in range(5):
        action, state = policy.predict(observation, state)
        assert np.allclose(action, plan[step])
        observation, *_ = env.step(action)
    with pytest.raises(NNPolicyError, match="expected 4"):
        policy.predict(np.zeros(3))


def test_a_real_short_run_on_sparse_reacher_beats_random_actions():
    policy = NN1("nnpolicy/SparseReacher-v0", NNConfig(seed=0))
    random_rate = policy.evaluate(100).success_rate  # empty buffer: uniform random actions
    curve = []
    policy.learn(3, callback=lambda m: curve.append(m["eval_success_rate"]))
    assert curve[-1] > random_rate + 0.15


def test_save_load_round_trip(tmp_path):
    policy = NN2(POINT, NNConfig(train_episodes=40, eval_episodes=0, seed=2)).learn(2)
    policy.save(tmp_path / "p")
    loaded = NNPolicy.load(tmp_path / "p")
    assert isinstance(loaded, NN2) and loaded.iterations_done == 2
    assert loaded.evaluate(30) == policy.evaluate(30)
    with pytest.raises(NNPolicyError, match="not nn1"):
        NN1.load(tmp_path / "p")


def test_a_saved_automatic_index_that_gave_way_to_the_graph_loads_as_the_graph(
    tmp_path, monkeypatch
):
    from nnpolicy.index import AutoIndex
    from nnpolicy.policies import base

    # a floor above any recall: every build of the inverted file gives way to the graph
    def early_switch(kind, dim):
        assert kind == "auto"
        return AutoIndex(dim, switch_at=100, recall_floor=1.01)

    monkeypatch.setattr(base, "make_index", early_switch)
    policy = NN2(POINT, NNConfig(train_episodes=40, eval_episodes=0, seed=2)).learn(2)
    described = policy.index.describe()
    assert described["backend"] == "hnsw" and described["replaced_ivf_recall"] <= 1.0
    policy.save(tmp_path / "p")
    saved = json.loads((tmp_path / "p" / "policy.json").read_text())["index"]
    assert saved["backend"] == "hnsw" and saved["replaced_ivf_recall"] == 1.0
    loaded = NNPolicy.load(tmp_path / "p")
    assert loaded.index.describe() == described
    assert loaded.evaluate(30) == policy.evaluate(30)


@pytest.fixture
def saved(tmp_path):
    NN1(POINT, NNConfig(train_episodes=40, eval_episodes=0, seed=2)).learn(2).save(tmp_path / "p")
    return tmp_path / "p"


def test_loading_into_an_env_of_other_shapes_is_refused(saved):
    with pytest.raises(NNPolicyError, match="observation size 4 in the file but 10"):
        NNPolicy.load(saved, env="nnpolicy/SparseReacher-v0")


def buffer_file(saved):
    return saved / json.loads((saved / "policy.json").read_text())["buffer_file"]


def test_a_tampered_buffer_is_refused(saved):
    data = dict(np.load(buffer_file(saved)))
    data["actions"] = data["actions"] * 2
    np.savez(buffer_file(saved), **data)
    with pytest.raises(NNPolicyError, match="checksum"):
        NNPolicy.load(saved)


def rewrite_with_checksum(saved, name, array):
    """Replace one array and fix the checksum, as a careful forger would."""
    from nnpolicy.policies.storage import sha256

    path = buffer_file(saved)
    data = dict(np.load(path))
    data[name] = array
    np.savez(path, **data)
    meta = json.loads((saved / "policy.json").read_text())
    meta["buffer_sha256"] = sha256(path)
    (saved / "policy.json").write_text(json.dumps(meta))


def test_a_pickle_is_refused_even_with_a_matching_checksum(saved):
    rewrite_with_checksum(saved, "actions", np.array([{"evil": 1}], dtype=object))
    with pytest.raises(NNPolicyError, match="plain arrays"):
        NNPolicy.load(saved)


def test_wrong_shapes_in_the_file_are_refused(saved):
    observations = np.load(buffer_file(saved))["observations"]
    rewrite_with_checksum(saved, "observations", observations[:, :3])
    with pytest.raises(NNPolicyError, match="observations has shape"):
        NNPolicy.load(saved)


def test_corrupt_or_missing_files_are_refused(saved, tmp_path):
    (saved / "policy.json").write_text("{not json")
    with pytest.raises(NNPolicyError, match="not valid JSON"):
        NNPolicy.load(saved)
    with pytest.raises(NNPolicyError, match="not a folder"):
        NNPolicy.load(tmp_path / "missing")


def test_bad_config_values_are_refused():
    with pytest.raises(NNPolicyError, match="train_episodes"):
        NNConfig(train_episodes=-1)
    with pytest.raises(NNPolicyError, match="noise"):
        NNConfig().with_options(noise="pink")
    with pytest.raises(NNPolicyError, match="iterations"):
        NN1(POINT).learn(-2)


class NaNAfterThree(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2), {}

    def step(self, action):
        self.t += 1
        value = np.nan if self.t >= 3 else 0.0
        return np.full(2, value), 0.0, False, False, {}


@pytest.mark.filterwarnings("ignore:.*not within the observation space")
def test_a_nan_observation_stops_the_run_with_a_clear_error():
    gym.register("test/NaNAfterThree-v0", entry_point=NaNAfterThree, max_episode_steps=10)
    with pytest.raises(NNPolicyError, match="NaN or infinite observation at step 3"):
        NN1("test/NaNAfterThree-v0", NNConfig(train_episodes=1, eval_episodes=1)).learn(1)
