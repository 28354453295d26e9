"""Figures drawn from the metrics files of run folders (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.run_folder import read_metrics, read_spec


def run_label(folder: Path) -> str:
    """A short legend label: task, policy, seed."""
    spec = read_spec(folder)
    task = spec.env_id.split("/")[-1].removesuffix("-v0")
    return f"{task} {spec.policy.upper()} seed {spec.config.seed}"


PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def plot_success(folders: list[Path], out: Path, title: str | None = None) -> Path:
    """Evaluation success rate against iterations, one line per run folder; writes ``out``."""
    if out.suffix.lower() not in PLOT_SUFFIXES:
        raise NNPolicyError(
            f"--out must end in one of {', '.join(PLOT_SUFFIXES)}, got {out.name!r}"
        )
    figure = Figure(figsize=(6.4, 4.0))
    axes = figure.subplots()
    for folder in folders:
        read_spec(folder)  # a clear error for a folder that is not a run
        rows = read_metrics(folder)
        if not rows:
            raise NNPolicyError(f"{folder} has no finished iteration to plot")
        axes.plot(
            [r["iteration"] for r in rows],
            [r["eval_success_rate"] for r in rows],
            marker="o",
            markersize=3,
            label=run_label(folder),
        )
    axes.set_xlabel("iteration (training episodes, then evaluation episodes)")
    axes.set_ylabel("evaluation success rate")
    axes.set_ylim(-0.02, 1.02)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    if title:
        axes.set_title(title)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120)
    return out
