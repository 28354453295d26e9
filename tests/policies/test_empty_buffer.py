"""Exploring with nothing stored: the exploration table and the empty_buffer option."""

import json

import numpy as np
import pytest

from nnpolicy.analysis.exploration import markdown
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import exploration
from nnpolicy.experiments.exploration import (
    KINDS,
    exploration_table,
    kind_episodes,
    wilson_interval,
)
from nnpolicy.policies import NN1, NN2, NNConfig
from nnpolicy.policies.empty_buffer import share_draw
from nnpolicy.policies.exploring import noise_fn
from nnpolicy.policies.protocol import evaluation_episodes
from nnpolicy.rollout.episodes import TRAIN, noise_alone, plan_episode

POINT = "nnpolicy/PointMass-v0"
CAR = "nnpolicy/SparseMountainCar-v0"
BY_NAME = {kind.name: kind for kind in KINDS}


# ----- the table ----------------------------------------------------------------------------
def test_wilson_interval_matches_its_formula():
    low, high = wilson_interval(0, 10)
    z2 = exploration.Z95**2
    assert low == 0.0 and high == pytest.approx(z2 / (10 + z2))
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(1 - high) and low == pytest.approx(0.2366, abs=1e-4)
    assert wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(NNPolicyError):
        wilson_interval(0, 0)


def test_a_cell_is_recomputed_from_its_episodes():
    kinds = [BY_NAME["uniform"], BY_NAME["ou-dt1-s1"]]
    table = exploration_table([POINT], 6, seed=2, threshold=1.0, kinds=kinds)
    cells = table["tasks"][POINT]["cells"]
    for kind in kinds:
        episodes = kind_episodes(POINT, kind, 6, seed=2)
        successes = sum(e.total_return >= 1.0 for e in episodes)
        cell = cells[kind.name]
        assert cell["episodes"] == 6 and cell["successes"] == successes
        assert cell["rate"] == successes / 6
        assert (cell["low"], cell["high"]) == wilson_interval(successes, 6)
        assert cell["return_mean"] == pytest.approx(np.mean([e.total_return for e in episodes]))
    assert table["tasks"][POINT]["horizon"] == 30
    assert [k["name"] for k in table["kinds"]] == ["uniform", "ou-dt1-s1"]


def test_the_uniform_cells_are_the_training_episodes_of_an_empty_buffer():
    # Mountain Car: uniform random actions never reach the flag in these few episodes
    policy = NN1(CAR, NNConfig(seed=4, batch_episodes=2))
    trained = policy.run_episodes(3, TRAIN, 0, explore=True)
    assert policy.buffer.episodes == 0
    table = kind_episodes(CAR, BY_NAME["uniform"], 3, seed=4)
    for one, other in zip(table, trained, strict=True):
        np.testing.assert_array_equal(one.actions, other.actions)
        np.testing.assert_array_equal(one.observations, other.observations)


@pytest.mark.parametrize("name", ["ou-dt1-s1", "pink-s0.2", "uniform-hold8-32"])
def test_each_row_is_what_its_config_trains_with_while_the_buffer_is_empty(name):
    kind = BY_NAME[name]
    config = NNConfig().with_options(seed=1, max_episode_steps=60, **kind.config())
    policy = NN1(CAR, config)  # nothing reaches the flag in 60 steps
    trained = policy.run_episodes(4, TRAIN, 0, explore=True)
    assert policy.buffer.episodes == 0
    for number, episode in enumerate(trained):
        plan = plan_episode(
            1,
            TRAIN,
            0,
            number,
            steps=60,
            action_space=policy.action_space,
            noise_fn=noise_fn(policy, True, empty=True),
            hold=kind.hold,
        )
        expected = noise_alone(plan, policy.action_space) if kind.actions == "noise" else plan
        np.testing.assert_array_equal(episode.actions, expected.random_actions)


def test_episode_k_is_training_episode_k_mod_100_of_iteration_k_div_100():
    kind = BY_NAME["gaussian-s0.2"]
    episodes = kind_episodes(POINT, kind, 102, seed=3)
    policy = NN1(POINT, NNConfig().with_options(seed=3, noise="gaussian", empty_buffer="noise"))
    for k in (0, 99, 100, 101):
        plan = plan_episode(
            3,
            TRAIN,
            k // 100,
            k % 100,
            steps=30,
            action_space=policy.action_space,
            noise_fn=noise_fn(policy, True, empty=True),
        )
        actions = noise_alone(plan, policy.action_space).random_actions
        np.testing.assert_array_equal(episodes[k].actions, actions[: len(episodes[k].actions)])


def test_a_cell_does_not_depend_on_how_its_episodes_are_batched(monkeypatch):
    kind = BY_NAME["brown-s1"]
    wide = kind_episodes(POINT, kind, 5, seed=0)
    monkeypatch.setattr(exploration, "WIDTH", 2)
    narrow = kind_episodes(POINT, kind, 5, seed=0)
    for one, other in zip(wide, narrow, strict=True):
        np.testing.assert_array_equal(one.actions, other.actions)
        np.testing.assert_array_equal(one.rewards, other.rewards)


