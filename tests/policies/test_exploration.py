"""Options beyond the paper's variant: coloured noise, exploration holds, the top-k threshold."""

import json

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy
from nnpolicy.policies.exploring import noise_fn
from nnpolicy.policies.noise import episode_noise
from nnpolicy.policies.protocol import evaluation_episodes
from nnpolicy.rollout.episodes import TRAIN, _generators, hold_schedule, plan_episode

POINT = "nnpolicy/PointMass-v0"
CAR = "nnpolicy/SparseMountainCar-v0"
DENSE_CAR = "nnpolicy/DenseMountainCar-v0"


# ----- coloured noise -----------------------------------------------------------------------
def spectrum_slope(noise: np.ndarray) -> float:
    """Least-squares slope of log power against log frequency, periodograms averaged."""
    power = (np.abs(np.fft.rfft(noise, axis=0)) ** 2).mean(axis=1)
    frequencies = np.fft.rfftfreq(len(noise))
    band = slice(4, len(frequencies) - 1)  # off the flattened lowest bins and the Nyquist one
    return float(np.polyfit(np.log(frequencies[band]), np.log(power[band]), 1)[0])


@pytest.mark.parametrize("beta", [0.0, 0.5, 1.0, 2.0])
def test_coloured_noise_has_the_spectrum_slope_minus_beta(beta):
    noise = episode_noise("coloured", np.random.default_rng(0), 8192, 32, 0.2, beta=beta)
    assert noise.shape == (8192, 32)
    assert abs(spectrum_slope(noise) + beta) < 0.05


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_coloured_noise_steps_have_standard_deviation_sigma(beta):
    # over episodes: 4,000 episodes of 200 steps, one action dimension each
    noise = episode_noise("coloured", np.random.default_rng(1), 200, 4000, 0.3, beta=beta)
    per_step = noise.std(axis=1)
    assert abs(per_step.mean() - 0.3) < 0.01
    assert np.all(np.abs(per_step - 0.3) < 0.03)
    # pink noise is correlated in time, unlike white: neighbouring steps move together
    lag_one = np.mean(noise[1:] * noise[:-1]) / noise.var()
    assert lag_one > 0.5


def test_a_training_episode_draws_its_coloured_noise_from_its_own_generator():
    policy = NN1(
        CAR, NNConfig().with_options(noise="coloured", noise_sigma=0.4, noise_beta=1.5, seed=3)
    )
    plan = plan_episode(
        3, TRAIN, 2, 7, steps=100, action_space=policy.action_space, noise_fn=noise_fn(policy, True)
    )
    own = _generators(3, TRAIN, 2, 7)[1]
    expected = episode_noise("coloured", own, 100, policy.action_size, 0.4, beta=1.5)
    np.testing.assert_array_equal(plan.noise, expected)
    quiet = plan_episode(
        3,
        TRAIN,
        2,
        7,
        steps=100,
        action_space=policy.action_space,
        noise_fn=noise_fn(policy, False),
    )
    assert not quiet.noise.any()


def test_coloured_noise_trains_and_predict_refuses_to_draw_it_step_by_step():
    policy = NN1(
        POINT, NNConfig().with_options(noise="coloured", train_episodes=40, eval_episodes=5, seed=0)
    )
    policy.learn(2)
    assert policy.buffer.episodes > 0
    observation = np.zeros(4)
    policy.predict(observation)  # deterministic: no noise, fine
    with pytest.raises(NNPolicyError, match="coloured noise is drawn for a whole episode"):
        policy.predict(observation, deterministic=False)


# ----- exploration holds --------------------------------------------------------------------
def test_hold_schedule_covers_the_horizon_with_lengths_in_the_range():
    rng = np.random.default_rng(0)
    for steps in (1, 2, 9, 10, 11, 333):
        lengths = hold_schedule(rng, steps, 3, 8)
        assert lengths.sum() == steps and np.all(lengths >= 1)
        assert np.all((lengths[:-1] >= 3) & (lengths[:-1] <= 8)) and lengths[-1] <= 8
    many = hold_schedule(np.random.default_rng(1), 100_000, 2, 5)
    assert set(np.unique(many[:-1])) == {2, 3, 4, 5}
    assert abs(many[:-1].mean() - 3.5) < 0.02


def runs(actions: np.ndarray) -> list[int]:
    """Lengths of the runs of equal consecutive rows."""
    changes = np.flatnonzero(np.any(actions[1:] != actions[:-1], axis=1)) + 1
    edges = np.concatenate([[0], changes, [len(actions)]])
    return np.diff(edges).tolist()


