"""nnpolicy probe: the card end to end on real simulators at tiny budgets, its numbers recomputed
from the run files, Dict observations and is_success, and bad input."""

import importlib.util
import json
import shutil

import numpy as np
import pytest
from goal_task import GOAL_TASK
from scipy.stats import binomtest

from nnpolicy.cli import main
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NNConfig
from nnpolicy.probe import VERDICTS, card_data, probe, read_settings, write_card
from nnpolicy.probe.card import verdict
from nnpolicy.rollout.make import make_env

POINT = "nnpolicy/PointMass-v0"
TINY = dict(budget=6000, seeds=2, iterations=4, eval_episodes=10, sticky_episodes=10)
HAS_DMC = all(importlib.util.find_spec(name) for name in ("shimmy", "dm_control"))
HAS_SB3 = all(importlib.util.find_spec(name) for name in ("stable_baselines3", "torch"))
DMC_TASK = "dm_control/cartpole-swingup_sparse-v0"


@pytest.fixture(scope="module")
def point_probe(tmp_path_factory):
    out = tmp_path_factory.mktemp("probe") / "point"
    probe(POINT, out, threshold=1.0, ppo=False, workers=1, **TINY)
    return out


def rows(path):
    return [json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines()]


def test_card_numbers_are_the_run_files(point_probe):
    card = json.loads((point_probe / "card.json").read_text())
    settings = read_settings(point_probe)
    assert settings.train_episodes == 6000 // (4 * 30)
    finals = {}
    for kind in ("nn1", "nn2"):
        runs = [rows(point_probe / f"runs/{kind}/seed{s}") for s in range(2)]
        assert all(len(r) == 4 for r in runs)
        assert all(r[-1]["env_steps"] <= 6000 for r in runs)
        finals[kind] = [np.mean([row["eval_success_rate"] for row in r[-3:]]) for r in runs]
        assert card[kind]["final_success"]["mean"] == pytest.approx(np.mean(finals[kind]))
        assert card[kind]["per_seed_final_success"] == pytest.approx(finals[kind])
        returns = [np.mean([row["eval_return_mean"] for row in r[-3:]]) for r in runs]
        assert card[kind]["final_return"]["mean"] == pytest.approx(np.mean(returns))
        # first success: the first iteration whose training episodes held one
        firsts = []
        for r in runs:
            hit = next(i for i, row in enumerate(r) if row["train_success_rate"] > 0)
            firsts.append(r[hit]["env_steps"])
        first = card[kind]["first_success"]["env_steps"]
        assert first["seeds"] == 2 and first["value"]["mean"] == pytest.approx(np.mean(firsts))
        level = card[kind]["success_50"]["env_steps"]
        reached = []
        for r in runs:
            hit = [row for row in r if row["eval_success_rate"] >= 0.5]
            if hit:
                reached.append(hit[0]["env_steps"])
        assert level["seeds"] == len(reached)
        if reached:
            assert level["value"]["mean"] == pytest.approx(np.mean(reached))
        sticky = [
            json.loads((point_probe / f"runs/{kind}/seed{s}/sticky.json").read_text())
            for s in range(2)
        ]
        for number, p in enumerate((0.0, 0.05, 0.25, 0.5)):
            values = [
                next(x["success_rate"] for x in records if x["sticky"] == p) for records in sticky
            ]
            assert card[kind]["sticky"][number]["sticky"] == p
            assert card[kind]["sticky"][number]["success"]["mean"] == pytest.approx(np.mean(values))
    gaps = np.array(finals["nn1"]) - np.array(finals["nn2"])
    assert card["gap_nn1_minus_nn2"]["mean"] == pytest.approx(gaps.mean())
    # random exploration: every exploring episode, success by the threshold
    randoms = [
        json.loads((point_probe / f"runs/random/seed{s}/random.json").read_text()) for s in range(2)
    ]
    won = np.concatenate([np.array(r["returns"]) >= 1.0 for r in randoms])
    # 1,500 steps an iteration: at least 50 episodes of at most 30 steps, more as some end early
    counts = [n for r in randoms for n in r["episodes_per_iteration"]]
    assert card["random"]["episodes"] == len(won) == sum(counts) and min(counts) >= 50
    for r in randoms:
        ends = np.cumsum(r["episodes_per_iteration"])
        used = np.diff(np.concatenate([[0], np.cumsum(r["lengths"])[ends - 1]]))
        assert np.all((used > 1500 - 30) & (used <= 1500))
    assert card["random"]["successes"] == won.sum()
    ci = binomtest(int(won.sum()), len(won)).proportion_ci(method="exact")
    assert card["random"]["chance_low"] == pytest.approx(ci.low)
    assert card["verdict"] == verdict(card)
    assert card["verdict"] == VERDICTS[1]  # the toy is solved open loop
    text = (point_probe / "card.md").read_text()
    assert f"**Verdict: {VERDICTS[1]}" in text
    assert (point_probe / "card.png").stat().st_size > 10_000


