"""Methods compared across tasks, as rliable does: the numbers, their table and their figure.

A report hands ``across_tasks`` each method's per-seed final success on each task (and,
for sample efficiency, each run's success curve); it returns rliable's interquartile mean with
its stratified-bootstrap interval per method, the probability of improvement for the pairs it
names, performance profiles and sample-efficiency curves (``nnpolicy.analysis.aggregates``),
with the ``Record`` rows that go into the report's ``summary.json``. Only the tasks every
method ran are used, and on each task the same number of runs (the first seeds), since the
stratified bootstrap resamples a runs x tasks matrix.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from nnpolicy.analysis import aggregates
from nnpolicy.analysis.aggregates import Estimate
from nnpolicy.analysis.records import Record
from nnpolicy.analysis.stats import interval_text

TAUS = np.linspace(0.0, 1.0, 21)
"""Success levels at which a performance profile counts the runs above."""
FRACTIONS = np.linspace(0.1, 1.0, 10)
"""Fractions of each task's iterations at which sample efficiency is read."""

Finals = Mapping[str, Mapping[str, Sequence[float]]]
"""Method, then task, to its per-seed final success (seed order)."""
Curves = Mapping[str, Mapping[str, Sequence[Sequence[float]]]]
"""Method, then task, to its per-seed success curves (seed order)."""


@dataclass
class Across:
    """What a report shows of its methods across tasks."""

    tasks: list[str]
    runs: int
    """Runs per task in every method's matrix."""
    iqm: dict[str, Estimate]
    improvement: dict[tuple[str, str], Estimate]
    profiles: dict[str, tuple[np.ndarray, ...]]
    curves: dict[str, tuple[np.ndarray, ...]]
    records: list[Record] = field(default_factory=list)


def across_tasks(
    finals: Finals,
    pairs: Sequence[tuple[str, str]],
    experiment: str,
    curves: Curves | None = None,
) -> Across | None:
    """The across-task comparison of the methods in ``finals``; None when fewer than two
    tasks are common to all of them.
    """
    methods = list(finals)
    tasks = (
        [t for t in finals[methods[0]] if all(t in finals[m] for m in methods)] if methods else []
    )
    if len(tasks) < 2:
        return None
    runs = min(len(finals[m][t]) for m in methods for t in tasks)
    if runs < 2:
        return None
    matrices = {m: np.array([list(finals[m][t])[:runs] for t in tasks]).T for m in methods}
    iqm = aggregates.iqm(matrices)
    improvement = aggregates.improvement(
        {f"{x} over {y}": (matrices[x], matrices[y]) for x, y in pairs}
    )
    result = Across(
        tasks,
        runs,
        iqm,
        {(x, y): improvement[f"{x} over {y}"] for x, y in pairs},
        aggregates.profiles(matrices, TAUS),
        {},
    )
    label = f"{len(tasks)} tasks"
    setting = f"{runs} runs x {len(tasks)} tasks"
    for method, estimate in iqm.items():
        result.records.append(
            Record(experiment, label, method, setting, "iqm_final_success", *_three(estimate), runs)
        )
    for (x, y), estimate in result.improvement.items():
        result.records.append(
            Record(
                experiment,
                label,
                f"{x} over {y}",
                setting,
                "probability_of_improvement",
                *_three(estimate),
                runs,
            )
        )
    if curves is not None and all(m in curves for m in methods):
        points = {
            m: np.array(
                [
                    [aggregates.points_of(curve, FRACTIONS) for curve in list(curves[m][t])[:runs]]
                    for t in tasks
                ]
            ).transpose(1, 0, 2)
            for m in methods
        }
        result.curves = aggregates.iqm_curves(points)
        for method, (value, low, high) in result.curves.items():
            for fraction, v, lo, hi in zip(FRACTIONS, value, low, high, strict=True):
                result.records.append(
                    Record(
                        experiment,
                        label,
                        method,
                        f"{fraction:.0%} of each task's iterations",
                        "iqm_success",
                        float(v),
                        float(lo),
                        float(hi),
                        runs,
                    )
                )
    return result


def _three(estimate: Estimate) -> tuple[float, float, float]:
    return estimate.value, estimate.low, estimate.high


def across_section(
    across: Across, labels: Mapping[str, str], image: str | None, title: str = "### Across tasks"
) -> str:
    """The table of interquartile means and probabilities of improvement, with their figure."""
    lines = [
        f"{title}\n",
        f"On the {len(across.tasks)} tasks every method ran ({', '.join(across.tasks)}), "
        f"{across.runs} runs each, as `rliable` computes it: the *interquartile mean* (IQM) of "
        "the final success of all runs and tasks, the mean of their middle half, and the "
        "*probability of improvement*, the chance that a run of the first method ends above a "
        "run of the second on the same task (ties count half), averaged over the tasks; both "
        "with 95% stratified-bootstrap intervals (seeds resampled within each task, 2,000 "
        "resamples).\n",
        "| method | IQM of final success |",
        "|---|---|",
    ]
    lines += [
        f"| {labels.get(m, m)} | {interval_text(*_three(e))} |" for m, e in across.iqm.items()
    ]
    if across.improvement:
        lines += ["", "| comparison | probability of improvement |", "|---|---|"]
        lines += [
            f"| {labels.get(x, x)} over {labels.get(y, y)} | {interval_text(*_three(e))} |"
            for (x, y), e in across.improvement.items()
        ]
    if image is not None:
        what = "the share of runs whose final success exceeds each level (left)"
        if across.curves:
            what += (
                " and the IQM of evaluation success at each tenth of every task's iterations "
                "(right)"
            )
        lines += [
            "",
            f"Performance profiles: {what}, with their intervals.",
            "",
            f"![Across tasks]({image})",
        ]
    return "\n".join(lines) + "\n"


def draw_across(across: Across, labels: Mapping[str, str], path: Path) -> Path:
    """Performance profiles and, where measured, sample-efficiency curves, side by side."""
    panels = 2 if across.curves else 1
    figure = Figure(figsize=(4.6 * panels, 3.4))
    axes = list(np.atleast_1d(figure.subplots(1, panels)))
    for method, (share, low, high) in across.profiles.items():
        axes[0].plot(TAUS, share, label=labels.get(method, method))
        axes[0].fill_between(TAUS, low, high, alpha=0.2)
    axes[0].set_xlabel("final success level")
    axes[0].set_ylabel("share of runs above it")
    for method, (value, low, high) in across.curves.items():
        axes[1].plot(FRACTIONS, value, label=labels.get(method, method))
        axes[1].fill_between(FRACTIONS, low, high, alpha=0.2)
    if across.curves:
        axes[1].set_xlabel("fraction of the task's iterations")
        axes[1].set_ylabel("IQM of evaluation success")
    for axis in axes:
        axis.set_ylim(-0.02, 1.02)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    return path