def test_random_actions_of_an_empty_buffer_are_held_for_the_drawn_lengths():
    config = NNConfig().with_options(
        explore_repeat_min=5, explore_repeat_max=12, max_episode_steps=90, seed=2
    )
    policy = NN1(CAR, config)  # random actions never reach the flag in 90 steps
    episodes = policy.run_episodes(6, TRAIN, 0, explore=True)
    assert policy.buffer.episodes == 0
    for number, episode in enumerate(episodes):
        plan = plan_episode(
            2,
            TRAIN,
            0,
            number,
            steps=policy.horizon,
            action_space=policy.action_space,
            noise_fn=noise_fn(policy, True),
            hold=(5, 12),
        )
        assert plan.holds is not None
        assert runs(episode.actions) == plan.holds.tolist()
        assert all(5 <= n <= 12 for n in runs(episode.actions)[:-1])


def test_noise_is_held_and_the_episode_keeps_its_other_draws():
    policy = NN1(POINT, NNConfig().with_options(noise="gaussian"))
    make = noise_fn(policy, True)
    args = dict(steps=30, action_space=policy.action_space, noise_fn=make)
    plain = plan_episode(0, TRAIN, 1, 4, **args)
    held = plan_episode(0, TRAIN, 1, 4, **args, hold=(2, 4))
    assert plain.reset_seed == held.reset_seed and plain.holds is None
    assert runs(held.noise) == held.holds.tolist() == runs(held.random_actions)
    firsts = np.concatenate([[0], np.cumsum(held.holds)[:-1]])
    np.testing.assert_array_equal(held.noise[firsts], plain.noise[firsts])
    one = plan_episode(0, TRAIN, 1, 4, **args, hold=(1, 1))  # the default: nothing held
    np.testing.assert_array_equal(one.noise, plain.noise)
    np.testing.assert_array_equal(one.random_actions, plain.random_actions)


def test_evaluation_is_unaffected_by_exploration_holds():
    held = NN1(
        POINT,
        NNConfig().with_options(explore_repeat_min=3, explore_repeat_max=6, train_episodes=40),
    )
    plain = NN1(POINT, NNConfig(train_episodes=40))
    # an empty buffer: evaluation's random actions are not held
    for one, other in zip(evaluation_episodes(held, 5), evaluation_episodes(plain, 5), strict=True):
        np.testing.assert_array_equal(one.actions, other.actions)
    held.learn(2)
    assert held.buffer.episodes > 0
    plain.buffer = held.buffer
    plain.rebuild_index()
    pairs = zip(evaluation_episodes(held, 20), evaluation_episodes(plain, 20), strict=True)
    for one, other in pairs:
        np.testing.assert_array_equal(one.actions, other.actions)


# ----- the top-k threshold -----------------------------------------------------------------
def record_batches(policy):
    """Wrap ``policy.store`` to record, for every batch: the bar before it and what entered."""
    seen = []
    original = policy.store

    def store(episodes):
        seen.append((policy.admission_threshold, [e.total_return for e in episodes]))
        original(episodes)

    policy.store = store
    return seen


def top_k(returns, k):
    """The rule, written out: indices of the k highest returns, the newest of equal ones."""
    order = sorted(range(len(returns)), key=lambda i: (-returns[i], -i))
    return sorted(order[:k])


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_top_k_keeps_the_best_episodes_and_never_admits_below_the_bar(cls):
    tau, k = -35.0, 6
    config = NNConfig().with_options(
        threshold=tau,
        threshold_rule="top-k",
        threshold_k=k,
        train_episodes=20,
        eval_episodes=0,
        batch_episodes=5,
        max_episode_steps=40,
        seed=1,
    )
    policy = cls(DENSE_CAR, config)
    seen = record_batches(policy)
    everything = []  # every training episode's return, in order
    bars = []
    for iteration in range(3):
        before = len(seen)
        episodes = policy.run_episodes(20, TRAIN, iteration, explore=True)
        assert len(seen) - before <= 4
        everything.extend(e.total_return for e in episodes)
        bars.append(policy.admission_threshold)
    admitted = [r for bar, entered in seen for r in entered]
    assert admitted and all(r >= bar for bar, entered in seen for r in entered)
    assert len(admitted) < len(everything)  # the bar rose above some episodes
    # the buffer is exactly the top k of the episodes that reached tau (ties: newest)
    eligible = [r for r in everything if r >= tau]
    expected = [eligible[i] for i in top_k(eligible, k)]
    np.testing.assert_array_equal(policy.buffer.episode_returns(), expected)
    assert policy.admission_threshold == max(tau, sorted(eligible)[-k])
    assert bars == sorted(bars) and bars[0] >= tau
    # the index holds the buffer's keys, in its order
    assert len(policy.index) == (policy.buffer.episodes if cls is NN1 else policy.buffer.steps)
    np.testing.assert_array_equal(policy.index.search(policy.index_keys(0))[1][:3], [0, 1, 2])


