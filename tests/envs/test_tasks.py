import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from nnpolicy.envs import TASKS, ActionRepeat
from nnpolicy.envs.mujoco_tasks import (
    HALF_CHEETAH_SUCCESS_X,
    REACHER_SUCCESS_DISTANCE,
    SparseHalfCheetahEnv,
    SparseReacherEnv,
)
from nnpolicy.envs.point_mass import GOAL, GOAL_RADIUS, PointMassEnv
from nnpolicy.errors import NNPolicyError

TASK_IDS = [task.env_id for task in TASKS]
INFINITE_BOUND = "observation space m"  # Gymnasium's warning about an unbounded Box


def rollout(env, seed, steps, action_seed=0):
    rng = np.random.default_rng(action_seed)
    observation, _ = env.reset(seed=seed)
    observations, rewards = [observation], []
    for _ in range(steps):
        action = rng.uniform(-1, 1, size=env.action_space.shape)
        observation, reward, terminated, truncated, _ = env.step(action)
        observations.append(observation)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_check_env_passes_with_only_the_unbounded_observation_warning(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    unexpected = [str(w.message) for w in caught if INFINITE_BOUND not in str(w.message)]
    assert unexpected == []


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_same_seed_same_trajectory_bit_for_bit(env_id):
    first = rollout(gym.make(env_id), seed=3, steps=60)
    env = gym.make(env_id)
    rollout(env, seed=99, steps=20)  # what ran before must not matter
    second = rollout(env, seed=3, steps=60)
    assert np.array_equal(first[0], second[0])
    assert np.array_equal(first[1], second[1])


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_different_seeds_give_different_initial_states(env_id):
    env = gym.make(env_id)
    starts = {tuple(env.reset(seed=seed)[0]) for seed in range(5)}
    assert len(starts) == 5


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_action_checks(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    size = env.action_space.shape[0]
    with pytest.raises(NNPolicyError, match="shape"):
        env.step(np.zeros(size + 1))
    with pytest.raises(NNPolicyError, match="NaN"):
        env.step(np.full(size, np.nan))
    clipped = gym.make(env_id)
    clipped.reset(seed=1)
    at_limit = gym.make(env_id)
    at_limit.reset(seed=1)
    assert np.array_equal(clipped.step(np.full(size, 7.0))[0], at_limit.step(np.ones(size))[0])


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_renders_rgb_frames(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something was drawn


def test_info_reports_success_on_every_step():
    for env_id in TASK_IDS:
        env = gym.make(env_id)
        env.reset(seed=0)
        for _ in range(5):
            info = env.step(env.action_space.sample())[4]
            assert isinstance(info["is_success"], bool)


def start_success(task):
    """The success condition of the task's current state, read from its simulator."""
    if isinstance(task, SparseReacherEnv):
        return task.fingertip_distance() <= REACHER_SUCCESS_DISTANCE
    if isinstance(task, SparseHalfCheetahEnv):
        return bool(task.data.qpos[0] >= HALF_CHEETAH_SUCCESS_X)
    if isinstance(task, PointMassEnv):
        return bool(np.linalg.norm(task._state[:2] - GOAL) < GOAL_RADIUS)
    return task._is_success()  # the Box2D tasks


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_reset_info_reports_the_start_states_success(env_id):
    env = gym.make(env_id)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert isinstance(info["is_success"], bool)
        assert info["is_success"] == start_success(env.unwrapped)


def test_sparse_reacher_reset_success_is_the_start_distance_within_four_centimetres():
    env = gym.make("nnpolicy/SparseReacher-v0")
    seen = set()
    for seed in range(100):  # seed 18 starts within 0.04 of the target
        observation, info = env.reset(seed=seed)
        distance = np.linalg.norm(observation[-2:])  # fingertip minus target
        assert info["distance"] == env.unwrapped.fingertip_distance()
        assert info["is_success"] == bool(distance <= 0.04)
        seen.add(info["is_success"])
    assert seen == {False, True}


def test_sparse_reacher_reward_is_one_exactly_within_four_centimetres():
    env = gym.make("nnpolicy/SparseReacher-v0")
    seen = set()
    for seed in range(30):
        observations, rewards = rollout(env, seed=seed, steps=50, action_seed=seed)
        distance = np.linalg.norm(observations[1:, -2:], axis=1)  # fingertip minus target
        assert np.array_equal(rewards, (distance <= 0.04).astype(float))
        seen.update(rewards.tolist())
    assert seen == {0.0, 1.0}


def test_dense_variants_give_gymnasiums_reward():
    for ours, theirs in [
        ("nnpolicy/DenseReacher-v0", "Reacher-v5"),
        ("nnpolicy/DenseHalfCheetah-v0", "HalfCheetah-v5"),
    ]:
        assert np.array_equal(
            rollout(gym.make(ours), 4, 30)[1], rollout(gym.make(theirs), 4, 30)[1]
        )


BOX2D_PAIRS = [
    ("nnpolicy/SparseCartpoleSwingup-v0", "nnpolicy/DenseCartpoleSwingup-v0"),
    ("nnpolicy/SparseDoublePendulum-v0", "nnpolicy/DenseDoublePendulum-v0"),
    ("nnpolicy/SparseMountainCar-v0", "nnpolicy/DenseMountainCar-v0"),
]


def transitions(env, seed, steps, action_seed=0):
    """Each step's (observation, reward, terminated, info) of a random episode."""
    rng = np.random.default_rng(action_seed)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        observation, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, size=env.action_space.shape)
        )
        out.append((observation, reward, terminated, info))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize(("sparse_id", "dense_id"), BOX2D_PAIRS)
def test_box2d_dense_variant_changes_only_the_reward(sparse_id, dense_id):
    for seed in range(3):
        sparse = transitions(gym.make(sparse_id), seed, 200, action_seed=seed)
        dense = transitions(gym.make(dense_id), seed, 200, action_seed=seed)
        assert len(sparse) == len(dense)
        for (o1, r1, t1, i1), (o2, r2, t2, i2) in zip(sparse, dense, strict=True):
            assert np.array_equal(o1, o2) and t1 == t2 and i1 == i2
            assert r1 == float(i1["is_success"])  # the sparse reward is the success
            assert isinstance(r2, float)
        assert any(r != float(i["is_success"]) for _, r, _, i in dense)


def test_dense_cartpole_reward_is_the_cosine_of_the_pole_angle():
    env = gym.make("nnpolicy/DenseCartpoleSwingup-v0")
    for seed in range(5):
        steps = transitions(env, seed, 500, action_seed=seed)
        for observation, reward, terminated, _ in steps:
            assert reward == (-100.0 if terminated else math.cos(observation[2]))


def test_dense_cartpole_leaving_the_track_costs_one_hundred():
    env = gym.make("nnpolicy/DenseCartpoleSwingup-v0")
    env.reset(seed=0)
    for _ in range(500):
        observation, reward, terminated, truncated, info = env.step(np.ones(1))
        if terminated or truncated:
            break
    assert terminated and observation[0] > 3.0
    assert reward == -100.0 and info["is_success"] is False


def test_dense_double_pendulum_reward_is_minus_the_tip_distance():
    env = gym.make("nnpolicy/DenseDoublePendulum-v0")
    base = env.unwrapped
    for seed in range(3):
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        rewards, distances = [], []
        for _ in range(500):
            observation, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, size=1))
            tip = base.link2.GetWorldPoint((0.0, -1.0))
            assert reward == -math.hypot(tip[0], tip[1] - 2.0)
            s1, c1, _, s2, c2, _ = observation
            rewards.append(reward)
            distances.append(math.hypot(s1 + s2, -c1 - c2 - 2.0))  # links 1 long, 0 hanging down
            if terminated or truncated:
                break
        # the same from the observed angles, up to the joints' softness (a few millimetres)
        assert np.allclose(rewards, -np.array(distances), atol=1e-2)
        assert min(rewards) < -3.0 and max(rewards) > -1.0  # hanging down, then near the target


