"""NN-1's memory of its replays: counting them, choosing the reliable or least-effort episode,
pruning the episodes that keep failing, keeping the counts through saving, and replacing a
stored episode by a nearby success that took less effort."""

import json
import zipfile

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, Buffer, NNConfig, NNPolicy
from nnpolicy.policies.neighbours import chosen_candidates
from nnpolicy.policies.options import PRUNE_AFTER_REPLAYS

POINT = "nnpolicy/PointMass-v0"


def hand_built(policy, episodes):
    """Episodes given as (first observation x, action value, length), one reward of 1 each."""
    for x, action, length in episodes:
        observations = np.zeros((length, 4))
        observations[:, 0] = x
        policy.buffer.add(observations, np.full((length, 2), action), np.ones(length))
    policy.rebuild_index()
    return policy


def test_the_choice_among_candidates_takes_the_best_merit_and_the_nearer_of_equals():
    nearest = np.array([[2, 0, 1], [1, 2, 0]])
    assert chosen_candidates(nearest, np.array([0.5, 0.9, 0.5])).tolist() == [1, 1]
    assert chosen_candidates(nearest, np.array([1.0, 1.0, 1.0])).tolist() == [2, 1]


def test_the_buffer_counts_replays_and_keeps_the_counts_with_their_episodes():
    buffer = Buffer(1, 1)
    for length in (1, 2, 3, 4):
        buffer.add(np.zeros((length, 1)), np.zeros((length, 1)), np.ones(length))
    buffer.record_replays(np.array([0, 2, 2, 3]), np.array([True, True, False, False]))
    assert buffer.replays.tolist() == [1, 0, 2, 1]
    assert buffer.replay_successes.tolist() == [1, 0, 1, 0]
    buffer.keep_episodes(np.array([True, False, True, True]))
    buffer.drop_oldest(1)
    assert buffer.lengths.tolist() == [3, 4]
    assert (buffer.replays.tolist(), buffer.replay_successes.tolist()) == ([2, 1], [1, 0])
    rebuilt = Buffer.from_state(buffer.state())
    assert rebuilt.replays.tolist() == [2, 1]
    old = {k: v for k, v in buffer.state().items() if not k.startswith("replay")}
    assert Buffer.from_state(old).replays.tolist() == [0, 0]


def test_every_exploring_replay_is_counted_with_its_outcome():
    policy = NN1(POINT, NNConfig(train_episodes=30, eval_episodes=20, seed=1))
    rows = []
    policy.learn(3, callback=rows.append)
    b = policy.buffer
    assert b.episodes > 0 and b.replays.sum() > 0
    # the batches that found the buffer empty retrieve nothing; all the others are counted
    assert b.replays.sum() <= 3 * 30 and b.replays.sum() % 10 == 0
    assert np.all(b.replay_successes <= b.replays)
    # evaluation, and predict, leave the counts alone
    before = b.replays.copy()
    policy.evaluate(20)
    policy.predict(np.zeros(4), episode_start=True)
    policy.evaluate(20)
    np.testing.assert_array_equal(b.replays, before)


def test_one_candidate_is_the_papers_nearest_episode_whatever_the_rule():
    config = NNConfig(train_episodes=30, eval_episodes=20, seed=4)
    paper = NN1(POINT, config)
    paper_rows = []
    paper.learn(3, callback=paper_rows.append)
    for rule in ("reliable", "least-effort"):
        single = NN1(POINT, config.with_options(**{"choose": rule, "candidates": 1}))
        rows = []
        single.learn(3, callback=rows.append)
        assert [r["eval_success_rate"] for r in rows] == [
            r["eval_success_rate"] for r in paper_rows
        ]
        for name, array in paper.buffer.state().items():
            np.testing.assert_array_equal(single.buffer.state()[name], array)


