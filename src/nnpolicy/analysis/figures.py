"""The report's figures, drawn from the gathered numbers (``nnpolicy.analysis.records``).

Each function draws one PNG and returns its path; none computes a number the report states.
Matplotlib without pyplot, so no display and no backend are needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from nnpolicy.analysis.beyond_records import Beyond
from nnpolicy.analysis.records import FIG3_LABELS, Fig2, Fig3, Fig4, Sweep
from nnpolicy.experiments.suite import RunRequest

DPI = 110
FIG2_FILE = "fig2_success.png"
FIG3_FILE = "fig3_action_norms.png"
FIG4_FILE = "fig4_threshold.png"
BEYOND_FILE = "beyond.png"
FRAMES_PREFIX = "frames_"
"""Frame strips are ``frames_<task>.png``."""


def draw_fig2(fig2: Fig2, folder: Path) -> Path:
    """Success curves with their bands, one panel per task."""
    columns = min(3, len(fig2.tasks))
    rows_of_plots = math.ceil(len(fig2.tasks) / columns)
    figure = Figure(figsize=(4.2 * columns, 3.2 * rows_of_plots))
    axes = figure.subplots(rows_of_plots, columns, squeeze=False)
    for axis, task in zip(axes.flat, fig2.tasks, strict=False):
        for curve in fig2.curves[task]:
            iterations = np.arange(1, len(curve.mean) + 1)
            axis.plot(iterations, curve.mean, label=curve.variant)
            axis.fill_between(iterations, curve.low, curve.high, alpha=0.2)
        axis.set_title(task.removeprefix("Sparse"))
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        axis.set_xlabel("iteration")
        axis.set_ylabel("evaluation success")
        axis.set_ylim(-0.02, 1.02)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    for axis in list(axes.flat)[len(fig2.tasks) :]:
        axis.axis("off")
    figure.tight_layout()
    path = folder / FIG2_FILE
    figure.savefig(path, dpi=DPI)
    return path


def draw_beyond(result: Beyond, folder: Path) -> Path:
    """Each group's curves (the paper's variant and the others), one panel per group."""
    count = len(result.groups)
    columns = min(3, count)
    rows_of_plots = math.ceil(count / columns)
    figure = Figure(figsize=(4.2 * columns, 3.2 * rows_of_plots))
    axes = figure.subplots(rows_of_plots, columns, squeeze=False)
    for axis, group in zip(axes.flat, result.groups, strict=False):
        for row in group.rows:
            mean, low, high = row.curve
            iterations = np.arange(1, len(mean) + 1)
            label = f"{row.comparison.variant} ({row.comparison.policy_name})"
            axis.plot(iterations, mean, label=label)
            axis.fill_between(iterations, low, high, alpha=0.2)
        axis.set_title(f"{group.task}\n{group.name}", fontsize=8)
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        axis.set_xlabel("iteration")
        axis.set_ylabel(f"evaluation {group.measure}")
        if group.measure == "success":
            axis.set_ylim(-0.02, 1.02)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    for axis in list(axes.flat)[count:]:
        axis.axis("off")
    figure.tight_layout()
    path = folder / BEYOND_FILE
    figure.savefig(path, dpi=DPI)
    return path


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
    figure.tight_layout()
    path = folder / FIG3_FILE
    figure.savefig(path, dpi=DPI)
    return path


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
    figure.tight_layout()
    path = folder / FIG4_FILE
    figure.savefig(path, dpi=DPI)
    return path


def draw_frame_strips(sweep: Sweep, requests: list[RunRequest], folder: Path) -> list[Path]:
    """A strip of frames of evaluation episode 0 of each run's final policy (its checkpoint)."""
    from nnpolicy.analysis.frames import episode_frames, write_strip
    from nnpolicy.experiments.run_folder import CHECKPOINT
    from nnpolicy.policies import NNPolicy

    paths = []
    for request in requests:
        policy = NNPolicy.load(sweep.runs / request.name / CHECKPOINT)
        frames, success = episode_frames(policy, size=160)
        paths.append(
            write_strip(
                frames,
                folder / f"{FRAMES_PREFIX}{request.task}.png",
                f"{request.task} {request.variant} seed 0, evaluation episode 0: "
                f"{'success' if success else 'failure'}",
            )
        )
    return paths