def test_dense_mountain_car_reward_is_minus_one_plus_the_height():
    env = gym.make("nnpolicy/DenseMountainCar-v0")
    base = env.unwrapped
    for seed in range(5):
        rng = np.random.default_rng(seed)
        observation, _ = env.reset(seed=seed)
        while True:
            push = rng.uniform(-1, 1) if seed % 2 else math.copysign(1.0, observation[1])
            observation, reward, terminated, truncated, _ = env.step(np.array([push]))
            height = base.cart.position[1]
            assert reward == -1.0 + height
            floor = 1.0 + math.sin((observation[0] / 2 - 0.5) * math.pi)  # the valley under x
            assert 0.1 < height - floor < 0.25  # the cart's origin rides just above it
            if terminated or truncated:
                break


def test_half_cheetah_rewards_the_torso_past_five():
    env = gym.make("nnpolicy/SparseHalfCheetah-v0")
    env.reset(seed=0)
    base = env.unwrapped
    qpos, qvel = base.data.qpos.copy(), base.data.qvel.copy()
    qpos[0] = 5.2
    base.set_state(qpos, qvel)
    assert env.step(np.zeros(6))[1] == 1.0
    qpos[0] = 4.5
    base.set_state(qpos, qvel)
    assert env.step(np.zeros(6))[1] == 0.0


