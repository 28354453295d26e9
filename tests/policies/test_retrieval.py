"""Retrieval beyond the paper: NN-1 that replans on drift, k neighbours, a decaying history."""

import json

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import BruteForceIndex
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy
from nnpolicy.policies.neighbours import combined_actions, drifted
from nnpolicy.policies.protocol import evaluation_episodes

POINT = "nnpolicy/PointMass-v0"
REACHER = "nnpolicy/SparseReacher-v0"


def metric_rows(policy, iterations):
    rows = []
    policy.learn(iterations, callback=rows.append)
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


def hand_built(policy, episodes):
    for observations, actions in episodes:
        policy.buffer.add(
            np.asarray(observations, float), np.asarray(actions, float), np.ones(len(actions))
        )
    policy.rebuild_index()
    return policy


# ----- NN-1 that replans when it drifts ------------------------------------------------------
def test_the_defaults_are_the_papers():
    c = NNConfig()
    assert c.nn1 is None and c.nn2 is None and c.keys is None
    flat = c.flat()
    assert (flat["replan_drift"], flat["neighbours"], flat["weighting"], flat["history_decay"]) == (
        None,
        1,
        "inverse-distance",
        1.0,
    )
    assert NN1(POINT).open_loop and NN1(POINT).step_index is None
    assert NN2(POINT).key_multipliers() is None


def test_replanning_with_an_unreachable_threshold_is_nn1_replay():
    # Reacher's episodes all last the horizon, so a followed episode never ends early
    config = NNConfig(train_episodes=20, eval_episodes=10, seed=0)
    paper = NN1(REACHER, config)
    hybrid = NN1(REACHER, config.with_options(**{"replan_drift": 1e300}))
    assert not hybrid.open_loop
    assert metric_rows(hybrid, 2) == metric_rows(paper, 2)
    for name, array in paper.buffer.state().items():
        if not name.startswith("replay"):  # the hybrid follows several episodes: no counts
            np.testing.assert_array_equal(hybrid.buffer.state()[name], array)
    assert len(hybrid.step_index) == hybrid.buffer.steps


def test_replanning_at_threshold_zero_takes_the_nearest_stored_state_every_step():
    hybrid = NN1(
        POINT, NNConfig().with_options(replan_drift=0.0, train_episodes=40, eval_episodes=0, seed=2)
    )
    hybrid.learn(2)
    assert hybrid.buffer.episodes > 1
    # NN-2 with a history of one observation retrieves the nearest stored state every step
    nn2 = NN2(POINT, NNConfig(history=1, seed=2))
    nn2.buffer = hybrid.buffer
    nn2.rebuild_index()
    for ours, theirs in zip(
        evaluation_episodes(hybrid, 10), evaluation_episodes(nn2, 10), strict=True
    ):
        np.testing.assert_array_equal(ours.actions, theirs.actions)


def test_replanning_follows_an_episode_then_continues_the_nearest_one():
    policy = NN1(POINT, NNConfig().with_options(replan_drift=0.5))
    a_obs = [[0, 0, 0, 0], [1, 0, 0, 0], [2, 0, 0, 0]]
    b_obs = [[0, 5, 0, 0], [0, 6, 0, 0], [0, 7, 0, 0], [0, 8, 0, 0]]
    hand_built(policy, [(a_obs, [[0.1, 0]] * 3), (b_obs, [[0.2, 0], [0.3, 0], [0.4, 0], [0.5, 0]])])
    state = policy.begin(np.array([[0.1, 0, 0, 0]]))
    assert state.tolist() == [[0, 3]]  # episode a: rows 0 to 2
    rows = np.zeros(1, dtype=np.int64)
    act = lambda obs, step: policy.act(state, np.array([obs], float), step, rows)[0].tolist()  # noqa: E731
    assert act([0.1, 0, 0, 0], 0) == [0.1, 0]  # within 0.5 of a's step 0
    assert act([1.4, 0, 0, 0], 1) == [0.1, 0]  # within 0.5 of a's step 1
    assert act([0, 6.1, 0, 0], 2) == [0.3, 0]  # drifted: b's step 1 is nearest
    assert state.tolist() == [[5, 7]]  # now following b from its step 2
    assert act([0, 7.2, 0, 0], 3) == [0.4, 0]
    assert act([0, 8.0, 0, 0], 4) == [0.5, 0]
    assert act([0, 8.1, 0, 0], 5) == [0.5, 0]  # b ended: re-retrieved, b's last step


def test_drift_is_measured_in_the_key_space():
    stored = np.zeros((3, 2))
    observations = np.array([[0.3, 0.4], [0.3, 0.41], [0.0, 0.0]])
    inside = np.array([True, True, False])
    assert drifted(observations, stored, inside, 0.5).tolist() == [False, True, True]
    assert drifted(stored, stored, np.ones(3, bool), 0.0).tolist() == [False] * 3
    policy = NN1(REACHER, NNConfig().with_options(replan_drift=1.0, key_scale="std"))
    assert policy.key_weights is not None  # measured over whole episodes, as NN-2's
    np.testing.assert_array_equal(
        policy.weighted_observations(np.ones((1, policy.observation_size)))[0], policy.key_weights
    )


