"""``benchmarks/default_guidance.py``: which runs it retrains, each way, and what it compares."""

import dataclasses
import json
import sys
from pathlib import Path

import pytest

from benchmark_script import run_script

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import default_guidance  # noqa: E402
from nnpolicy.errors import NNPolicyError  # noqa: E402
from nnpolicy.experiments import backends  # noqa: E402
from nnpolicy.experiments.paper_runs import RunRequest  # noqa: E402
from nnpolicy.policies import NNConfig  # noqa: E402
from nnpolicy.policies.options import Engine  # noqa: E402

PAPER = Path(__file__).parents[1] / "docs" / "results" / "paper"


def test_it_retrains_the_committed_graph_runs_named_cut_to_the_iterations_asked_for():
    requests = default_guidance.graph_requests(PAPER, ["fig2/SparseHalfCheetah/nn2/*"], 10)
    assert [r.name for r in requests] == [f"fig2/SparseHalfCheetah/nn2/seed{s}" for s in range(5)]
    assert {r.iterations for r in requests} == {10}  # committed: 25
    assert {r.config.engine.index for r in requests} == {"hnsw"}
    ways = {kind: default_guidance.with_guidance(requests[0], kind) for kind in ("every", "guided")}
    assert ways["every"].config.engine.guidance == 0
    assert ways["guided"].config.engine.guidance is None
    with pytest.raises(NNPolicyError, match="no Fig. 2 NN-2 run on --index hnsw"):
        default_guidance.graph_requests(PAPER, ["fig2/SparseReacher/*"], None)


def test_both_ways_are_trained_and_the_unguided_one_checked_against_the_committed_run(tmp_path):
    config = NNConfig(seed=0, train_episodes=20, eval_episodes=5, engine=Engine(index="hnsw"))
    request = RunRequest(
        name="fig2/SparseReacher/nn2/seed0",
        experiment="fig2",
        task="SparseReacher",
        variant="nn2",
        seed=0,
        env_id="nnpolicy/SparseReacher-v0",
        policy="nn2",
        config=config,
        iterations=3,
    )
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "plan.json").write_text(json.dumps([backends.request_record(request)]))
    unguided = default_guidance.with_guidance(request, "every")
    backends.execute(unguided, str(sweep / "runs" / request.name))
    ran = run_script(
        "default_guidance.py",
        "--out",
        tmp_path / "out",
        "--sweep",
        sweep,
        "--runs",
        "fig2/*",
        "--iterations",
        2,
        "--workers",
        1,
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    row = json.loads(ran.stdout)["variants"]["SparseReacher/nn2"]
    assert row["iterations"] == [2] and row["every_matches_committed"]
    assert row["every_largest_differences_from_committed"] == {}
    for key in ("guided_minus_every", "guided_minus_every_exploring"):
        low, high = row[key][1:]
        assert low <= row[key][0] <= high
    for kind, guidance in (("every", 0), ("guided", None)):
        saved = json.loads((tmp_path / "out" / kind / request.name / "config.json").read_text())
        assert saved["config"]["engine"]["guidance"] == guidance


def test_a_cut_below_one_iteration_is_refused_in_one_line(tmp_path):
    ran = run_script("default_guidance.py", "--out", tmp_path, "--iterations", "0")
    assert ran.returncode == 2 and "--iterations" in ran.stderr.splitlines()[-1]


def test_the_kinds_differ_in_guidance_alone():
    request = default_guidance.graph_requests(PAPER, ["fig2/SparseHalfCheetah/nn2/seed0"], None)[0]
    every = default_guidance.with_guidance(request, "every")
    guided = default_guidance.with_guidance(request, "guided")
    assert dataclasses.replace(every.config.engine, guidance=None) == guided.config.engine
    assert every.iterations == guided.iterations == 25


def saved_run(folder: Path, engine: dict | None) -> Path:
    """A copy of a committed Half-Cheetah NN-2 run's config.json, its engine replaced."""
    data = json.loads((PAPER / "runs/fig2/SparseHalfCheetah/nn2/seed0/config.json").read_text())
    if engine is None:
        data["config"] = {"index": "hnsw", "seed": 0}  # the flat form of older folders
    else:
        data["config"]["engine"] = engine
    (folder / "config.json").write_text(json.dumps(data))
    return folder


@pytest.mark.parametrize(
    ("engine", "way"),
    [
        ({"index": "hnsw", "guidance": None}, "guided"),
        ({"index": "hnsw", "guidance": 0}, "every"),
        ({"index": "hnsw"}, "every"),  # saved before the option existed
        (None, "every"),  # saved flat, before the option existed
    ],
)
def test_the_committed_way_is_read_from_the_saved_config(tmp_path, engine, way):
    assert default_guidance.committed_way(saved_run(tmp_path, engine)) == way


def test_a_committed_run_guided_otherwise_is_refused(tmp_path):
    with pytest.raises(NNPolicyError, match="--guidance 4, neither way"):
        default_guidance.committed_way(saved_run(tmp_path, {"index": "hnsw", "guidance": 4}))


def test_a_damaged_committed_config_is_refused_in_one_line(tmp_path):
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(NNPolicyError, match="is not valid JSON"):
        default_guidance.committed_way(tmp_path)
