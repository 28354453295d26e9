"""``predict`` as Stable-Baselines3 calls it: batches, per-row episode starts, new state."""

import copy

import gymnasium as gym
import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy
from nnpolicy.policies.noise import episode_noise
from nnpolicy.rollout.episodes import EVALUATE_SAVED, reset_seed

POINT = "nnpolicy/PointMass-v0"


@pytest.fixture(scope="module", params=[NN1, NN2], ids=["nn1", "nn2"])
def trained(request):
    return request.param(POINT, NNConfig(train_episodes=50, eval_episodes=0, seed=0)).learn(2)


def drive(policy, rows, steps, seeds):
    """Run a Gymnasium vector env of ``rows`` PointMasses on predict; every call's inputs."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make(POINT)] * rows, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )
    observations, _ = envs.reset(seed=seeds)
    starts = np.ones(rows, dtype=bool)
    state, calls = None, []
    for _ in range(steps):
        actions, state = policy.predict(observations, state, episode_start=starts)
        calls.append((observations, starts.copy(), actions))
        observations, _, terminated, truncated, _ = envs.step(actions)
        starts = terminated | truncated
    return calls


def test_a_batch_plays_the_evaluation_episodes_row_by_row(trained):
    count = 6
    seeds = [reset_seed(trained.config.seed, EVALUATE_SAVED, 0, n) for n in range(count)]
    episodes = trained.run_episodes(count, EVALUATE_SAVED, 0, explore=False)
    assert len({len(e.actions) for e in episodes}) > 1  # rows end at different steps
    calls = drive(trained, count, 45, seeds)  # past the first episodes' ends (30 steps at most)
    for row, episode in enumerate(episodes):
        played = np.array([actions[row] for _, _, actions in calls[: len(episode.actions)]])
        assert np.array_equal(played, episode.actions)
    # every row is an episode of its own: the batch equals each row on its own
    for row in range(count):
        state = None
        for observations, starts, actions in calls:
            action, state = trained.predict(observations[row], state, episode_start=starts[row])
            assert np.array_equal(action, actions[row])


def test_the_state_passed_in_is_never_changed(trained):
    observations = np.zeros((3, 4)) + np.array([[0.01], [0.0], [-0.01]])
    _, state = trained.predict(observations)
    kept = copy.deepcopy(state)
    first, after = trained.predict(observations + 0.1, state)
    again, _ = trained.predict(observations + 0.1, state)
    assert np.array_equal(first, again)
    for name in ("retrieval", "steps", "noise"):
        assert np.array_equal(getattr(state, name), getattr(kept, name))
    assert after is not state and after.steps.tolist() == [2, 2, 2]
    with pytest.raises(ValueError):
        state.steps[0] = 7  # read-only
    with pytest.raises(NNPolicyError, match="state must be what predict returned"):
        trained.predict(observations[:2], state)
    with pytest.raises(NNPolicyError, match="episode_start has 2 values"):
        trained.predict(observations, state, episode_start=[True, False])


def test_nn1_past_the_horizon_issues_the_centre_action():
    policy = NN1(POINT, NNConfig(train_episodes=50, eval_episodes=0, seed=0)).learn(2)
    observation, state = np.zeros(4), None
    for _ in range(policy.horizon + 5):
        action, state = policy.predict(observation, state)
    assert np.array_equal(action, np.zeros(2))


def test_stochastic_actions_add_the_configured_noise(trained):
    observation = np.array([0.01, -0.01, 0.0, 0.0])
    c = trained.config
    rng = copy.deepcopy(trained._predict_rng)
    state, expected, noise = None, [], None
    for _ in range(5):
        noise = episode_noise(
            c.exploring.noise, rng, 1, 2, c.noise_sigma, c.ou_theta, c.ou_dt, noise
        )[0]
        plain, _ = trained.predict(observation, state)
        expected.append(np.clip(plain + noise, -1, 1))
        action, state = trained.predict(observation, state, deterministic=False)
        assert np.array_equal(action, expected[-1])
    # a row's process restarts at zero with its episode
    rng_before = copy.deepcopy(trained._predict_rng)
    restart, _ = trained.predict(observation, state, episode_start=True, deterministic=False)
    first = episode_noise(c.exploring.noise, rng_before, 1, 2, c.noise_sigma, c.ou_theta, c.ou_dt)[
        0
    ]
    plain, _ = trained.predict(observation)
    assert np.array_equal(restart, np.clip(plain + first, -1, 1))


def test_noise_drawn_step_by_step_equals_an_episode_drawn_at_once():
    for kind in ("ou", "gaussian", "none"):
        whole = episode_noise(kind, np.random.default_rng(5), 40, 3, 0.3)
        rng, last, parts = np.random.default_rng(5), None, []
        for _ in range(40):
            last = episode_noise(kind, rng, 1, 3, 0.3, start=last)[0]
            parts.append(last)
        assert np.array_equal(np.array(parts), whole)


def test_stable_baselines3_evaluate_policy_runs_a_saved_policy(trained, tmp_path):
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    env_util = pytest.importorskip("stable_baselines3.common.env_util")
    trained.save(tmp_path / "policy")
    policy = NNPolicy.load(tmp_path / "policy")
    vector = env_util.make_vec_env(POINT, n_envs=3, seed=10)
    rewards, lengths = evaluation.evaluate_policy(
        policy, vector, n_eval_episodes=6, return_episode_rewards=True
    )
    expected = []  # the same episodes, one environment and one observation at a time
    for row in range(3):
        env = gym.make(POINT)
        observation, _ = env.reset(seed=10 + row)
        for _ in range(2):
            state, total, length, done = None, 0.0, 0, False
            while not done:
                action, state = policy.predict(observation, state)
                observation, reward, terminated, truncated, _ = env.step(action)
                total, length, done = total + reward, length + 1, terminated or truncated
            expected.append((length, total))
            observation, _ = env.reset()
    assert sorted(zip(lengths, rewards, strict=True)) == sorted(expected)
    assert np.mean(rewards) > 0.5