def episode(env_id, controller, seed):
    env = gym.make(env_id)
    observation, _ = env.reset(seed=seed)
    trace, total = [observation], 0.0
    while True:
        observation, reward, terminated, truncated, _ = env.step(controller(observation))
        trace.append(observation)
        total += reward
        if terminated or truncated:
            return np.array(trace), total


def test_cartpole_without_force_never_swings_up():
    for seed in range(10):
        trace, total = episode("nnpolicy/SparseCartpoleSwingup-v0", lambda o: np.zeros(1), seed)
        assert total == 0.0
        assert np.all(np.cos(trace[:, 2]) < 0.8)


def energy_pump(observation):
    x, x_velocity, angle, angular_velocity = observation
    if math.cos(angle) > 0.7:  # near the top: a PD balance keeps it there
        push = 10 * math.sin(angle) + 2 * angular_velocity + 0.5 * x + x_velocity
    else:
        push = math.copysign(1.0, angular_velocity * math.cos(angle)) - 0.3 * x - 0.2 * x_velocity
    return np.array([np.clip(push, -1, 1)])


def test_cartpole_energy_pumping_swings_the_pole_up():
    for seed in range(10):
        _, total = episode("nnpolicy/SparseCartpoleSwingup-v0", energy_pump, seed)
        assert total >= 1.0


def test_cartpole_reward_matches_its_condition():
    env = gym.make("nnpolicy/SparseCartpoleSwingup-v0")
    for seed in range(10):
        observations, rewards = rollout(env, seed, 500, action_seed=seed)
        x, angle = observations[1:, 0], observations[1:, 2]
        assert np.array_equal(rewards, ((np.cos(angle) > 0.8) & (np.abs(x) <= 3)).astype(float))


def test_mountain_car_needs_momentum():
    for seed in range(10):
        trace, total = episode("nnpolicy/SparseMountainCar-v0", lambda o: np.zeros(1), seed)
        assert total == 0.0 and trace[:, 0].max() < 0.6
        trace, total = episode(
            "nnpolicy/SparseMountainCar-v0", lambda o: np.array([1.0 if o[1] >= 0 else -1.0]), seed
        )
        assert total == 1.0 and trace[-1, 0] >= 0.6  # terminated on reaching the goal


def test_double_pendulum_hanging_still_stays_down_and_random_torque_swings_up():
    for seed in range(5):
        trace, total = episode("nnpolicy/SparseDoublePendulum-v0", lambda o: np.zeros(1), seed)
        assert total == 0.0
        assert np.all(trace[:, 1] > 0.9) and np.all(trace[:, 4] > 0.9)  # cos of both angles
    env = gym.make("nnpolicy/SparseDoublePendulum-v0")
    successes = sum(rollout(env, seed, 500, action_seed=seed)[1].sum() >= 1 for seed in range(10))
    assert successes >= 7


def test_double_pendulum_reward_matches_the_tip_distance():
    env = gym.make("nnpolicy/SparseDoublePendulum-v0")
    for seed in range(5):
        observations, rewards = rollout(env, seed, 500, action_seed=seed)
        s1, c1, s2, c2 = (observations[1:, k] for k in (0, 1, 3, 4))
        tip_x, tip_y = s1 + s2, -c1 - c2  # each link of length 1, angle 0 hanging down
        distance = np.hypot(tip_x, tip_y - 2.0)
        clear = np.abs(distance - 1.0) > 1e-3  # the joints are soft by less than that
        assert np.array_equal(rewards[clear], (distance[clear] < 1.0).astype(float))


def test_action_repeat_issues_each_action_k_times():
    plain = gym.make("nnpolicy/SparseCartpoleSwingup-v0")
    repeated = ActionRepeat(gym.make("nnpolicy/SparseCartpoleSwingup-v0"), 4)
    plain.reset(seed=5)
    repeated.reset(seed=5)
    for action in ([0.3], [-1.0], [0.8]):
        for _ in range(4):
            expected = plain.step(np.array(action))[0]
        assert np.array_equal(repeated.step(np.array(action))[0], expected)
    with pytest.raises(ValueError, match="whole number"):
        ActionRepeat(plain, 0)
