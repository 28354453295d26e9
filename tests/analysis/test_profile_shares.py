"""scripts/profile_shares.py: components and functions of folded py-spy stacks."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from script_files import load  # noqa: E402

FOLDED = """\
main (x.py:1);knn (nnpolicy/index/graph.py:101);search (faiss/swigfaiss.py:9) 6
main (x.py:1);knn (nnpolicy/index/graph.py:102) 1
main (x.py:1);step (nnpolicy/rollout/mujoco_batch.py:83);rollout (mujoco/rollout.py:5) 2
main (x.py:1);sum (numpy/core.py:3) 1
"""


def test_samples_go_to_the_innermost_component_and_function(tmp_path):
    shares = load("profile_shares")
    path = tmp_path / "run.folded"
    path.write_text(FOLDED)
    row = shares.shares(path)
    assert row["samples"] == 10
    assert row["search"] == 0.7 and row["simulation"] == 0.2 and row["other"] == 0.1
    counts = shares.functions(path)
    assert counts == {
        "knn (nnpolicy/index/graph.py)": 7,
        "step (nnpolicy/rollout/mujoco_batch.py)": 2,
    }
