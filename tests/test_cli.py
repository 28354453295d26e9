import json

import pytest

from nnpolicy.cli import main

TINY = ["--env", "nnpolicy/PointMass-v0", "--train-episodes", "20", "--eval-episodes", "20"]


def read_rows(folder):
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    for row in rows:
        row.pop("wall_time_s")
    return rows


def test_envs_lists_the_five_tasks(capsys):
    assert main(["envs"]) == 0
    out = capsys.readouterr().out
    for name in (
        "SparseReacher",
        "SparseHalfCheetah",
        "SparseCartpoleSwingup",
        "SparseDoublePendulum",
        "SparseMountainCar",
    ):
        assert name in out


def test_train_evaluate_plot_end_to_end(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--policy", "nn2", "--iterations", "2", "--out", str(run)]) == 0
    assert {p.name for p in run.iterdir()} >= {
        "config.json",
        "metrics.csv",
        "metrics.jsonl",
        "checkpoint",
    }
    header = (run / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == [
        "iteration",
        "eval_success_rate",
        "eval_return_mean",
        "buffer_size",
        "action_norm_mean",
        "env_steps",
        "wall_time_s",
    ]
    assert len(read_rows(run)) == 2
    assert main(["evaluate", str(run), "--episodes", "10", "--sticky", "0,0.5"]) == 0
    evaluations = (run / "evaluations.jsonl").read_text().splitlines()
    assert [json.loads(line)["sticky"] for line in evaluations] == [0.0, 0.5]
    assert (
        main(["evaluate", str(run), "--episodes", "10", "--sticky", "0.25", "--sticky", "0"]) == 0
    )
    evaluations = (run / "evaluations.jsonl").read_text().splitlines()
    assert [json.loads(line)["sticky"] for line in evaluations[2:]] == [0.25, 0.0]
    assert main(["plot", str(run), "--out", str(tmp_path / "curve.png")]) == 0
    assert (tmp_path / "curve.png").read_bytes()[:4] == b"\x89PNG"


def test_resume_ends_with_the_numbers_of_an_uninterrupted_run(tmp_path):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    assert main(["train", *TINY, "--iterations", "3", "--seed", "5", "--out", str(whole)]) == 0
    assert main(["train", *TINY, "--iterations", "1", "--seed", "5", "--out", str(parts)]) == 0
    # an interruption after iteration 2's metrics were written but before its checkpoint
    assert (
        main(["train", *TINY, "--iterations", "2", "--seed", "5", "--out", str(parts), "--resume"])
        == 0
    )
    checkpoint = json.loads((parts / "checkpoint" / "policy.json").read_text())
    assert checkpoint["iterations_done"] == 2
    assert main(["train", *TINY, "--iterations", "3", "--out", str(parts), "--resume"]) == 0
    assert read_rows(parts) == read_rows(whole)


def test_resume_drops_metrics_rows_past_the_checkpoint(tmp_path):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "2", "--seed", "1", "--out", str(run)]) == 0
    expected = read_rows(run)
    lines = (run / "metrics.jsonl").read_text().splitlines()
    (run / "metrics.jsonl").write_text("\n".join(lines + [lines[-1]]) + "\n")  # a stray row
    assert main(["train", *TINY, "--iterations", "2", "--out", str(run), "--resume"]) == 0
    assert read_rows(run) == expected


def test_an_existing_run_is_kept_without_force(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "1", "--out", str(run)]) == 0
    before = (run / "metrics.jsonl").read_text()
    assert main(["train", *TINY, "--iterations", "1", "--seed", "9", "--out", str(run)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (run / "metrics.jsonl").read_text() == before
    assert (
        main(["train", *TINY, "--iterations", "1", "--seed", "9", "--out", str(run), "--force"])
        == 0
    )
    assert json.loads((run / "config.json").read_text())["config"]["seed"] == 9


def test_a_corrupt_checkpoint_is_reported_not_used(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "1", "--out", str(run)]) == 0
    (buffer,) = (run / "checkpoint").glob("buffer-*.npz")
    buffer.write_bytes(b"garbage")
    assert main(["evaluate", str(run)]) == 2
    assert "checksum" in capsys.readouterr().err


def test_video_writes_gif_and_mp4(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "1", "--out", str(run)]) == 0
    assert main(["video", str(run), "--out", str(tmp_path / "a.gif"), "--size", "64"]) == 0
    assert (tmp_path / "a.gif").read_bytes()[:3] == b"GIF"
    assert main(["video", str(run), "--out", str(tmp_path / "a.mp4"), "--episodes", "2"]) == 0
    assert (tmp_path / "a.mp4").stat().st_size > 1000
    assert main(["video", str(run), "--out", str(tmp_path / "a.avi")]) == 2
    assert ".mp4 or .gif" in capsys.readouterr().err


