import numpy as np
import pytest

from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy
from nnpolicy.policies.key_scale import RESETS

REACHER = "nnpolicy/SparseReacher-v0"


def test_plain_distance_by_default():
    assert NN1(REACHER).key_weights is None


def test_nn1_weights_are_the_inverse_spread_of_initial_observations():
    policy = NN1(REACHER, NNConfig().with_options(key_scale="std", seed=3))
    env = policy.make_env()
    rng = np.random.default_rng([3, 4])
    firsts = np.array([env.reset(seed=int(rng.integers(2**31)))[0] for _ in range(RESETS)])
    np.testing.assert_allclose(policy.key_weights, 1.0 / firsts.std(axis=0))
    # the same seed measures the same weights; a velocity varies far less than an angle at reset
    again = NN1(REACHER, NNConfig().with_options(key_scale="std", seed=3)).key_weights
    np.testing.assert_array_equal(policy.key_weights, again)
    assert policy.key_weights[6] > 10 * policy.key_weights[2]


def test_weights_change_which_memory_is_nearest():
    first = np.array([[0.0, 0.0, 0.0, 0.0]])
    # far in dimension 0 but near in dimension 1, and the other way round
    keys = np.array([[0.5, 0.0, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0]])
    nearest = []
    for weights in (None, np.array([1.0, 100.0, 1.0, 1.0])):
        policy = NN1("nnpolicy/PointMass-v0", NNConfig(train_episodes=0))
        policy.key_weights = weights
        policy.index.add(policy.weighted(keys))
        nearest.append(policy.search(first)[1].tolist())
    assert nearest == [[1], [0]]


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_a_saved_scaled_policy_acts_as_the_live_one(cls, tmp_path):
    config = NNConfig().with_options(key_scale="std", train_episodes=30, eval_episodes=0, seed=1)
    policy = cls("nnpolicy/PointMass-v0", config).learn(2)
    policy.save(tmp_path / "p")
    loaded = NNPolicy.load(tmp_path / "p")
    np.testing.assert_array_equal(loaded.key_weights, policy.key_weights)
    assert loaded.evaluate(20) == policy.evaluate(20)
