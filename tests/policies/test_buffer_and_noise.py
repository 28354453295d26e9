import numpy as np

from nnpolicy.policies import Buffer, state_histories
from nnpolicy.policies.noise import episode_noise


def test_returns_to_go_sum_the_rest_of_each_episode():
    buffer = Buffer(1, 1)
    buffer.add(np.zeros((3, 1)), np.zeros((3, 1)), np.array([0.0, 1.0, 1.0]))
    buffer.add(np.zeros((2, 1)), np.zeros((2, 1)), np.array([1.0, 0.0]))
    assert buffer.returns_to_go().tolist() == [2.0, 2.0, 1.0, 1.0, 0.0]
    assert buffer.starts.tolist() == [0, 3]


def test_buffer_grows_past_its_first_capacity_and_drops_oldest_episodes():
    buffer = Buffer(2, 1)
    for episode in range(300):
        length = 5 + episode % 3
        buffer.add(np.full((length, 2), episode), np.full((length, 1), episode), np.ones(length))
    assert buffer.episodes == 300 and buffer.steps == sum(5 + e % 3 for e in range(300))
    buffer.drop_oldest(100)
    assert buffer.episodes == 200
    assert buffer.observations[0, 0] == 100 and buffer.actions[-1, 0] == 299
    rebuilt = Buffer.from_state(buffer.state())
    assert np.array_equal(rebuilt.observations, buffer.observations)


def test_state_histories_pad_with_the_first_observation():
    observations = np.arange(5.0)[:, None] * np.array([[1.0, 10.0]])
    histories = state_histories(observations, 3)
    assert histories.shape == (5, 6)
    assert histories[0].tolist() == [0, 0, 0, 0, 0, 0]
    assert histories[1].tolist() == [0, 0, 0, 0, 1, 10]
    assert histories[4].tolist() == [2, 20, 3, 30, 4, 40]


def test_ou_noise_is_the_ddpg_recursion():
    sigma, theta, dt = 0.2, 0.15, 0.01
    noise = episode_noise("ou", np.random.default_rng(1), 200, 3, sigma, theta, dt)
    shocks = np.random.default_rng(1).standard_normal((200, 3))
    expected = np.zeros((200, 3))
    previous = np.zeros(3)
    for t in range(200):
        previous = previous + theta * (0 - previous) * dt + sigma * np.sqrt(dt) * shocks[t]
        expected[t] = previous
    assert np.allclose(noise, expected)


def test_gaussian_and_no_noise():
    gaussian = episode_noise("gaussian", np.random.default_rng(0), 20000, 1, 0.2)
    assert abs(gaussian.std() - 0.2) < 0.01
    assert not episode_noise("none", np.random.default_rng(0), 10, 2, 0.2).any()
