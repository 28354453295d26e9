"""Run folders written before eval_env_steps was a column stay readable and resumable."""

import json

from nnpolicy.cli import main
from nnpolicy.experiments.run_folder import read_metrics
from nnpolicy.policies import METRIC_COLUMNS, NNPolicy

TINY = ["--env", "nnpolicy/PointMass-v0", "--train-episodes", "10", "--eval-episodes", "10"]


def as_before_the_column(run):
    """Rewrite the run's rows and checkpoint as they were written before the column."""
    lines = (run / "metrics.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    for row in rows:
        del row["eval_env_steps"]
    (run / "metrics.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    meta_path = run / "checkpoint" / "policy.json"
    meta = json.loads(meta_path.read_text())
    del meta["eval_env_steps"]
    meta_path.write_text(json.dumps(meta))


def test_an_older_run_is_read_and_resumed(tmp_path):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "2", "--out", str(run)]) == 0
    assert set(read_metrics(run)[0]) == set(METRIC_COLUMNS)
    as_before_the_column(run)
    rows = read_metrics(run)
    assert len(rows) == 2 and "eval_env_steps" not in rows[0]
    assert NNPolicy.load(run / "checkpoint").eval_env_steps == 0
    assert main(["train", *TINY, "--iterations", "3", "--out", str(run), "--resume"]) == 0
    rows = read_metrics(run)
    assert [("eval_env_steps" in row) for row in rows] == [False, False, True]
    header, *table = (run / "metrics.csv").read_text().splitlines()
    assert header.split(",")[-1] == "eval_env_steps"
    assert table[0].endswith(",") and not table[2].endswith(",")
