"""A committed, exported sweep rebuilds its summary.json and report.md from its files alone."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from nnpolicy.cli import main
from nnpolicy.reproduction import reproduce

sys.path.insert(0, str(Path(__file__).parent))
from tiny import TINY  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def in_git() -> bool:
    return shutil.which("git") is not None and (ROOT / ".git").exists()


def ignored(relative: list[str]) -> set[str]:
    """Which of these repository paths ``.gitignore`` keeps out of a commit."""
    result = subprocess.run(
        ["git", "check-ignore", "--no-index", "--stdin"],
        cwd=ROOT,
        input="\n".join(relative),
        capture_output=True,
        text=True,
    )
    return set(result.stdout.split())


def clone_of(folder: Path, target: Path, as_path: str) -> Path:
    """Copy what a commit of ``folder`` at ``as_path`` in the repository would hold."""
    files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    left_out = ignored([f"{as_path}/{f}" for f in files]) if in_git() else set()
    for name in files:
        if f"{as_path}/{name}" not in left_out:
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(folder / name, target / name)
    return target


def test_an_exported_sweep_rebuilds_its_summary_byte_for_byte(tmp_path):
    sweep, exported = tmp_path / "sweep", tmp_path / "exported"
    reproduce(sweep, scale=TINY, only=("table1",), workers=1, frames=False)
    assert main(["report", str(sweep), "--export", str(exported)]) == 0
    summary = (exported / "summary.json").read_bytes()
    metrics = sorted(exported.glob("runs/**/metrics.jsonl"))
    assert len(metrics) == 4 and not list(exported.rglob("checkpoint"))
    if in_git():  # the run files are committed with the report, the lock is not
        as_path = "docs/results/example"
        names = [f"{as_path}/{p.relative_to(exported).as_posix()}" for p in metrics]
        assert ignored(names) == set()
        assert ignored([f"{as_path}/.nnpolicy.lock", "runs/reacher/metrics.jsonl"]) == {
            f"{as_path}/.nnpolicy.lock",
            "runs/reacher/metrics.jsonl",
        }
    clone = clone_of(exported, tmp_path / "clone", "docs/results/example")
    (clone / "summary.json").unlink()
    meta = json.loads((clone / "sweep.json").read_text())
    meta.update(machine="the machine that ran it", versions="the packages it ran with")
    (clone / "sweep.json").write_text(json.dumps(meta))
    assert main(["report", str(clone), "--no-frames"]) == 0
    assert (clone / "summary.json").read_bytes() == summary
    head = (clone / "report.md").read_text().splitlines()[:6]  # where the runs were made
    assert "- Machine: the machine that ran it" in head
    assert "- Versions: the packages it ran with" in head
    assert main(["report", str(exported), "--no-frames"]) == 0  # and in place
    assert (exported / "summary.json").read_bytes() == summary


@pytest.mark.parametrize(
    "name", ["paper", "beyond", "recommended/selection", "recommended/confirmation"]
)
def test_the_committed_reports_rebuild_byte_for_byte(tmp_path, name):
    folder = ROOT / "docs" / "results" / name
    if not (folder / "runs").is_dir():
        pytest.skip(f"docs/results/{name} holds no run files yet")
    committed = (folder / "summary.json").read_bytes()
    clone = clone_of(folder, tmp_path / name, f"docs/results/{name}")
    (clone / "summary.json").unlink()
    assert main(["report", str(clone), "--no-frames"]) == 0
    assert (clone / "summary.json").read_bytes() == committed
    assert (clone / "report.md").read_text() == (folder / "report.md").read_text()


def same_numbers(new, old, where=""):
    """Equal JSON, floats to 1e-9 relative: the exact binomial interval's root finding differs
    in its last digits between SciPy versions."""
    if isinstance(old, dict):
        assert isinstance(new, dict) and new.keys() == old.keys(), where
        for key in old:
            same_numbers(new[key], old[key], f"{where}/{key}")
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), where
        for number, (a, b) in enumerate(zip(new, old, strict=True)):
            same_numbers(a, b, f"{where}[{number}]")
    elif isinstance(old, float):
        assert new == pytest.approx(old, rel=1e-9, abs=1e-12), where
    else:
        assert new == old, where


def test_the_committed_probe_suite_rebuilds_from_its_files(tmp_path):
    from nnpolicy.probe.benchmark_suites import SUITES

    probes = ROOT / "docs" / "results" / "probe"
    clone = clone_of(probes, tmp_path / "probe", "docs/results/probe")
    folders = [task.folder for task in SUITES["benchmarks"]]
    pages = ["suite.md", "suite.json", *(f"{folder}/card.md" for folder in folders)]
    cards = [f"{folder}/card.json" for folder in folders]
    committed = {name: (probes / name).read_bytes() for name in pages + cards}
    for name in pages + cards:
        (clone / name).unlink()
    assert main(["report", str(clone)]) == 0
    for name in pages:  # byte for byte
        assert (clone / name).read_bytes() == committed[name], name
    for name in cards:
        same_numbers(json.loads((clone / name).read_text()), json.loads(committed[name]), name)
    assert not list(clone.rglob("checkpoint"))