def test_predict_replans_as_evaluation_does():
    policy = NN1(
        POINT,
        NNConfig().with_options(replan_drift=0.05, train_episodes=40, eval_episodes=0, seed=1),
    )
    policy.learn(1)
    episode = evaluation_episodes(policy, 1)[0]
    state, actions = None, []
    for step, observation in enumerate(episode.observations):
        action, state = policy.predict(observation, state, episode_start=step == 0)
        actions.append(action)
    np.testing.assert_array_equal(np.array(actions), episode.actions)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # the recall check once overflowed here
@pytest.mark.parametrize("index", ["exact", "ivf", "hnsw"])
def test_a_saved_replanning_policy_continues_as_an_uninterrupted_one(tmp_path, index):
    config = NNConfig().with_options(
        replan_drift=0.05, train_episodes=20, eval_episodes=5, buffer_size=15, index=index, seed=3
    )
    whole = NN1(POINT, config)
    whole_rows = metric_rows(whole, 3)
    part = NN1(POINT, config)
    part_rows = metric_rows(part, 1)
    part.save(tmp_path / "p")
    saved = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert saved["step_index_state"]["backend"] == index
    resumed = NNPolicy.load(tmp_path / "p")
    part_rows += metric_rows(resumed, 2)
    assert part_rows == whole_rows
    queries = np.random.default_rng(0).uniform(-0.5, 0.5, (40, 4))
    np.testing.assert_array_equal(
        resumed.step_index.search(queries)[1], whole.step_index.search(queries)[1]
    )
    assert len(resumed.step_index) == resumed.buffer.steps


def test_a_step_index_that_the_config_does_not_ask_for_is_refused(tmp_path):
    NN1(POINT, NNConfig().with_options(replan_drift=0.1, train_episodes=20, eval_episodes=0)).learn(
        1
    ).save(tmp_path / "p")
    meta_path = tmp_path / "p" / "policy.json"
    meta = json.loads(meta_path.read_text())
    meta["config"]["nn1"] = None
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(NNPolicyError, match="step_index_state but the config has no replan"):
        NNPolicy.load(tmp_path / "p")
    meta["step_index_state"] = {"backend": "lsh"}
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(NNPolicyError, match="backend must be one of exact, ivf, hnsw"):
        NNPolicy.load(tmp_path / "p")


# ----- k neighbours ---------------------------------------------------------------------------
def test_combining_neighbours():
    actions = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]])
    squared = np.array([[1.0, 4.0, 16.0]])  # distances 1, 2, 4: weights 4/7, 2/7, 1/7
    np.testing.assert_allclose(
        combined_actions(actions, squared, "inverse-distance"), [[4 / 7, 2 / 7]]
    )
    np.testing.assert_allclose(combined_actions(actions, squared, "uniform"), [[1 / 3, 1 / 3]])
    exact = np.array([[0.0, 0.0, 1.0]])  # two at distance 0 share all the weight
    np.testing.assert_allclose(combined_actions(actions, exact, "inverse-distance"), [[0.5, 0.5]])
    one = combined_actions(actions[:, :1], squared[:, :1], "inverse-distance")
    np.testing.assert_array_equal(one, actions[:, 0])  # k = 1: the nearest action itself


@pytest.mark.parametrize("index", ["exact", "ivf"])
def test_nn2_with_k_neighbours_combines_the_nearest_histories(index):
    observations = [[0.0, 0, 0, 0], [1.0, 0, 0, 0], [3.0, 0, 0, 0]]
    actions = [[0.1, 0.1], [0.4, 0.4], [0.9, 0.9]]
    rows = np.zeros(1, dtype=np.int64)
    answers = {}
    for k, weighting in (
        (1, "inverse-distance"),
        (2, "uniform"),
        (2, "inverse-distance"),
        (5, "uniform"),
    ):
        policy = hand_built(
            NN2(
                POINT,
                NNConfig().with_options(history=1, neighbours=k, weighting=weighting, index=index),
            ),
            [(observations, actions)],
        )
        query = np.array([[0.25, 0, 0, 0]])
        answers[k, weighting] = policy.act(policy.begin(query), query, 0, rows)[0, 0]
    assert answers[1, "inverse-distance"] == pytest.approx(0.1)
    assert answers[2, "uniform"] == pytest.approx(0.25)
    assert answers[2, "inverse-distance"] == pytest.approx(
        (0.1 / 0.25 + 0.4 / 0.75) / (1 / 0.25 + 1 / 0.75), rel=1e-3
    )
    assert answers[5, "uniform"] == pytest.approx(np.mean([0.1, 0.4, 0.9]))  # all 3 stored


