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
