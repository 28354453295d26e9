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
