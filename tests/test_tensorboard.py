"""TensorBoard logs: real event files, read back and compared with metrics.jsonl."""

import json
import sys

import pytest

pytest.importorskip("tensorboardX")

from nnpolicy.cli import main  # noqa: E402
from nnpolicy.experiments.tensorboard_logs import log_runs  # noqa: E402
from nnpolicy.policies import METRIC_COLUMNS, NN2, NNConfig  # noqa: E402
from nnpolicy.tensorboard import read_scalars, same_value  # noqa: E402

TINY = ["--env", "nnpolicy/PointMass-v0", "--train-episodes", "20", "--eval-episodes", "10"]


def rows_of(run):
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def assert_logged(logdir, rows):
    scalars = read_scalars(logdir)
    assert set(scalars) == set(METRIC_COLUMNS)
    for column in METRIC_COLUMNS:
        logged = scalars[column]
        assert [step for step, _ in logged] == [row["iteration"] for row in rows]
        for (_, value), row in zip(logged, rows, strict=True):
            assert same_value(value, row[column]), (column, value, row[column])


def test_train_logs_every_iteration_and_resume_adds_the_rest(tmp_path):
    run, logs = tmp_path / "run", tmp_path / "tb"
    args = ["train", *TINY, "--policy", "nn2", "--threshold=-20", "--out", str(run)]
    assert main([*args, "--iterations", "2", "--tensorboard", str(logs)]) == 0
    assert_logged(logs, rows_of(run))
    assert main([*args, "--iterations", "3", "--resume", "--tensorboard", str(logs)]) == 0
    assert len(rows_of(run)) == 3
    assert_logged(logs, rows_of(run))


def test_learn_takes_tensorboard_log_as_stable_baselines3_names_it(tmp_path):
    seen = []
    config = NNConfig(train_episodes=20, eval_episodes=10)
    NN2("nnpolicy/PointMass-v0", config).learn(
        2, callback=seen.append, tensorboard_log=tmp_path / "tb"
    )
    assert_logged(tmp_path / "tb", json.loads(json.dumps(seen)))


def test_a_sweep_folder_gets_one_log_per_run_and_again_the_same(tmp_path):
    root = tmp_path / "sweep"
    for seed in (0, 1):
        run = root / "runs" / f"seed{seed}"
        args = ["train", *TINY, "--iterations", "1", "--seed", str(seed), "--out", str(run)]
        assert main(args) == 0
    written = log_runs(root, tmp_path / "tb")
    assert [p.relative_to(tmp_path / "tb").as_posix() for p in written] == [
        "runs/seed0",
        "runs/seed1",
    ]
    log_runs(root, tmp_path / "tb")  # rewritten, not doubled
    for seed in (0, 1):
        assert_logged(
            tmp_path / "tb" / "runs" / f"seed{seed}", rows_of(root / "runs" / f"seed{seed}")
        )


def test_tensorboards_own_reader_agrees(tmp_path):
    event_accumulator = pytest.importorskip(
        "tensorboard.backend.event_processing.event_accumulator"
    )
    run, logs = tmp_path / "run", tmp_path / "tb"
    assert (
        main(["train", *TINY, "--iterations", "2", "--out", str(run), "--tensorboard", str(logs)])
        == 0
    )
    accumulator = event_accumulator.EventAccumulator(str(logs))
    accumulator.Reload()
    rows = rows_of(run)
    for column in METRIC_COLUMNS:
        events = accumulator.Scalars(column)
        assert [e.step for e in events] == [row["iteration"] for row in rows]
        assert all(same_value(e.value, row[column]) for e, row in zip(events, rows, strict=True))


def test_probe_and_reproduce_take_the_flag(tmp_path):
    from nnpolicy.cli import build_parser

    parser = build_parser()
    for argv in (
        ["probe", "--env", "nnpolicy/PointMass-v0", "--out", "x", "--tensorboard", "tb"],
        ["reproduce", "--out", "x", "--tensorboard", "tb"],
    ):
        assert parser.parse_args(argv).tensorboard == "tb"


def test_without_the_extra_each_command_names_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tensorboardX", None)
    for argv in (
        ["train", *TINY, "--out", str(tmp_path / "run"), "--tensorboard", str(tmp_path / "tb")],
        [
            "probe",
            "--env",
            "nnpolicy/PointMass-v0",
            "--out",
            str(tmp_path / "p"),
            "--tensorboard",
            "tb",
        ],
        ["reproduce", "--out", str(tmp_path / "r"), "--quick", "--tensorboard", "tb"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "pip install 'nnpolicy[tensorboard]'" in err and "\n" not in err
        assert not any((tmp_path / name).exists() for name in ("run", "p", "r"))