def test_noise_alone_is_the_centre_plus_the_noise_clipped():
    policy = NN1(CAR, NNConfig())
    plan = plan_episode(
        0,
        TRAIN,
        0,
        0,
        steps=50,
        action_space=policy.action_space,
        noise_fn=lambda rng, steps, size: 3.0 * rng.standard_normal((steps, size)),
    )
    alone = noise_alone(plan, policy.action_space)
    np.testing.assert_array_equal(alone.random_actions, np.clip(plan.noise, -1.0, 1.0))
    assert not alone.noise.any() and alone.reset_seed == plan.reset_seed


def test_the_explore_command_writes_the_page_and_its_json(tmp_path, capsys):
    from nnpolicy.cli import main

    out = tmp_path / "results" / "exploration.md"
    assert main(["explore", "--env", POINT, "--episodes", "2", "--out", str(out)]) == 0
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["command"].startswith(f"nnpolicy explore --env {POINT} --episodes 2")
    assert set(data["tasks"][POINT]["cells"]) == set(BY_NAME)
    page = out.read_text()
    assert data["command"] in page and "| uniform random (the paper's empty buffer) |" in page
    assert "--empty-buffer noise --noise ou --empty-buffer-sigma 1 --ou-dt 1" in page
    assert "PointMass-v0 (2)" in capsys.readouterr().out
    for bad in (
        ["--episodes", "0"],
        ["--task-episodes", "nnpolicy/SparseReacher-v0=5"],  # not measured here
        ["--task-episodes", f"{POINT}=x"],
        ["--out", str(tmp_path / "table.txt")],
    ):
        assert main(["explore", "--env", POINT, "--episodes", "1", *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


# ----- the empty_buffer option --------------------------------------------------------------
def test_empty_buffer_noise_explores_with_the_noise_alone_and_evaluation_is_unchanged():
    config = NNConfig().with_options(
        empty_buffer="noise",
        noise="ou",
        ou_dt=1.0,
        empty_buffer_sigma=1.0,
        seed=0,
        max_episode_steps=80,
    )
    policy = NN1(CAR, config)
    plain = NN1(CAR, NNConfig(seed=0, max_episode_steps=80))
    trained = policy.run_episodes(3, TRAIN, 0, explore=True)
    uniform = plain.run_episodes(3, TRAIN, 0, explore=True)
    assert policy.buffer.episodes == plain.buffer.episodes == 0
    for one, other in zip(trained, uniform, strict=True):
        assert not np.array_equal(one.actions, other.actions)
        # OU with dt 1 at sigma 1: neighbouring actions move together
        assert np.corrcoef(one.actions[1:, 0], one.actions[:-1, 0])[0, 1] > 0.5
    # evaluation with an empty buffer: uniform random actions, as before
    pairs = zip(evaluation_episodes(policy, 4), evaluation_episodes(plain, 4), strict=True)
    for one, other in pairs:
        np.testing.assert_array_equal(one.actions, other.actions)


def test_empty_buffer_ou_dt_sets_the_time_step_only_while_the_buffer_is_empty():
    apart = NN1(
        CAR,
        NNConfig().with_options(
            empty_buffer="noise", empty_buffer_sigma=1.0, empty_buffer_ou_dt=1.0
        ),
    )
    shared = NN1(
        CAR, NNConfig().with_options(empty_buffer="noise", empty_buffer_sigma=1.0, ou_dt=1.0)
    )
    default = NN1(CAR, NNConfig())
    rng = np.random.default_rng
    # while empty: the process of dt 1; once something is stored: the paper's dt 0.01
    np.testing.assert_array_equal(
        noise_fn(apart, True, empty=True)(rng(5), 50, 1),
        noise_fn(shared, True, empty=True)(rng(5), 50, 1),
    )
    np.testing.assert_array_equal(
        noise_fn(apart, True)(rng(5), 50, 1), noise_fn(default, True)(rng(5), 50, 1)
    )
    assert not np.array_equal(
        noise_fn(apart, True)(rng(5), 50, 1), noise_fn(shared, True)(rng(5), 50, 1)
    )


def test_empty_buffer_share_mixes_the_noise_alone_with_the_paper_s_uniform_actions():
    noise = dict(empty_buffer="noise", empty_buffer_sigma=1.0, seed=6, max_episode_steps=60)
    uniform = NN1(CAR, NNConfig(seed=6, max_episode_steps=60)).run_episodes(
        12, TRAIN, 0, explore=True
    )
    alone = NN1(CAR, NNConfig().with_options(**noise)).run_episodes(12, TRAIN, 0, explore=True)
    mixed_policy = NN1(
        CAR, NNConfig().with_options(empty_buffer_share=0.5, batch_episodes=5, **noise)
    )
    mixed = mixed_policy.run_episodes(12, TRAIN, 0, explore=True)
    chosen = [share_draw(6, TRAIN, 0, n) < 0.5 for n in range(12)]
    assert 0 < sum(chosen) < 12
    for number, episode in enumerate(mixed):
        like = alone[number] if chosen[number] else uniform[number]
        np.testing.assert_array_equal(episode.actions, like.actions)
    # share 0 is the paper's exploration exactly
    none = NN1(CAR, NNConfig().with_options(empty_buffer_share=0.0, **noise)).run_episodes(
        12, TRAIN, 0, explore=True
    )
    for one, other in zip(none, uniform, strict=True):
        np.testing.assert_array_equal(one.actions, other.actions)


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_once_an_episode_is_stored_exploration_is_the_paper_s(cls):
    common = dict(
        noise="coloured", noise_beta=2.0, train_episodes=20, eval_episodes=5, batch_episodes=5
    )
    noisy = cls(
        POINT,
        NNConfig().with_options(empty_buffer="noise", empty_buffer_sigma=1.0, seed=3, **common),
    )
    noisy.learn(1)
    assert noisy.buffer.episodes > 0
    plain = cls(POINT, NNConfig().with_options(seed=3, **common))
    plain.buffer = noisy.buffer
    plain.rebuild_index()
    one = noisy.run_episodes(5, TRAIN, 1, explore=True)
    other = plain.run_episodes(5, TRAIN, 1, explore=True)
    for a, b in zip(one, other, strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)
    for a, b in zip(evaluation_episodes(noisy, 5), evaluation_episodes(plain, 5), strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)


def test_empty_buffer_noise_finds_mountain_car_s_flag_where_uniform_does_not():
    kind = BY_NAME["ou-dt1-s1"]
    found = NN1(CAR, NNConfig().with_options(train_episodes=40, eval_episodes=0, **kind.config()))
    uniform = NN1(CAR, NNConfig(train_episodes=40, eval_episodes=0))
    found.learn(1)
    uniform.learn(1)
    assert uniform.buffer.episodes == 0
    assert found.buffer.episodes >= 1


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"empty_buffer": "gaussian"}, "empty_buffer"),
        ({"empty_buffer": "noise", "noise": "none"}, "noise none at sigma 0.2"),
        ({"empty_buffer": "noise", "noise_sigma": 0.0}, "at sigma 0 is none"),
        ({"empty_buffer": "noise", "empty_buffer_sigma": 0.0}, "at sigma 0 is none"),
        ({"empty_buffer_sigma": 0.5}, "applies only with empty_buffer noise"),
        ({"empty_buffer_ou_dt": 1.0}, "empty_buffer_ou_dt applies only with empty_buffer"),
        ({"empty_buffer_share": 0.5}, "empty_buffer_share applies only with empty_buffer"),
        ({"empty_buffer": "noise", "empty_buffer_share": 1.5}, "empty_buffer_share"),
        (
            {"empty_buffer": "noise", "noise": "gaussian", "empty_buffer_ou_dt": 1.0},
            "with noise gaussian leave it unset",
        ),
        ({"empty_buffer": "noise", "empty_buffer_ou_dt": 0.0}, "empty_buffer_ou_dt"),
        ({"empty_buffer": "noise", "empty_buffer_sigma": -1.0}, "empty_buffer_sigma"),
        ({"empty_buffer": "noise", "empty_buffer_sigma": float("nan")}, "empty_buffer_sigma"),
    ],
)
def test_bad_empty_buffer_settings_are_one_line_errors(settings, message):
    with pytest.raises(NNPolicyError, match=message) as caught:
        NNConfig().with_options(**settings)
    assert "\n" not in str(caught.value)


def test_a_config_saved_before_the_option_loads_as_the_paper_s():
    data = NNConfig().flat()  # the flat form run folders were saved in
    del data["empty_buffer"], data["empty_buffer_sigma"], data["empty_buffer_ou_dt"]
    del data["empty_buffer_share"]
    config = NNConfig.from_dict(data)
    assert config == NNConfig() and config.exploration is None


def test_the_committed_table_recomputes_and_its_page_is_its_json():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[2] / "docs" / "results"
    data = json.loads((folder / "exploration.json").read_text())
    assert data["command"].startswith("nnpolicy explore")
    task = "nnpolicy/SparseReacher-v0"  # the cheapest task: its cells take a second each
    for name in ("uniform", "ou-dt1-s1"):
        episodes = kind_episodes(task, BY_NAME[name], data["tasks"][task]["episodes"])
        assert exploration.cell(episodes, 1.0) == data["tasks"][task]["cells"][name]
    table = {key: value for key, value in data.items() if key != "command"}
    assert (folder / "exploration.md").read_text() == markdown(table, data["command"])
