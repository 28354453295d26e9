"""A policy given an environment instance runs copies that behave as the instance does."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import StickyAction, TimeLimit, TransformReward

from nnpolicy import ActionRepeat
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy

POINT = "nnpolicy/PointMass-v0"  # 30 steps by registration


def rollout(env, seed=3, steps=100):
    """Rewards and truncation of an episode under a fixed action sequence."""
    env.reset(seed=seed)
    rewards = []
    for step in range(steps):
        action = np.array([np.sin(step), np.cos(step)]) * 0.1  # never reaches the goal
        _, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            return rewards, terminated, truncated
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize(
    ("make", "repeat", "limit"),
    [
        (lambda: gym.make(POINT, max_episode_steps=10), 1, 10),
        (lambda: ActionRepeat(gym.make(POINT), 3), 3, None),
        (lambda: ActionRepeat(gym.make(POINT, max_episode_steps=7), 2), 2, 7),
        (lambda: TimeLimit(ActionRepeat(gym.make(POINT), 2), 4), 2, 8),  # 4 decisions
        (lambda: TimeLimit(gym.make(POINT), 50), 1, None),  # the inner 30 still ends it
        (lambda: ActionRepeat(ActionRepeat(gym.make(POINT), 2), 2), 4, None),
    ],
)
def test_the_time_limit_and_action_repeat_of_an_instance_are_kept(make, repeat, limit):
    instance = make()
    policy = NN1(instance, NNConfig(train_episodes=3, eval_episodes=2, batch_episodes=2))
    assert policy.config.action_repeat == repeat
    assert policy.config.max_episode_steps == limit
    copy = policy.make_env()
    assert rollout(copy) == rollout(instance)
    assert policy.horizon == len(rollout(instance)[0])
    policy.learn(1)
    assert policy.env_steps == 3 * policy.horizon * repeat


def test_a_ten_step_instance_runs_ten_step_episodes(tmp_path):
    policy = NN2(gym.make(POINT, max_episode_steps=10), NNConfig(train_episodes=4, eval_episodes=0))
    episodes = policy.run_episodes(4, 0, 0, explore=True)
    assert max(len(e.actions) for e in episodes) == 10
    policy.save(tmp_path / "p")
    assert NNPolicy.load(tmp_path / "p").horizon == 10  # the saved config holds it


def test_a_config_may_set_what_the_instance_leaves_at_its_default():
    policy = NN1(gym.make(POINT), NNConfig(max_episode_steps=12, action_repeat=2))
    assert (policy.config.max_episode_steps, policy.config.action_repeat) == (12, 2)
    agreeing = NN1(ActionRepeat(gym.make(POINT), 2), NNConfig(action_repeat=2))
    assert agreeing.config.action_repeat == 2


def test_an_instance_and_a_config_that_disagree_are_refused():
    with pytest.raises(NNPolicyError, match="repeats each action 2 times"):
        NN1(ActionRepeat(gym.make(POINT), 2), NNConfig(action_repeat=3))
    with pytest.raises(NNPolicyError, match="time limit is 10 steps"):
        NN1(gym.make(POINT, max_episode_steps=10), NNConfig(max_episode_steps=20))


def test_a_wrapper_the_copies_cannot_carry_is_refused_not_dropped():
    with pytest.raises(NNPolicyError, match=r"StickyAction.*evaluate\(sticky=p\)"):
        NN1(StickyAction(gym.make(POINT), repeat_action_probability=0.25))
    with pytest.raises(NNPolicyError, match="TransformReward"):
        NN2(TransformReward(gym.make(POINT), lambda r: 2 * r))
    with pytest.raises(NNPolicyError, match="no registered spec"):
        NN1(gym.make(POINT).unwrapped.__class__())


def test_the_instance_arguments_and_rendering_wrappers():
    policy = NN1(gym.make("nnpolicy/SparseReacher-v0", sparse=False, render_mode="rgb_array_list"))
    assert policy.env_kwargs == {"sparse": False}  # render_mode is left out of the copies
    assert policy.make_env().unwrapped.sparse is False
