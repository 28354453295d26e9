"""scripts/until_success.py: which stored tuples come up to their episode's success, and the
study of a saved NN-2 policy retrieving from those only."""

import sys
from pathlib import Path

import numpy as np

from nnpolicy.cli import main
from nnpolicy.policies.buffer import Buffer

sys.path.insert(0, str(Path(__file__).parent))
from script_files import load  # noqa: E402


def test_tuples_up_to_and_including_the_step_that_reaches_tau_are_kept():
    script = load("until_success")
    buffer = Buffer(1, 1)
    steps = np.zeros((4, 1))
    buffer.add(steps, steps, np.array([0.0, 1.0, 1.0, 0.0]))  # reaches tau 1 at step 1
    buffer.add(steps[:3], steps[:3], np.array([0.0, 0.0, 2.0]))  # at its last step
    kept = script.until_success(buffer, 1.0)
    assert kept.tolist() == [True, True, False, False, True, True, True]
    assert script.until_success(buffer, 2.0).tolist() == [True, True, True, False, True, True, True]


def test_the_study_of_a_saved_nn2_policy(tmp_path):
    script = load("until_success")
    run = tmp_path / "run"
    args = [
        "train",
        "--env",
        "nnpolicy/SparseDoublePendulum-v0",
        "--policy",
        "nn2",
        "--out",
        str(run),
    ]
    assert main([*args, "--iterations", "1", "--train-episodes", "10", "--eval-episodes", "3"]) == 0
    row = script.study(run, 3, pitch=1)
    assert row["tuples"] > 0 and 0.0 < row["kept"] <= 1.0
    assert 0.0 <= row["success_all"] <= 1.0 and 0.0 <= row["success_until_success"] <= 1.0
    keys = np.arange(12, dtype=np.float32).reshape(6, 2)
    index = script.RowsIndex(keys, np.array([1, 4]))
    _, rows = index.search(np.array([[8.0, 9.0], [0.0, 0.0]], dtype=np.float32))
    assert rows.tolist() == [4, 1]  # buffer rows, among the kept ones only
