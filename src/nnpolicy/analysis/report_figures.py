"""The report's figures, drawn from the gathered numbers (``nnpolicy.analysis.records``).

Each function draws one PNG and returns its path; none computes a number the report states.
Matplotlib without pyplot, so no display and no backend are needed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from nnpolicy.analysis.beyond_records import Beyond
from nnpolicy.analysis.records import FIG3_LABELS, Fig2, Fig3, Fig4
from nnpolicy.experiments.paper_runs import RunRequest

DPI = 110
FIG2_FILE = "fig2_success.png"
FIG3_FILE = "fig3_action_norms.png"
FIG4_FILE = "fig4_threshold.png"
BEYOND_FILE = "beyond.png"
FRAMES_PREFIX = "frames_"
"""Frame strips are ``frames_<task>.png``."""


def _panels(count: int) -> tuple[Figure, list[Axes]]:
    """A figure of ``count`` panels, three to a row, the unused ones blank."""
    columns = min(3, count)
    rows_of_plots = math.ceil(count / columns)
    figure = Figure(figsize=(4.2 * columns, 3.2 * rows_of_plots))
    axes = list(figure.subplots(rows_of_plots, columns, squeeze=False).flat)
    for axis in axes[count:]:
        axis.axis("off")
    return figure, axes[:count]


def _band(axis: Axes, mean: np.ndarray, low: np.ndarray, high: np.ndarray, label: str) -> None:
    """A curve over iterations with its band."""
    iterations = np.arange(1, len(mean) + 1)
    axis.plot(iterations, mean, label=label)
    axis.fill_between(iterations, low, high, alpha=0.2)


def _per_iteration(axis: Axes, ylabel: str, success: bool) -> None:
    """Axes of a curve over iterations (success from 0 to 1)."""
    axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    axis.set_xlabel("iteration")
    axis.set_ylabel(ylabel)
    if success:
        axis.set_ylim(-0.02, 1.02)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)


def _save(figure: Figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=DPI)
    return path


def draw_fig2(fig2: Fig2, folder: Path) -> Path:
    """Success curves with their bands, one panel per task."""
    figure, axes = _panels(len(fig2.tasks))
    for axis, task in zip(axes, fig2.tasks, strict=True):
        for curve in fig2.curves[task]:
            _band(axis, curve.mean, curve.low, curve.high, curve.variant)
        axis.set_title(task.removeprefix("Sparse"))
        _per_iteration(axis, "evaluation success", success=True)
    return _save(figure, folder / FIG2_FILE)


def draw_beyond(result: Beyond, folder: Path) -> Path:
    """Each group's curves (the paper's variant and the others), one panel per group."""
    figure, axes = _panels(len(result.groups))
    for axis, group in zip(axes, result.groups, strict=True):
        for row in group.rows:
            _band(axis, *row.curve, f"{row.comparison.variant} ({row.comparison.policy_name})")
        axis.set_title(f"{group.task}\n{group.name}", fontsize=8)
        _per_iteration(axis, f"evaluation {group.measure}", success=group.measure == "success")
    return _save(figure, folder / BEYOND_FILE)


def draw_fig3(fig3: Fig3, folder: Path) -> Path:
    """Action norms as bars, each task's scaled so that its largest is 1 (as the paper)."""
    tasks, norms = fig3.tasks, fig3.norms
    figure = Figure(figsize=(1.6 * len(tasks) + 2, 3.4))
    axis = figure.subplots()
    width = 0.2
    for offset, label in enumerate(FIG3_LABELS):
        heights, errors = [], []
        for task in tasks:
            top = max(r.mean for r in norms[task].values())
            bar = norms[task].get(label)
            heights.append(bar.mean / top if bar else 0.0)
            errors.append(
                [(bar.mean - bar.ci_low) / top, (bar.ci_high - bar.mean) / top] if bar else [0, 0]
            )
        axis.bar(
            np.arange(len(tasks)) + (offset - 1.5) * width,
            heights,
            width,
            yerr=np.array(errors).T,
            label=label,
            capsize=2,
        )
    axis.set_xticks(np.arange(len(tasks)), tasks, fontsize=8)
    axis.set_ylabel("action norm / task's largest")
    axis.legend(fontsize=7)
    return _save(figure, folder / FIG3_FILE)


def draw_fig4(fig4: Fig4, folder: Path) -> Path:
    """Final return against tau, one panel per dense task, with the paper's best as a line."""
    figure = Figure(figsize=(4.4 * len(fig4.curves), 3.2))
    axes = figure.subplots(1, len(fig4.curves), squeeze=False)
    for axis, curve in zip(axes.flat, fig4.curves, strict=True):
        points = curve.points
        axis.errorbar(
            [p.tau for p in points],
            [p.record.mean for p in points],
            yerr=[
                [p.record.mean - p.record.ci_low for p in points],
                [p.record.ci_high - p.record.mean for p in points],
            ],
            marker="o",
            capsize=3,
            label="NN-1",
        )
        if curve.paper is not None:
            axis.axhline(curve.paper[0], linestyle=":", color="grey", label="paper's best NN-1")
        axis.set_title(curve.task)
        axis.set_xlabel("threshold tau")
        axis.set_ylabel("final average return")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    return _save(figure, folder / FIG4_FILE)


def draw_frame_strips(
    films: Iterable[tuple[RunRequest, Sequence[np.ndarray] | None, bool]], folder: Path
) -> list[Path]:
    """A strip of the frames of each run's filmed episode (``nnpolicy.experiments.filming.
    film_final_policies``: the request, the frames and the episode's success).

    A run filmed without frames (an exported run has no checkpoint) keeps its strip, if the
    export copied one, as it was.
    """
    from nnpolicy.analysis.frames import write_strip

    paths = []
    for request, frames, success in films:
        strip = folder / f"{FRAMES_PREFIX}{request.task}.png"
        if frames is None:
            if strip.is_file():
                paths.append(strip)
            continue
        paths.append(
            write_strip(
                list(frames),
                strip,
                f"{request.task} {request.variant} seed 0, evaluation episode 0: "
                f"{'success' if success else 'failure'}",
            )
        )
    return paths
