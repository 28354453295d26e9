"""``benchmarks/auto_recall.py``: which runs it retrains, and how it reads the builds it logged."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import auto_recall  # noqa: E402
from nnpolicy.errors import NNPolicyError  # noqa: E402

PAPER = Path(__file__).parents[1] / "docs" / "results" / "paper"


def test_it_retrains_the_committed_nn2_runs_named_with_the_index_asked_for():
    requests = auto_recall.nn2_requests(PAPER, ["fig2/SparseHalfCheetah/nn2/seed[0-1]"], "auto")
    assert [r.name for r in requests] == [
        "fig2/SparseHalfCheetah/nn2/seed0",
        "fig2/SparseHalfCheetah/nn2/seed1",
    ]
    assert {r.config.engine.index for r in requests} == {"auto"}  # committed: hnsw
    assert not any(r.sticky or r.search_check for r in requests)
    reacher = auto_recall.nn2_requests(PAPER, ["fig2/SparseReacher/*"], "auto-ivf")
    assert {r.policy for r in reacher} == {"nn2"} and len(reacher) == 5
    with pytest.raises(NNPolicyError, match="no NN-2 run"):
        auto_recall.nn2_requests(PAPER, ["fig2/SparseReacher/nn1/*"], "auto")


def test_a_build_logged_twice_counts_once_and_the_file_comes_before_its_graph(tmp_path):
    log = tmp_path / "run.jsonl"
    rows = [
        {"keys": 10_000, "backend": "ivf", "recall": 1.0},
        {"keys": 160_000, "backend": "ivf", "recall": 0.98},
        {"keys": 160_000, "backend": "hnsw", "recall": 1.0},
        {"keys": 10_000, "backend": "ivf", "recall": 1.0},  # redone after a resume
    ]
    log.write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert auto_recall.builds(log) == rows[:3]
    assert auto_recall.builds(tmp_path / "absent.jsonl") == []
