"""``export_folder``: an export replaces an earlier one in the same folder, file for file, and a
run's own folder (one holding a checkpoint) is refused as a target."""

import json
import shutil

import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.export import PlainFiles, export_folder
from nnpolicy.experiments.run_folder import CHECKPOINT

ROW = {
    "iteration": 1,
    "eval_success_rate": 0.5,
    "eval_return_mean": 1.0,
    "train_success_rate": 0.25,
    "buffer_size": 200,
    "buffer_episodes": 1,
    "action_norm_mean": 0.5,
    "env_steps": 4000,
    "wall_time_s": 1.5,
}
FILES = PlainFiles(
    files=("plan.json", "figures/frames_*.png"),
    run_files=("config.json", "metrics.csv", "metrics.jsonl", "sticky.json"),
)


def run_folder(folder, *names):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text("{}")
    (folder / "metrics.jsonl").write_text(json.dumps(ROW) + "\n")
    for name in names:
        (folder / name).write_text("{}")


def export(source, target):
    return export_folder(source, target, FILES, lambda copy: copy, runs=["runs/a", "runs/b"])


def test_an_earlier_export_leaves_nothing_the_source_no_longer_has(tmp_path):
    source, target = tmp_path / "sweep", tmp_path / "copy"
    run_folder(source / "runs" / "a", "sticky.json")
    run_folder(source / "runs" / "b")
    (source / "plan.json").write_text("[]")
    (source / "figures").mkdir()
    (source / "figures" / "frames_a.png").write_bytes(b"png")
    export(source, target)
    (target / "notes.md").write_text("mine")
    assert (target / "runs" / "a" / "sticky.json").is_file()

    # a run started again (no results yet), a sticky evaluation and a frame strip gone
    for name in ("config.json", "metrics.jsonl", "sticky.json"):
        (source / "runs" / "a" / name).unlink()
    (source / "figures" / "frames_a.png").unlink()
    export(source, target)

    assert not (target / "runs" / "a").exists() or list((target / "runs" / "a").iterdir()) == []
    assert not (target / "figures" / "frames_a.png").exists()
    assert json.loads((target / "runs" / "b" / "metrics.jsonl").read_text()) == ROW
    assert (target / "runs" / "b" / "metrics.csv").is_file()
    assert (target / "notes.md").read_text() == "mine"  # not the export's: left alone


def test_a_run_the_source_lacks_keeps_the_earlier_exports_copy(tmp_path):
    source, target = tmp_path / "sweep", tmp_path / "copy"
    run_folder(source / "runs" / "a")
    run_folder(source / "runs" / "b", "sticky.json")
    export(source, target)
    # a sweep of run a alone: run b's folder is not there
    shutil.rmtree(source / "runs" / "b")
    export(source, target)
    assert sorted(path.name for path in (target / "runs" / "b").iterdir()) == [
        "config.json",
        "metrics.csv",
        "metrics.jsonl",
        "sticky.json",
    ]


def test_a_run_folder_with_a_checkpoint_is_refused_as_a_target(tmp_path):
    source, target = tmp_path / "sweep", tmp_path / "other"
    run_folder(source / "runs" / "a")
    (target / "runs" / "a" / CHECKPOINT).mkdir(parents=True)
    (target / "runs" / "a" / "metrics.jsonl").write_text("kept\n")
    with pytest.raises(NNPolicyError, match="holds a checkpoint"):
        export(source, target)
    assert (target / "runs" / "a" / "metrics.jsonl").read_text() == "kept\n"


def test_a_target_holding_a_link_is_refused_and_what_it_leads_to_kept(tmp_path):
    source, target, real = tmp_path / "sweep", tmp_path / "copy", tmp_path / "real"
    run_folder(source / "runs" / "a")
    run_folder(source / "runs" / "b")
    export(source, target)
    # a run of another folder, reached through a link (its checkpoint hidden behind it)
    run_folder(real / "b", "sticky.json")
    (real / "b" / CHECKPOINT).mkdir()
    shutil.rmtree(target / "runs" / "b")
    (target / "runs" / "b").symlink_to(real / "b", target_is_directory=True)
    with pytest.raises(NNPolicyError, match="symbolic link"):
        export(source, target)
    assert (real / "b" / "sticky.json").is_file()
    assert (real / "b" / CHECKPOINT).is_dir()
