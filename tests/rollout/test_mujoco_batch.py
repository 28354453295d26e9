import gymnasium as gym
import numpy as np
import pytest

from nnpolicy.envs import ActionRepeat
from nnpolicy.policies import NN1, NN2, NNConfig
from nnpolicy.rollout import mujoco_batch
from nnpolicy.rollout.episodes import TRAIN
from nnpolicy.rollout.make import make_simulator
from nnpolicy.rollout.simulators import GymnasiumBatch


def outcome(cls, env_id, simulator, **overrides):
    config = NNConfig().with_options(
        seed=3, train_episodes=20, eval_episodes=0, simulator=simulator, **overrides
    )
    policy = cls(env_id, config).learn(2)
    episodes = policy.run_episodes(12, TRAIN, 5, explore=True)
    return policy.buffer.state(), episodes


@pytest.mark.parametrize("cls", [NN1, NN2])
@pytest.mark.parametrize(
    ("env_id", "overrides"),
    [
        ("nnpolicy/SparseReacher-v0", {}),
        ("nnpolicy/DenseReacher-v0", {"threshold": -1e9}),
        ("nnpolicy/DenseHalfCheetah-v0", {"threshold": -1e9, "max_episode_steps": 60}),
    ],
)
def test_mujoco_batch_gives_the_gymnasium_episodes_bit_for_bit(cls, env_id, overrides):
    gym_buffer, gym_episodes = outcome(cls, env_id, "gymnasium", **overrides)
    fast_buffer, fast_episodes = outcome(cls, env_id, "auto", **overrides)
    assert gym_buffer["lengths"].sum() > 0
    for name in gym_buffer:
        assert np.array_equal(gym_buffer[name], fast_buffer[name]), name
    for slow, fast in zip(gym_episodes, fast_episodes, strict=True):
        assert np.array_equal(slow.observations, fast.observations)
        assert np.array_equal(slow.actions, fast.actions)
        assert np.array_equal(slow.rewards, fast.rewards)
        assert slow.reached_success == fast.reached_success


def test_the_fast_path_is_taken_only_where_it_is_exact():
    reacher = gym.make("nnpolicy/SparseReacher-v0")
    assert mujoco_batch.supports(reacher)
    assert isinstance(make_simulator([reacher]), mujoco_batch.MujocoBatch)
    assert not mujoco_batch.supports(ActionRepeat(gym.make("nnpolicy/SparseReacher-v0"), 2))
    assert not mujoco_batch.supports(gym.make("nnpolicy/SparseCartpoleSwingup-v0"))
    assert not mujoco_batch.supports(gym.make("Reacher-v5"))  # another reward: not ours
    sticky = gym.wrappers.StickyAction(gym.make("nnpolicy/SparseReacher-v0"), 0.25)
    assert isinstance(make_simulator([sticky]), GymnasiumBatch)