def test_the_fixed_rule_never_prunes_and_keeps_the_bar_at_tau():
    config = NNConfig(threshold=-35.0, train_episodes=20, eval_episodes=0, max_episode_steps=40)
    policy = NN1(DENSE_CAR, config)
    episodes = policy.run_episodes(20, TRAIN, 0, explore=True)
    assert policy.admission_threshold == -35.0
    assert policy.buffer.episodes == sum(e.total_return >= -35.0 for e in episodes)


def test_buffer_keeps_chosen_episodes_in_order():
    policy = NN1(POINT, NNConfig())
    for value in range(5):
        length = 2 + value
        policy.buffer.add(np.full((length, 4), value), np.full((length, 2), value), np.ones(length))
    policy.buffer.keep_episodes(np.array([True, False, True, False, True]))
    assert policy.buffer.lengths.tolist() == [2, 4, 6]
    assert np.unique(policy.buffer.observations[:, 0]).tolist() == [0, 2, 4]
    assert policy.buffer.episode_returns().tolist() == [2.0, 4.0, 6.0]


@pytest.mark.parametrize(("cls", "index"), [(NN1, "exact"), (NN2, "ivf"), (NN2, "hnsw")])
def test_a_saved_and_loaded_top_k_policy_continues_as_an_uninterrupted_one(tmp_path, cls, index):
    config = NNConfig().with_options(
        threshold=-40.0,
        threshold_rule="top-k",
        threshold_k=4,
        train_episodes=10,
        eval_episodes=3,
        batch_episodes=5,
        max_episode_steps=30,
        index=index,
        noise="coloured",
        explore_repeat_min=2,
        explore_repeat_max=5,
        seed=5,
    )

    def rows(policy, iterations):
        out = []
        policy.learn(iterations, callback=out.append)
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in out]

    whole = cls(DENSE_CAR, config)
    whole_rows = rows(whole, 3)
    part = cls(DENSE_CAR, config)
    part_rows = rows(part, 1)
    part.save(tmp_path / "p")
    saved = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert saved["admission_threshold"] == part.admission_threshold > -40.0
    resumed = NNPolicy.load(tmp_path / "p")
    assert resumed.admission_threshold == part.admission_threshold
    part_rows += rows(resumed, 2)
    assert part_rows == whole_rows
    assert resumed.admission_threshold == whole.admission_threshold
    for name, array in whole.buffer.state().items():
        np.testing.assert_array_equal(resumed.buffer.state()[name], array)
    queries = np.random.default_rng(0).uniform(-1, 1, (50, whole.key_size))
    np.testing.assert_array_equal(resumed.search(queries)[1], whole.search(queries)[1])


def test_a_checkpoint_whose_bar_is_below_tau_is_refused(tmp_path):
    config = NNConfig(threshold=-40.0, train_episodes=10, eval_episodes=0, max_episode_steps=30)
    NN1(DENSE_CAR, config).learn(1).save(tmp_path / "p")
    meta_path = tmp_path / "p" / "policy.json"
    meta = json.loads(meta_path.read_text())
    meta["admission_threshold"] = -50.0
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(NNPolicyError, match="admission_threshold -50.0 does not fit"):
        NNPolicy.load(tmp_path / "p")
    del meta["admission_threshold"]  # saved before the bar existed: tau
    meta_path.write_text(json.dumps(meta))
    assert NNPolicy.load(tmp_path / "p").admission_threshold == -40.0


# ----- bad values ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"noise": "pink"}, "noise must be one of ou, gaussian, none, coloured, got 'pink'"),
        ({"noise_beta": -0.5}, "noise_beta must be >= 0, got -0.5"),
        ({"noise_beta": float("nan")}, "noise_beta must be a finite number"),
        ({"explore_repeat_max": 0}, "explore_repeat_max must be >= 1, got 0"),
        ({"explore_repeat_min": 1.5}, "explore_repeat_min must be a whole number"),
        (
            {"explore_repeat_min": 4, "explore_repeat_max": 3},
            "explore_repeat_min 4 is above explore_repeat_max 3",
        ),
        ({"threshold_rule": "adaptive"}, "threshold_rule must be one of fixed, top-k"),
        ({"threshold_k": 0}, "threshold_k must be >= 1, got 0"),
    ],
)
def test_bad_values_give_one_line_errors(values, message):
    with pytest.raises(NNPolicyError) as error:
        NNConfig().with_options(**values)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_new_options_are_train_flags(capsys):
    from nnpolicy.cli import main

    assert main(["train", "--help"]) == 0
    out = "".join(capsys.readouterr().out.split())
    for flag in (
        "--noise-beta",
        "--explore-repeat-min",
        "--explore-repeat-max",
        "--threshold-rule",
        "--threshold-k",
    ):
        assert flag in out
    assert "{fixed,top-k}" in out and "{ou,gaussian,none,coloured}" in out
