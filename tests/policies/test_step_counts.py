"""env_steps counts training experience only; eval_env_steps the evaluation episodes."""

from nnpolicy.policies import METRIC_COLUMNS, NN1, NN2, NNConfig, NNPolicy

REACHER = "nnpolicy/SparseReacher-v0"  # never ends before its 50 steps


def test_env_steps_count_the_training_episodes_and_eval_env_steps_the_evaluations():
    rows = []
    config = NNConfig(train_episodes=3, eval_episodes=2, batch_episodes=2, seed=1)
    NN1(REACHER, config).learn(2, callback=rows.append)
    assert [(r["env_steps"], r["eval_env_steps"]) for r in rows] == [(150, 100), (300, 200)]
    assert all(set(r) == set(METRIC_COLUMNS) for r in rows)
    repeated = NN2(REACHER, NNConfig(train_episodes=2, eval_episodes=1, action_repeat=2))
    repeated.learn(1)
    assert (repeated.env_steps, repeated.eval_env_steps) == (100, 50)  # environment steps


def test_training_experience_does_not_depend_on_evaluating():
    def trained(eval_episodes):
        config = NNConfig(train_episodes=20, eval_episodes=eval_episodes, seed=4)
        return NN2("nnpolicy/PointMass-v0", config).learn(2)  # episodes may end early

    with_evaluations, without = trained(20), trained(0)
    assert with_evaluations.env_steps == without.env_steps
    assert without.eval_env_steps == 0 < with_evaluations.eval_env_steps


def test_evaluate_counts_nothing_and_both_counts_are_saved(tmp_path):
    policy = NN1(REACHER, NNConfig(train_episodes=2, eval_episodes=2)).learn(1)
    policy.evaluate(5)
    assert (policy.env_steps, policy.eval_env_steps) == (100, 100)
    policy.save(tmp_path / "p")
    loaded = NNPolicy.load(tmp_path / "p")
    assert (loaded.env_steps, loaded.eval_env_steps) == (100, 100)


def test_an_iteration_of_train_steps_explores_within_that_much_experience():
    from nnpolicy.rollout.episodes import TRAIN

    # random InvertedPendulum episodes fall over within a few dozen steps of their 1,000
    config = NNConfig().with_options(
        threshold=1e9, train_steps=2500, batch_episodes=5, eval_episodes=2, seed=2
    )
    rows = []
    policy = NN1("InvertedPendulum-v5", config).learn(2, callback=rows.append)
    random = NN1("InvertedPendulum-v5", config)
    for iteration, row in enumerate(rows):
        # nothing reaches the threshold: the exploring episodes are the empty buffer's random ones
        episodes = random.run_episodes(
            2500, TRAIN, iteration, explore=False, until_steps=2500, width=5
        )
        used = sum(len(e.actions) for e in episodes)
        assert 2500 - 1000 < used <= 2500 and len(episodes) > 30
        before = rows[iteration - 1]["env_steps"] if iteration else 0
        assert row["env_steps"] - before == used
    assert policy.env_steps == rows[-1]["env_steps"]
    # 50-step episodes, at most two a batch: 120 steps hold two of them
    with_steps = NN1(
        REACHER, NNConfig().with_options(train_steps=120, batch_episodes=2, eval_episodes=1)
    )
    assert with_steps.learn(1).env_steps == 100
    repeated = NN1(
        REACHER, NNConfig().with_options(train_steps=200, action_repeat=4, eval_episodes=1)
    )
    assert repeated.learn(1).env_steps == 156  # 13 decisions of 4 steps an episode: 3 fit


def test_train_steps_below_one_episode_are_refused():
    import pytest

    from nnpolicy.errors import NNPolicyError

    with pytest.raises(NNPolicyError, match="train_steps 40 is less than one episode"):
        NN1(REACHER, NNConfig().with_options(train_steps=40)).learn(1)