def test_reliable_prefers_the_episode_whose_replays_succeeded():
    policy = hand_built(
        NN1(POINT, NNConfig().with_options(choose="reliable", candidates=3)),
        [(0.0, 0.1, 3), (0.1, 0.2, 3), (0.2, 0.3, 3), (5.0, 0.4, 3)],
    )
    start = np.zeros((1, 4))
    assert policy.retrieve(start).tolist() == [0]  # untried: all score 1, the nearest wins
    policy.buffer.record_replays(np.array([0, 0, 1]), np.array([False, True, True]))
    # scores (1 + 1) / (2 + 1), (1 + 1) / (1 + 1), 1: episode 1 ties untried 2 and is nearer
    assert policy.retrieve(start).tolist() == [1]
    policy.buffer.record_replays(np.array([1, 1]), np.array([False, False]))
    assert policy.retrieve(start).tolist() == [2]
    # the fourth episode is never a candidate: it is not among the 3 nearest
    policy.buffer.record_replays(np.array([2, 2]), np.array([False, False]))
    assert policy.retrieve(start).tolist() == [0]


def test_least_effort_prefers_the_smallest_mean_action_norm_among_the_candidates():
    policy = hand_built(
        NN1(POINT, NNConfig().with_options(choose="least-effort", candidates=2)),
        [(0.0, 0.9, 3), (0.1, 0.2, 4), (0.2, 0.0, 3)],
    )
    assert policy.retrieve(np.zeros((2, 4))).tolist() == [1, 1]
    plans = policy.begin(np.zeros((1, 4)))
    assert np.allclose(plans[0, :4], 0.2) and np.allclose(plans[0, 4:], 0.0)
    wider = NN1(POINT, NNConfig().with_options(choose="least-effort", candidates=10))
    hand_built(wider, [(0.0, 0.9, 3), (0.1, 0.2, 4), (0.2, 0.0, 3)])
    assert wider.retrieve(np.zeros((1, 4))).tolist() == [2]