def test_reproduce_with_a_custom_scale_end_to_end(tmp_path, capsys):
    scale = {
        "seeds": 1,
        "iterations": {
            t: 1
            for t in (
                "SparseReacher",
                "SparseHalfCheetah",
                "SparseCartpoleSwingup",
                "SparseDoublePendulum",
                "SparseMountainCar",
            )
        },
        "train_episodes": 3,
        "eval_episodes": 3,
        "sticky_episodes": 3,
    }
    (tmp_path / "scale.json").write_text(json.dumps(scale))
    out = tmp_path / "sweep"
    assert (
        main(
            [
                "reproduce",
                "--scale",
                str(tmp_path / "scale.json"),
                "--only",
                "table1",
                "--out",
                str(out),
                "--workers",
                "1",
            ]
        )
        == 0
    )
    assert "Table 1" in (out / "report.md").read_text()
    assert "report:" in capsys.readouterr().out


def test_error_messages_keep_their_brackets(tmp_path, capsys, monkeypatch):
    import nnpolicy.experiments.parametric as parametric

    def missing():
        raise parametric.NNPolicyError("needs pip install 'nnpolicy[baselines]'")

    monkeypatch.setattr(parametric, "require_baselines", missing)
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--only", "fig3"]) == 2
    assert "nnpolicy[baselines]" in capsys.readouterr().err


def test_version_and_a_real_description(capsys):
    from nnpolicy import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"nnpolicy {__version__}"
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "parses, calls the library" not in out
    assert "NN-1 replays the stored successful" in " ".join(out.split())


def test_every_train_flag_shows_its_meaning_and_default_from_the_config(capsys):
    from nnpolicy.policies.config import OPTIONS

    assert main(["train", "--help"]) == 0
    text = capsys.readouterr().out
    out = "".join(text.split())  # argparse wraps lines, even at hyphens
    for option in OPTIONS:
        flag = "--" + option.flag.replace("_", "-")
        shown = "unset" if option.default is None else option.default
        expected = f"{option.help.rstrip('.')} (default: {shown})"
        assert flag in out and "".join(expected.split()) in out, flag
    # grouped as the options are: the paper's protocol first, then each group beyond it
    headings = [line for line in text.splitlines() if line and not line.startswith(" ")]
    assert headings.index("the paper's protocol:") < headings.index(
        "beyond the paper: exploration:"
    )
    for section in ("admission", "NN-1 retrieval", "NN-2 retrieval", "keys", "engine"):
        assert f"beyond the paper: {section}:" in headings
    for flag in ("--policy", "--iterations", "--env-kwargs", "--resume", "--force"):
        assert flag in out
    assert "{auto,gymnasium}" in out and "{ou,gaussian,none,coloured}" in out


def test_resume_accepts_flags_that_agree_with_the_stored_run(tmp_path):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "1", "--seed", "3", "--out", str(run)]) == 0
    again = ["train", *TINY, "--seed", "3", "--policy", "nn1", "--iterations", "2"]
    assert main([*again, "--out", str(run), "--resume"]) == 0
    assert len(read_rows(run)) == 2


@pytest.mark.parametrize(
    ("command", "hint"),
    [
        ("train", "the same command with --resume continues"),
        ("reproduce", "the same command again continues the sweep"),
        ("envs", None),
    ],
)
def test_a_stopped_command_says_how_to_go_on(command, hint, monkeypatch, capsys):
    import importlib

    def stopped(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(
        importlib.import_module(f"nnpolicy.cli.{command}"), f"cmd_{command}", stopped
    )
    argv = {"train": ["train", *TINY, "--out", "x"], "reproduce": ["reproduce", "--out", "x"]}
    assert main(argv.get(command, [command])) == 130
    err = " ".join(capsys.readouterr().err.split())
    assert "interrupted" in err
    if hint is None:
        assert "continues" not in err
    else:
        assert hint in err


def test_report_tells_the_committed_folders_apart_by_their_files():
    from pathlib import Path

    from nnpolicy.reports import report_kind

    results = Path(__file__).resolve().parents[1] / "docs" / "results"
    kinds = {
        "paper": "sweep",
        "beyond": "sweep",
        "ablations": "study",
        "probe": "suite",
        "probe/InvertedPendulum-v5": "probe",
    }
    for name, kind in kinds.items():
        if (results / name).is_dir():
            assert report_kind(results / name) == kind, name


def test_list_flags_take_commas_and_repeats():
    from nnpolicy.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["reproduce", "--out", "x", "--only", "fig2,table1", "--runs", "a*"])
    assert args.only == ("fig2", "table1") and args.runs == ("a*",)
    assert parser.parse_args(["reproduce", "--out", "x"]).only == (
        "fig2",
        "fig3",
        "fig4",
        "table1",
    )
    args = parser.parse_args(["explore", "--env", "A-v0,B-v0", "--env", "C-v0"])
    assert args.env == ("A-v0", "B-v0", "C-v0") and args.task_episodes == ()
    assert parser.parse_args(["evaluate", "r", "--sticky", "0, 0.5"]).sticky == (0.0, 0.5)