def test_random_exploration_is_the_nn_runs_until_their_first_success(point_probe):
    """An empty buffer explores with the episode's random actions: the same episodes."""
    for seed in range(2):
        data = json.loads((point_probe / f"runs/random/seed{seed}/random.json").read_text())
        first = int(np.argmax(np.array(data["returns"]) >= 1.0))
        ends = np.cumsum(data["episodes_per_iteration"])
        iteration = int(np.searchsorted(ends, first, side="right"))
        for kind in ("nn1", "nn2"):
            r = rows(point_probe / f"runs/{kind}/seed{seed}")
            hit = next(i for i, row in enumerate(r) if row["train_success_rate"] > 0)
            assert hit == iteration
            before = sum(data["lengths"][: ends[iteration - 1] if iteration else 0])
            if iteration > 0:
                assert r[iteration - 1]["env_steps"] == before


def test_card_rebuilds_from_the_folder_alone(point_probe, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(point_probe, copy)
    for name in ("card.json", "card.md", "card.png"):
        (copy / name).unlink()
    write_card(copy)
    assert (copy / "card.json").read_text() == (point_probe / "card.json").read_text()
    assert (copy / "card.md").read_text() == (point_probe / "card.md").read_text()
    assert main(["report", str(copy)]) == 0


def test_an_exported_probe_holds_no_checkpoint_and_redraws_the_same_card(point_probe, tmp_path):
    exported = tmp_path / "exported"
    assert main(["probe", "--out", str(point_probe), "--export", str(exported)]) == 0
    assert not list(exported.rglob("checkpoint")) and not list(exported.rglob("*.npz"))
    assert (exported / "card.json").read_text() == (point_probe / "card.json").read_text()
    for name in ("card.json", "card.md"):
        (exported / name).unlink()
    assert main(["report", str(exported)]) == 0
    assert (exported / "card.md").read_text() == (point_probe / "card.md").read_text()
    assert main(["probe", "--out", str(point_probe), "--export", str(exported)]) == 0  # again


def test_an_unfinished_probe_or_a_target_of_other_settings_is_not_exported(
    point_probe, tmp_path, capsys
):
    unfinished = tmp_path / "unfinished"
    shutil.copytree(point_probe, unfinished)
    (unfinished / "runs/nn2/seed1/sticky.json").unlink()
    assert main(["probe", "--out", str(unfinished), "--export", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unfinished parts (runs/nn2/seed1)" in err
    assert not (tmp_path / "e").exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["probe", "--out", str(point_probe), "--export", str(other)]) == 2
    assert "already holds files" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "mine"


def test_a_stopped_probe_resumes_what_is_missing(point_probe, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(point_probe, copy)
    random0 = copy / "runs/random/seed0/random.json"
    before = json.loads(random0.read_text())
    random0.unlink()
    (copy / "runs/nn2/seed1/sticky.json").unlink()
    with pytest.raises(NNPolicyError, match="has not finished"):
        card_data(copy)
    probe(POINT, copy, threshold=1.0, ppo=False, workers=1, **TINY)
    after = json.loads(random0.read_text())
    assert after["returns"] == before["returns"] and after["lengths"] == before["lengths"]
    same = ("nn1", "nn2", "gap_nn1_minus_nn2", "verdict")
    new, old = card_data(copy), json.loads((point_probe / "card.json").read_text())
    for key in same:
        assert new[key] == old[key]
    assert new["random"]["successes"] == old["random"]["successes"]


def test_a_probe_of_other_settings_is_refused(point_probe, capsys):
    code = main(
        ["probe", "--env", POINT, "--threshold", "1", "--budget", "3000", "--iterations", "4"]
        + ["--out", str(point_probe), "--no-ppo"]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "budget 6000 (asked: 3000)" in err


def test_cli_probe_writes_the_card(tmp_path, capsys):
    out = tmp_path / "cli"
    code = main(
        ["probe", "--env", POINT, "--threshold", "1", "--budget", "1500", "--iterations", "1"]
        + ["--seeds", "1", "--eval-episodes", "5", "--sticky-episodes", "5", "--no-ppo"]
        + ["--workers", "1", "--out", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    assert "card:" in capsys.readouterr().out
    assert json.loads((out / "card.json").read_text())["settings"]["budget"] == 1500


def test_nn_options_change_the_nn_runs_and_nothing_else(point_probe, tmp_path, capsys):
    assert "nn_options" not in json.loads((point_probe / "probe.json").read_text())
    out = tmp_path / "options"
    options = {"empty_buffer": "noise", "history": 2, "index": "exact"}
    probe(POINT, out, threshold=1.0, ppo=False, workers=1, nn_options=options, **TINY)
    assert read_settings(out).nn_options == options
    for kind in ("nn1", "nn2"):
        saved = json.loads((out / f"runs/{kind}/seed0/config.json").read_text())["config"]
        config = NNConfig.from_dict(saved).flat()
        assert {name: config[name] for name in options} == options
    # random exploration stays uniform random: the default probe's episodes
    for seed in (0, 1):
        name = f"runs/random/seed{seed}/random.json"
        ours, default = (json.loads((f / name).read_text()) for f in (out, point_probe))
        assert ours["returns"] == default["returns"]
    nn1 = [
        [r["train_success_rate"] for r in rows(f / "runs/nn1/seed0")] for f in (out, point_probe)
    ]
    assert nn1[0] != nn1[1]  # noise, not uniform actions, while the buffer is empty
    assert "NN-1 and NN-2 ran with empty_buffer noise, history 2, index exact" in (
        (out / "card.md").read_text()
    )
    code = main(
        ["probe", "--env", POINT, "--threshold", "1", "--budget", "6000", "--iterations", "4"]
        + ["--seeds", "2", "--eval-episodes", "10", "--sticky-episodes", "10", "--no-ppo"]
        + ["--nn-options", '{"history": 3}', "--out", str(out)]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nn_options" in err and "history': 3" in err


def test_dict_observations_and_is_success_on_a_task_of_our_own(tmp_path):
    """Dict observations (the goal kept in the key), reward -1 a step, success from info."""
    env = make_env(GOAL_TASK)
    assert env.observation_space.shape == (8,)  # observation 4, achieved 2, desired 2
    policy = NN1(GOAL_TASK, NNConfig().with_options(success="info"))
    assert policy.observation_size == 8 and policy.key_size == 8
    out = tmp_path / "goal"
    probe(GOAL_TASK, out, success="info", ppo=False, workers=1, **TINY)
    card = json.loads((out / "card.json").read_text())
    randoms = [json.loads((out / f"runs/random/seed{s}/random.json").read_text()) for s in (0, 1)]
    flags = np.concatenate([r["is_success"] for r in randoms])
    assert card["random"]["successes"] == flags.sum() > 0
    assert all(ret < 0 for r in randoms for ret in r["returns"])  # -1 a step until success
    assert card["nn1"]["final_success"]["mean"] > 0.5
    assert "info['is_success']" in (out / "card.md").read_text()


@pytest.mark.skipif(not HAS_DMC, reason="needs nnpolicy[dmc]")
def test_dm_control_task_flattened_and_probed(tmp_path, capsys):
    env = make_env(DMC_TASK)
    assert env.observation_space.shape == (5,)  # position 3 + velocity 2
    assert env.spec.max_episode_steps == 1000
    env.close()
    # the suite gives no info['is_success']
    code = main(["probe", "--env", DMC_TASK, "--success", "info", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "is_success" in err
    out = tmp_path / "dmc"
    probe(
        DMC_TASK,
        out,
        threshold=1.0,
        budget=1000,
        seeds=1,
        iterations=1,
        eval_episodes=1,
        sticky_episodes=1,
        ppo=False,
        workers=1,
    )
    card = json.loads((out / "card.json").read_text())
    assert card["random"]["episodes"] == 1
    assert card["verdict"] in VERDICTS


@pytest.mark.skipif(not HAS_SB3, reason="needs nnpolicy[baselines]")
@pytest.mark.filterwarnings("error:You have specified a mini-batch size")  # none dropped
def test_ppo_reference_at_the_same_budget(tmp_path):
    out = tmp_path / "ppo"
    probe(
        POINT,
        out,
        threshold=1.0,
        budget=1500,
        seeds=1,
        iterations=1,
        eval_episodes=5,
        sticky_episodes=5,
        workers=1,
    )
    result = json.loads((out / "runs/ppo/seed0/result.json").read_text())
    card = json.loads((out / "card.json").read_text())
    assert result["steps"] == card["ppo"]["steps"] == 1500
    expected = np.mean(np.array(result["returns"]) >= 1.0)
    assert card["ppo"]["final_success"]["mean"] == pytest.approx(expected)
    assert "PPO (Stable-Baselines3, 1,500 steps)" in (out / "card.md").read_text()


BAD = [
    (["--env", "CartPole-v1", "--threshold", "100"], "Discrete action space"),
    (["--env", "Pendulum-v1", "--success", "info"], "is_success"),
    (["--env", POINT, "--threshold", "1", "--budget", "100"], "less than one episode"),
    (["--env", POINT], "--threshold X"),
    (["--env", POINT, "--success", "info", "--threshold", "1"], "leave it out"),
    (["--env", POINT, "--threshold", "1", "--seeds", "0"], "--seeds"),
    (["--env", POINT, "--threshold", "nan"], "--threshold"),
    (["--env", POINT, "--threshold", "1", "--workers", "0"], "--workers"),
    (["--threshold", "1"], "--env"),
    (["--env", POINT, "--threshold", "1", "--nn-options", "[1]"], "--nn-options must be"),
    (["--env", POINT, "--threshold", "1", "--nn-options", "{"], "--nn-options must be"),
    (["--env", POINT, "--threshold", "1", "--nn-options", '{"bogus": 1}'], "unknown NN config"),
    (["--env", POINT, "--threshold", "1", "--nn-options", '{"seed": 3}'], "set by --seeds"),
    (["--env", POINT, "--threshold", "1", "--nn-options", '{"index": "x"}'], "--nn-options: in"),
    (["--env", POINT, "--threshold", "1", "--nn-options", '{"neighbours": 3}'], "to NN-2 only"),
    (["--env", POINT, "--threshold", "1", "--nn-options", '{"choose": "reliable"}'], "NN-1 only"),
    (["--env", POINT, "--threshold", "1", "--preset", "recommended"], "changes neither NN-1 nor"),
]


@pytest.mark.parametrize(("args", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    code = main(["probe", *args, "--no-ppo", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert message in err
    assert not out.exists()


def test_success_info_fills_the_buffer_where_a_return_threshold_would_not():
    with pytest.raises(NNPolicyError, match="threshold_rule"):
        NNConfig().with_options(success="info", threshold_rule="top-k")
    config = NNConfig(train_episodes=50, eval_episodes=5, seed=1)
    by_return = NN1(GOAL_TASK, config).learn(2)  # returns are negative: tau 1 is never met
    assert by_return.buffer.episodes == 0
    by_info = NN1(GOAL_TASK, config.with_options(**{"success": "info"})).learn(2)
    assert by_info.buffer.episodes > 0
    assert all(r > -30 for r in by_info.buffer.episode_returns())  # reached before the horizon
    assert main(["train", "--env", POINT, "--success", "nope", "--out", "x"]) == 2


def test_a_dm_control_id_without_the_extra_names_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(__import__("sys").modules, "shimmy", None)  # as if not installed
    code = main(
        ["probe", "--env", "dm_control/nothing-v0", "--threshold", "1"]
        + ["--out", str(tmp_path / "x")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "nnpolicy[dmc]" in err


def test_a_task_whose_episodes_end_early_still_gets_the_budget_of_experience(tmp_path):
    out = tmp_path / "pendulum"
    probe(
        "InvertedPendulum-v5",
        out,
        threshold=950.0,
        budget=6000,
        seeds=1,
        iterations=2,
        eval_episodes=2,
        sticky_episodes=2,
        ppo=False,
        workers=1,
    )
    assert read_settings(out).train_steps == 3000
    random = json.loads((out / "runs/random/seed0/random.json").read_text())
    # within 3,000 steps an iteration, and more than 3,000 minus one 1,000-step horizon
    assert 4000 < sum(random["lengths"]) <= 6000 and len(random["lengths"]) > 100
    assert sum(random["episodes_per_iteration"]) == len(random["lengths"])
    for kind in ("nn1", "nn2"):  # exploration-bound: each explored as random exploration did
        assert rows(out / f"runs/{kind}/seed0")[-1]["env_steps"] == sum(random["lengths"])
    card = json.loads((out / "card.json").read_text())
    assert card["verdict"] == VERDICTS[0] and card["random"]["episodes"] == len(random["lengths"])
    assert "within 3,000 steps each" in (out / "card.md").read_text()


@pytest.fixture(scope="module")
def preset_probe(tmp_path_factory):
    out = tmp_path_factory.mktemp("probe") / "preset"
    probe(POINT, out, threshold=1.0, ppo=False, workers=1, preset="nn2-std", **TINY)
    return out


def test_a_preset_runs_beside_the_paper_and_the_card_says_which_solved(point_probe, preset_probe):
    assert read_settings(preset_probe).preset == "nn2-std"
    assert "preset" not in json.loads((point_probe / "probe.json").read_text())
    # the preset is made for NN-2: its NN-2 runs, under runs/PRESET/, with the preset's options
    assert sorted(p.name for p in (preset_probe / "runs/nn2-std").iterdir()) == ["nn2"]
    saved = json.loads((preset_probe / "runs/nn2-std/nn2/seed0/config.json").read_text())
    config = NNConfig.from_dict(saved["config"]).flat()
    expected = NNConfig.preset("nn2-std", "nn2").flat()
    assert {name: config[name] for name in ("key_scale", "empty_buffer", "empty_buffer_share")} == {
        name: expected[name] for name in ("key_scale", "empty_buffer", "empty_buffer_share")
    }
    # the paper's parts are the probe without a preset, run for run
    for kind in ("nn1", "nn2"):
        ours, theirs = (
            [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows(f / run)]
            for f, run in (
                (preset_probe, f"runs/{kind}/seed1"),
                (point_probe, f"runs/{kind}/seed1"),
            )
        )
        assert ours == theirs
    card = json.loads((preset_probe / "card.json").read_text())
    paper = json.loads((point_probe / "card.json").read_text())
    assert card["verdict"] == paper["verdict"]
    assert card["nn1"]["final_success"] == paper["nn1"]["final_success"]
    part = card["preset"]["policies"]["nn2"]
    finals = [
        np.mean(
            [r["eval_success_rate"] for r in rows(preset_probe / f"runs/nn2-std/nn2/seed{s}")][-3:]
        )
        for s in range(2)
    ]
    assert part["per_seed_final_success"] == pytest.approx(finals)
    assert list(card["preset"]["policies"]) == ["nn2"]
    solved = [
        label
        for label, value in (
            ("NN-1", card["nn1"]),
            ("NN-2", card["nn2"]),
            ("NN-2 (nn2-std)", part),
        )
        if value["final_success"]["mean"] >= 0.5
    ]
    assert card["solved_by"] == solved
    # the preset's verdict: its NN-2, with the paper's NN-1 for the kind it is not made for
    changed = {**card, "nn2": part}
    assert card["preset"]["verdict"] == verdict(changed)
    text = (preset_probe / "card.md").read_text()
    assert "| NN-2 (nn2-std) |" in text and "| p | NN-1 | NN-2 | NN-2 (nn2-std) |" in text
    assert f"preset nn2-std: {card['preset']['verdict']}" in text
    assert f"solved by: {', '.join(solved) or 'none'}" in text
    # and it rebuilds from the files alone, an export too
    before = (preset_probe / "card.md").read_text()
    write_card(preset_probe)
    assert (preset_probe / "card.md").read_text() == before


def test_a_preset_is_checked_before_anything_runs(point_probe, tmp_path, capsys):
    from nnpolicy.probe.run import plan_probe

    settings = plan_probe(
        POINT,
        threshold=1.0,
        ppo=False,
        preset="nn1-reliable",
        nn_options={"empty_buffer": "noise", "empty_buffer_sigma": 0.5},
    )
    config = settings.config(0, preset="nn1-reliable").flat()
    assert config["choose"] == "reliable" and config["empty_buffer_sigma"] == 0.5  # ours wins
    assert settings.preset_kinds == ("nn1",)
    assert plan_probe(POINT, threshold=1.0, ppo=False, preset="paper").preset is None
    args = ["probe", "--env", POINT, "--threshold", "1", "--no-ppo", "--out"]
    assert main([*args, str(tmp_path / "bad"), "--preset", "bogus"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unknown preset 'bogus'" in err and "nn2-std" in err
    assert not (tmp_path / "bad").exists()
    # a folder probed without a preset is not continued with one
    tiny = ["--budget", "6000", "--iterations", "4", "--seeds", "2", "--eval-episodes", "10"]
    code = main([*args, str(point_probe), *tiny, "--sticky-episodes", "10", "--preset", "nn2-std"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "preset none (asked: 'nn2-std')" in err
    # a probe file naming a preset this installation does not know is refused, by name
    copy = tmp_path / "copy"
    copy.mkdir()
    data = json.loads((point_probe / "probe.json").read_text())
    (copy / "probe.json").write_text(json.dumps({**data, "preset": "bogus"}))
    with pytest.raises(NNPolicyError, match="preset 'bogus' is none of this installation's"):
        read_settings(copy)


def test_a_suite_probed_with_a_preset_tables_it_beside_the_paper(preset_probe, tmp_path):
    from nnpolicy.probe.benchmark_suites import Published, SuiteTask, write_suite

    published = Published("A", 1.0, "1k", "S0")
    tasks = tuple(SuiteTask(name, 1.0, published, published) for name in ("a/A-v0", "b/B-v0"))
    for task in tasks:
        shutil.copytree(preset_probe, tmp_path / task.folder)
    text = write_suite(tasks, tmp_path).read_text()
    data = json.loads((tmp_path / "suite.json").read_text())
    card = json.loads((preset_probe / "card.json").read_text())
    row = data["tasks"][0]["preset"]
    assert row["name"] == "nn2-std" and row["verdict"] == card["preset"]["verdict"]
    assert row["policies"]["nn2"]["success"] == card["preset"]["policies"]["nn2"]["final_success"]
    assert "## With the preset nn2-std" in text and "| a/A-v0 | nn2-std |" in text
    solved = int(card["preset"]["policies"]["nn2"]["final_success"]["mean"] >= 0.5)
    assert f"by one of the preset's: {2 * solved} of 2" in text
    # across the tasks, the preset's NN-2 against the paper's
    assert "nn2@nn2-std over nn2" in [record["variant"] for record in data["across"]]
    assert "NN-2 (nn2-std)" in text