def test_nn2_with_one_neighbour_is_the_paper_and_more_learn_deterministically(tmp_path):
    config = NNConfig(train_episodes=30, eval_episodes=20, seed=5)
    assert metric_rows(NN2(POINT, config.with_options(**{"neighbours": 1})), 2) == (
        metric_rows(NN2(POINT, config), 2)
    )
    k3 = config.with_options(**{"neighbours": 3})
    first, again = NN2(POINT, k3), NN2(POINT, k3)
    assert metric_rows(first, 2) == metric_rows(again, 2)
    first.save(tmp_path / "k3")
    loaded = NNPolicy.load(tmp_path / "k3")
    assert loaded.config.nn2 is not None and loaded.config.nn2.neighbours == 3
    assert loaded.evaluate(10) == first.evaluate(10)


# ----- a history distance that decays with age ------------------------------------------------
def test_history_decay_one_is_the_plain_key_and_below_one_weighs_the_past_less():
    keys = np.random.default_rng(0).standard_normal((5, 8))
    plain = NN2(POINT, NNConfig().with_options(history=2, history_decay=1.0))
    assert plain.weighted(keys) is keys
    decayed = NN2(POINT, NNConfig().with_options(history=2, history_decay=0.25))
    np.testing.assert_allclose(decayed.key_multipliers(), [0.5] * 4 + [1.0] * 4)
    # composes with key_scale: each number times its dimension's weight and its age's factor
    scaled = NN2(REACHER, NNConfig().with_options(history=3, history_decay=0.5, key_scale="std"))
    ages = np.repeat([2, 1, 0], scaled.observation_size)
    np.testing.assert_allclose(
        scaled.key_multipliers(), np.tile(scaled.key_weights, 3) * np.sqrt(0.5) ** ages
    )


def test_history_decay_changes_which_history_is_nearest():
    # histories (oldest, current) in x: a's step 1 (0, 1.6) is nearest the query (0, 1) in
    # plain distance (0.36); b's step 0 (1, 1) misses only in the past (1), which decay 0.01
    # weighs 0.01
    chosen = []
    for decay in (1.0, 0.01):
        policy = NN2(POINT, NNConfig().with_options(history=2, history_decay=decay))
        hand_built(
            policy,
            [
                ([[0, 0, 0, 0], [1.6, 0, 0, 0]], [[0.1, 0], [0.2, 0]]),
                ([[1.0, 0, 0, 0], [1.0, 0, 0, 0]], [[0.3, 0], [0.4, 0]]),
            ],
        )
        query = np.array([[0.0, 0, 0, 0, 1.0, 0, 0, 0]])
        reference = BruteForceIndex(8)
        reference.add(policy.index_keys(0))
        chosen.append(int(reference.search(policy.weighted(query))[1][0]))
        assert int(policy.search(query)[1][0]) == chosen[-1]
    assert chosen == [1, 2]


def test_a_saved_decayed_policy_acts_as_the_live_one(tmp_path):
    config = NNConfig().with_options(history_decay=0.5, train_episodes=30, eval_episodes=0, seed=1)
    policy = NN2(POINT, config).learn(2)
    policy.save(tmp_path / "p")
    loaded = NNPolicy.load(tmp_path / "p")
    assert loaded.config.nn2 is not None and loaded.config.nn2.history_decay == 0.5
    assert loaded.evaluate(10) == policy.evaluate(10)


# ----- bad values and flags -------------------------------------------------------------------
@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"replan_drift": -1.0}, "replan_drift must be >= 0, got -1.0"),
        ({"replan_drift": float("inf")}, "replan_drift must be a finite number"),
        ({"neighbours": 0}, "neighbours must be >= 1, got 0"),
        ({"weighting": "gaussian"}, "weighting must be one of inverse-distance, uniform"),
        ({"history_decay": 0.0}, "history_decay must be > 0, got 0.0"),
        ({"history_decay": 1.5}, "history_decay must be <= 1, got 1.5"),
    ],
)
def test_bad_values_give_one_line_errors(values, message):
    with pytest.raises(NNPolicyError) as error:
        NNConfig().with_options(**values)
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("cls", "values", "message"),
    [
        (NN2, {"replan_drift": 0.1}, "replan_drift applies to NN-1 only"),
        (NN1, {"neighbours": 3}, "neighbours apply to NN-2 only"),
        (NN1, {"history_decay": 0.5, "neighbours": 2}, "neighbours, history_decay apply to NN-2"),
    ],
)
def test_options_of_the_other_policy_are_refused(cls, values, message):
    with pytest.raises(NNPolicyError) as error:
        cls(POINT, NNConfig().with_options(**values))
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_new_options_are_train_flags(capsys):
    from nnpolicy.cli import main

    assert main(["train", "--help"]) == 0
    out = "".join(capsys.readouterr().out.split())
    for flag in ("--replan-drift", "--neighbours", "--weighting", "--history-decay"):
        assert flag in out
    assert "{inverse-distance,uniform}" in out