def test_prune_unreliable_drops_the_episodes_that_keep_failing_once_judged():
    policy = hand_built(
        NN1(POINT, NNConfig().with_options(prune_unreliable=0.5)),
        [(0.0, 0.1, 3), (1.0, 0.2, 3), (2.0, 0.3, 3)],
    )
    judged = PRUNE_AFTER_REPLAYS
    # episode 0 fails often but is not yet judged; episode 1 fails at the bar; 2 succeeds
    policy.buffer.record_replays(np.array([0] * (judged - 1)), np.zeros(judged - 1, dtype=bool))
    policy._replayed = np.array([1] * judged + [2] * judged)
    outcomes = np.array([True] * (judged // 2 - 1) + [False] * (judged // 2 + 1) + [True] * judged)
    policy.record_replays(outcomes)
    assert policy.buffer.episodes == 2
    assert policy.buffer.observations[:, 0].tolist() == [0.0] * 3 + [2.0] * 3
    assert len(policy.index) == 2 and policy.retrieve(np.full((1, 4), 0.9)).tolist() == [0]


def test_pruning_in_training_leaves_no_judged_episode_below_the_bar():
    config = NNConfig().with_options(
        train_episodes=40, eval_episodes=10, seed=3, prune_unreliable=0.9
    )
    policy = NN1(POINT, config)
    policy.learn(4)
    b = policy.buffer
    judged = b.replays >= PRUNE_AFTER_REPLAYS
    assert np.all(b.replay_successes[judged] >= 0.9 * b.replays[judged])
    assert len(policy.index) == b.episodes


def test_the_counts_are_saved_and_a_loaded_policy_goes_on_as_the_live_one(tmp_path):
    config = NNConfig().with_options(train_episodes=20, eval_episodes=10, seed=5, choose="reliable")
    whole = NN1(POINT, config)
    whole.learn(4)
    half = NN1(POINT, config)
    half.learn(2)
    half.save(tmp_path / "p")
    resumed = NNPolicy.load(tmp_path / "p")
    np.testing.assert_array_equal(resumed.buffer.replays, half.buffer.replays)
    resumed.learn(2)
    for name, array in whole.buffer.state().items():
        np.testing.assert_array_equal(resumed.buffer.state()[name], array)


def rewrite_arrays(folder, change):
    """Replace the saved arrays with ``change(arrays)`` and fix the checksum, as a forger would."""
    from nnpolicy.policies.storage import sha256

    meta = json.loads((folder / "policy.json").read_text())
    path = folder / meta["buffer_file"]
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    change(arrays)
    np.savez(path, **arrays)
    meta["buffer_sha256"] = sha256(path)
    (folder / "policy.json").write_text(json.dumps(meta))
    return meta


def test_damaged_counts_are_refused_and_older_files_load_untried(tmp_path):
    policy = NN1(POINT, NNConfig(train_episodes=20, eval_episodes=0, seed=1))
    policy.learn(2)
    policy.save(tmp_path / "p")

    def more_wins_than_replays(arrays):
        arrays["replay_successes"] = arrays["replays"] + 1

    rewrite_arrays(tmp_path / "p", more_wins_than_replays)
    with pytest.raises(NNPolicyError, match="replay_successes must lie between 0 and replays"):
        NNPolicy.load(tmp_path / "p")

    policy.save(tmp_path / "old")

    def without_counts(arrays):
        del arrays["replays"], arrays["replay_successes"]

    meta = rewrite_arrays(tmp_path / "old", without_counts)
    with pytest.raises(NNPolicyError, match="expected"):
        NNPolicy.load(tmp_path / "old")
    meta["format_version"] = 2
    (tmp_path / "old" / "policy.json").write_text(json.dumps(meta))
    loaded = NNPolicy.load(tmp_path / "old")
    assert loaded.buffer.replays.tolist() == [0] * policy.buffer.episodes
    assert zipfile.is_zipfile(tmp_path / "old" / meta["buffer_file"])


@pytest.mark.parametrize(
    ("policy", "settings", "message"),
    [
        (NN2, {"choose": "reliable"}, "choose apply to NN-1 only"),
        (NN2, {"prune_unreliable": 0.5}, "prune_unreliable apply to NN-1 only"),
        (NN1, {"choose": "least-effort", "replan_drift": 1.0}, "use one or the other"),
        (NN1, {"prune_unreliable": 0.5, "replan_drift": 1.0}, "use one or the other"),
        (NN2, {"replace_within": 0.1}, "replace_within apply to NN-1 only"),
    ],
)
def test_options_of_the_other_variant_are_refused(policy, settings, message):
    with pytest.raises(NNPolicyError, match=message):
        policy(POINT, NNConfig().with_options(**settings))


def test_bad_values_are_refused_by_the_config():
    with pytest.raises(NNPolicyError, match="choose"):
        NNConfig().with_options(choose="best")
    with pytest.raises(NNPolicyError, match="prune_unreliable"):
        NNConfig().with_options(prune_unreliable=1.5)
    with pytest.raises(NNPolicyError, match="candidates"):
        NNConfig().with_options(candidates=0)


def episode(x, action, length=3):
    from nnpolicy.rollout.episodes import Episode

    observations = np.zeros((length, 4))
    observations[:, 0] = x
    return Episode(observations, np.full((length, 2), action), np.ones(length), True)


def test_a_nearby_success_with_less_effort_replaces_the_stored_one():
    policy = hand_built(
        NN1(POINT, NNConfig().with_options(replace_within=0.5)), [(0.0, 0.8, 3), (2.0, 0.1, 3)]
    )
    # near episode 0 and lighter: replaces it; near episode 1 but heavier: both stay
    policy.store([episode(0.3, 0.4), episode(2.2, 0.9)])
    assert policy.buffer.observations[::3, 0].tolist() == [2.0, 0.3, 2.2]
    assert policy.buffer.actions[::3, 0].tolist() == [0.1, 0.4, 0.9]
    assert len(policy.index) == 3 and policy.retrieve(np.zeros((1, 4))).tolist() == [1]
    # too far from any stored start to replace one
    policy.store([episode(1.0, 0.0)])
    assert policy.buffer.episodes == 4


def test_the_paper_keeps_every_success():
    policy = hand_built(NN1(POINT, NNConfig()), [(0.0, 0.8, 3)])
    policy.store([episode(0.0, 0.1)])
    assert policy.buffer.episodes == 2
