"""nnpolicy probe --suite: every task probed into its own folder, one table from their cards."""

import importlib.util
import json
import shutil

import gymnasium as gym
import pytest

from nnpolicy.cli import main
from nnpolicy.probe import card_data
from nnpolicy.probe.benchmark_suites import (
    SUITES,
    Published,
    SuiteTask,
    probe_suite,
    suite_data,
    write_suite,
)

TINY = dict(budget=6000, seeds=2, iterations=4, eval_episodes=10, sticky_episodes=10)
POINT = SuiteTask(
    "nnpolicy/PointMass-v0", 1.0, Published("A", 1.0, "1k", "S0"), Published("B", 0.5, "2k", "S0")
)
POINT_HARD = SuiteTask(
    "nnpolicy/PointMass-v0",
    99.0,  # a return no point-mass episode reaches: the exploration-bound verdict
    Published("A", 1.0, "1k", "S0"),
    Published("B", 0.5, "2k", "S0"),
)


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite")
    tasks = (POINT,)
    path = probe_suite(tasks, out, ppo=False, workers=1, **TINY)
    return tasks, out, path


def test_the_table_is_the_cards(suite):
    tasks, out, path = suite
    data = json.loads((out / "suite.json").read_text())
    assert [row["env_id"] for row in data["tasks"]] == [task.env_id for task in tasks]
    card = card_data(out / tasks[0].folder)
    row = data["tasks"][0]
    assert row["verdict"] == card["verdict"]
    assert row["random_chance"] == pytest.approx(card["random"]["chance"])
    for kind in ("nn1", "nn2"):
        assert row[kind]["success"] == pytest.approx(card[kind]["final_success"])
        assert row[kind]["return"] == pytest.approx(card[kind]["final_return"])
    assert row["ppo"] is None
    text = path.read_text()
    assert "nnpolicy/PointMass-v0" in text and card["verdict"] in text
    assert f"{card['nn1']['final_success']['mean']:.2f}" in text
    assert "A: 1 at 1k (S0)" in text and "B: 0.5 at 2k (S0)" in text


def test_the_table_rebuilds_from_the_folders_alone(suite, tmp_path):
    tasks, out, path = suite
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "suite.md").unlink()
    (copy / "suite.json").unlink()
    assert write_suite(tasks, copy).read_text() == path.read_text()


def test_a_task_not_yet_probed_is_named(suite, tmp_path):
    tasks, _, _ = suite
    with pytest.raises(ValueError, match="holds no probe; run the suite first"):
        suite_data(tasks, tmp_path)


def test_each_task_keeps_its_own_threshold(tmp_path):
    probe_suite((POINT_HARD,), tmp_path, ppo=False, workers=1, **TINY)
    row = json.loads((tmp_path / "suite.json").read_text())["tasks"][0]
    assert row["threshold"] == 99.0 and row["settings"]["threshold"] == 99.0
    assert row["verdict"] == "exploration-bound: no first success"


def test_the_suites_name_real_tasks_with_box_actions():
    ids = [task.env_id for tasks in SUITES.values() for task in tasks]
    assert len(ids) == len(SUITES["benchmarks"]) * 2
    for env_id in ids:
        if env_id.startswith("dm_control/"):
            continue  # checked with the extra, in test_probe's dm_control test
        env = gym.make(env_id)
        assert isinstance(env.action_space, gym.spaces.Box)
        assert env.spec is not None and env.spec.reward_threshold is not None
        threshold = next(t.threshold for t in SUITES["gymnasium"] if t.env_id == env_id)
        assert threshold == env.spec.reward_threshold  # Gymnasium's own success threshold
        env.close()


@pytest.mark.skipif(
    not all(importlib.util.find_spec(name) for name in ("shimmy", "dm_control")),
    reason="needs nnpolicy[dmc]",
)
def test_the_dm_control_tasks_exist_and_pay_sparse_rewards():
    from nnpolicy.envs.suites import prepare
    from nnpolicy.rollout.make import make_env

    for task in SUITES["dmc-sparse"]:
        prepare(task.env_id)
        env = make_env(task.env_id)
        assert isinstance(env.action_space, gym.spaces.Box)
        env.reset(seed=0)
        rewards = [env.step(env.action_space.sample())[1] for _ in range(50)]
        assert all(0.0 <= r <= 1.0 for r in rewards)  # a step pays at most 1: return >= 1
        env.close()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--suite", "atari"], "unknown suite 'atari'; choose from dmc-sparse, gymnasium"),
        (["--suite", "gymnasium", "--env", "Pendulum-v1"], "leave out --env"),
        (["--suite", "gymnasium", "--threshold", "3"], "leave out --threshold"),
        ([], "needs --env ID, or --suite NAME"),
    ],
)
def test_bad_suite_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    assert main(["probe", "--out", str(tmp_path / "p"), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_cli_rebuilds_a_suite_it_did_not_run(suite, tmp_path, capsys, monkeypatch):
    tasks, out, path = suite
    monkeypatch.setitem(SUITES, "tiny", tasks)
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert main(["report", str(copy)]) == 0
    assert "table:" in capsys.readouterr().out
    assert (copy / "suite.md").read_text() == path.read_text()


def test_cli_exports_a_suite_without_checkpoints(suite, tmp_path, capsys, monkeypatch):
    tasks, out, path = suite
    monkeypatch.setitem(SUITES, "tiny", tasks)
    exported = tmp_path / "exported"
    assert main(["probe", "--suite", "tiny", "--out", str(out), "--export", str(exported)]) == 0
    assert str(exported / "suite.md") in capsys.readouterr().out.replace("\n", "")
    assert (exported / "suite.md").read_text() == path.read_text()
    assert not list(exported.rglob("checkpoint"))
    assert main(["report", str(exported)]) == 0
    assert (exported / "suite.json").read_text() == (out / "suite.json").read_text()
