"""``benchmarks/search_success.py``: the same saved policy evaluated with each search, on as
many episodes as asked, and bad input refused in one line."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from nnpolicy.experiments.run_folder import CHECKPOINT
from nnpolicy.policies import NN2, NNConfig
from nnpolicy.policies.options import Engine

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "search_success.py"


def run(*args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True
    )


def test_each_search_is_evaluated_on_the_episodes_asked_for(tmp_path):
    config = NNConfig(seed=0, train_episodes=40, eval_episodes=4, engine=Engine(index="hnsw"))
    NN2("nnpolicy/SparseReacher-v0", config).learn(2).save(tmp_path / CHECKPOINT)
    ran = run(
        tmp_path,
        "--kinds",
        "exact",
        "--guidance",
        "8",
        "--guide-tolerance",
        "-1",
        "--guide-ef",
        "16",
        "--episodes",
        "6",
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    row = out["runs"][0]
    assert out["episodes"] == 6 and out["guidance"] == {"k": 8, "tolerance": -1.0, "ef": 16}
    assert {kind: row[kind]["episodes"] for kind in ("own", "guided", "exact")} == {
        "own": 6,
        "guided": 6,
        "exact": 6,
    }
    assert row["own"]["index"]["backend"] == "hnsw" and row["exact"]["index"]["backend"] == "exact"
    assert out["summary"]["exact"]["minus_exact"][0] == 0.0


def test_without_own_only_the_others_are_evaluated_and_each_run_is_saved(tmp_path):
    config = NNConfig(seed=1, train_episodes=30, eval_episodes=3, engine=Engine(index="hnsw"))
    NN2("nnpolicy/SparseReacher-v0", config).learn(1).save(tmp_path / CHECKPOINT)
    saved = tmp_path / "saved.json"
    saved.write_text("older numbers")
    ran = run(tmp_path, "--kinds", "exact", "--guidance", "4", "--without-own", "--save", saved)
    assert ran.returncode == 0, ran.stderr
    assert "own" not in ran.stdout and "guided" in ran.stdout
    row = json.loads(saved.read_text())["runs"][0]
    assert set(row) == {"run", "keys", "guided", "exact"}
    assert [path.name for path in tmp_path.iterdir() if "partial" in path.name] == []


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--episodes", "0"], "--episodes"),
        (["--guide-ef", "-1"], "--guide-ef"),
        (["--guide-ef", "16"], "--guidance"),
        (["--kinds", "hnsw"], "--kinds"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(tmp_path, args, named):
    (tmp_path / CHECKPOINT).mkdir()
    ran = run(tmp_path, *args)
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


def test_a_folder_without_a_checkpoint_is_named(tmp_path):
    ran = run(tmp_path / "nowhere")
    assert ran.returncode == 2 and "nowhere" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """One small saved policy and exact search's numbers on it, as ``--save`` wrote them."""
    folder = tmp_path_factory.mktemp("run")
    config = NNConfig(seed=2, train_episodes=30, eval_episodes=3, engine=Engine(index="hnsw"))
    NN2("nnpolicy/SparseReacher-v0", config).learn(1).save(folder / CHECKPOINT)
    saved = folder.parent / f"{folder.name}-exact.json"
    ran = run(folder, "--kinds", "exact", "--without-own", "--episodes", "5", "--save", saved)
    assert ran.returncode == 0, ran.stderr
    return folder, saved


def test_exact_search_is_taken_from_an_earlier_file_once_checked(measured):
    folder, saved = measured
    ran = run(
        folder,
        "--kinds",
        "exact",
        "--guidance",
        "4",
        "--without-own",
        "--episodes",
        "5",
        "--exact-from",
        saved,
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    assert out["exact_from"] == str(saved)
    assert out["runs"][0]["exact"] == json.loads(saved.read_text())["runs"][0]["exact"]
    assert out["runs"][0]["guided"]["episodes"] == 5


def rewrite(saved, tmp_path, change):
    numbers = json.loads(saved.read_text())
    change(numbers["runs"][0])
    other = tmp_path / "other.json"
    other.write_text(json.dumps(numbers))
    return other


@pytest.mark.parametrize(
    ("change", "episodes", "named"),
    [
        (lambda row: row["exact"].update(success_rate=0.123), "5", "evaluated exactly again"),
        (lambda row: row.update(keys=row["keys"] + 1), "5", "keys"),
        (lambda row: row.update(run="/elsewhere"), "5", "holds no exact search"),
        (lambda row: row["exact"].update(episodes="5"), "5", "not a number"),
        (lambda row: None, "6", "other than 6 episodes"),
    ],
)
def test_an_earlier_file_that_does_not_fit_is_refused_in_one_line(
    measured, tmp_path, change, episodes, named
):
    folder, saved = measured
    other = rewrite(saved, tmp_path, change)
    ran = run(
        folder, "--kinds", "exact", "--guidance", "4", "--episodes", episodes, "--exact-from", other
    )
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1], ran.stderr
    assert "Traceback" not in ran.stderr


def test_an_earlier_file_that_is_not_json_is_refused_in_one_line(measured, tmp_path):
    folder, _ = measured
    (tmp_path / "bad.json").write_text("{not json")
    ran = run(folder, "--exact-from", tmp_path / "bad.json")
    assert ran.returncode == 2 and "bad.json is not an earlier" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
