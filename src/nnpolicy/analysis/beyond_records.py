"""The numbers of the report's beyond section, gathered from the run folders (pure).

Each group (what is compared, on one task) sets every setting beside the paper's variant on the
same seeds: final value (success or return, the mean of the last iterations), the paired
difference from the paper's, and what it costs: the iteration of the first stored episode, the
training environment steps and the wall-clock time of a run, the action norm.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from nnpolicy.analysis import aggregates
from nnpolicy.analysis.aggregates import Estimate
from nnpolicy.analysis.records import Record, Sweep
from nnpolicy.analysis.stats import NORM, RATE, curve_band, final_value, mean_ci
from nnpolicy.experiments.beyond import MEASURES, PAPER, Comparison, comparison_of, listed_order
from nnpolicy.experiments.paper_runs import RunRequest


@dataclass
class Row:
    """One setting of a group, over the seeds it finished."""

    comparison: Comparison
    final: Record
    finals: list[float]
    """Each seed's final value, in seed order."""
    difference: Record | None
    """Per-seed final minus the paper variant's on the same seed (None for the paper's)."""
    first_stored: list[float]
    """Per seed, the first iteration that ended with an episode stored (NaN: never)."""
    train_steps: float
    """Training environment steps of a run, mean over seeds."""
    wall_s: float
    """Wall-clock seconds of a run (its iterations' own clocks), mean over seeds."""
    action_norm: Record
    curve: tuple[np.ndarray, np.ndarray, np.ndarray]
    """Per iteration: mean over seeds and its 95% band."""
    sticky: dict[float, Record]
    """Success of the final policies under each sticky-action chance the setting asked for."""


@dataclass
class Group:
    """One question on one task: the paper's variant first, then the others in listed order."""

    name: str
    task: str
    measure: str
    rows: list[Row]


@dataclass
class Pooled:
    """One setting against the paper's variant across the tasks of its question that both ran
    (success only), as rliable computes it.
    """

    setting: str
    tasks: list[str]
    runs: int
    iqm: Estimate
    paper_iqm: Estimate
    improvement: Estimate
    """The probability that a run of the setting ends above one of the paper's variant."""


@dataclass
class Beyond:
    """The beyond section's groups, and their records for ``summary.json``."""

    groups: list[Group]
    records: list[Record]
    pooled: dict[str, list[Pooled]] = field(default_factory=dict)
    """Per question asked on two tasks or more, each setting across those tasks."""


def _by_setting(sweep: Sweep) -> dict[tuple[str, str], list[tuple[Comparison, RunRequest]]]:
    found: dict[tuple[str, str], list[tuple[Comparison, RunRequest]]] = {}
    for request in sweep.of("beyond"):
        comparison = comparison_of(request.name)
        if comparison is None or not sweep.finished(request):
            continue
        found.setdefault((comparison.group, comparison.task), []).append((comparison, request))
    return found


def beyond(sweep: Sweep) -> Beyond | None:
    """Every group with its paper variant finished; None when the sweep ran none."""
    groups, records = [], []
    for (name, task), runs in _by_setting(sweep).items():
        settings: dict[str, tuple[Comparison, list[RunRequest]]] = {}
        for comparison, request in runs:
            settings.setdefault(comparison.variant, (comparison, []))[1].append(request)
        if PAPER not in settings:
            continue
        paper_comparison = settings[PAPER][0]
        column = MEASURES[paper_comparison.measure]
        ordered = [PAPER, *(variant for variant in settings if variant != PAPER)]
        rows = []
        paper_finals: dict[int, float] = {}
        for variant in ordered:  # the paper's first: the others are paired with its finals
            comparison, requests = settings[variant]
            requests = sorted(requests, key=lambda r: r.seed)
            metrics = [sweep.metrics(r) for r in requests]
            finals = {
                r.seed: final_value(m, column) for r, m in zip(requests, metrics, strict=True)
            }
            if variant == PAPER:
                paper_finals = finals
            setting = f"{name}: {variant}"
            final = _record(
                task,
                variant,
                setting,
                f"final {paper_comparison.measure}",
                finals.values(),
                RATE if column == "eval_success_rate" else None,
            )
            difference = None
            common = sorted(set(finals) & set(paper_finals))
            if variant != PAPER and common:
                difference = _record(
                    task,
                    variant,
                    setting,
                    f"final {paper_comparison.measure} minus the paper's",
                    [finals[seed] - paper_finals[seed] for seed in common],
                )
            norms = [final_value(rows, "action_norm_mean") for rows in metrics]
            rows.append(
                Row(
                    comparison=comparison,
                    final=final,
                    finals=list(finals.values()),
                    difference=difference,
                    first_stored=[_first_stored(rows) for rows in metrics],
                    train_steps=float(np.mean([rows[-1]["env_steps"] for rows in metrics])),
                    wall_s=float(np.mean([sum(r["wall_time_s"] for r in m) for m in metrics])),
                    action_norm=_record(task, variant, setting, "action norm", norms, NORM),
                    curve=curve_band(
                        [[row[column] for row in rows] for rows in metrics],
                        bounds=RATE if column == "eval_success_rate" else None,
                    ),
                    sticky=_sticky(sweep, requests, task, variant, setting),
                )
            )
            records += [final, *([difference] if difference else []), rows[-1].action_norm]
            records += list(rows[-1].sticky.values())
        groups.append(Group(name, task, paper_comparison.measure, rows))
    if not groups:
        return None
    groups.sort(key=lambda g: listed_order(g.name, g.task))
    result = Beyond(groups, records)
    result.pooled = pool(groups)
    for question, pooled in result.pooled.items():
        for one in pooled:
            label = f"{len(one.tasks)} tasks: {', '.join(one.tasks)}"
            for metric, estimate in (
                ("iqm_final_success", one.iqm),
                ("paper_iqm_final_success", one.paper_iqm),
                ("probability_of_improvement", one.improvement),
            ):
                value = (estimate.value, estimate.low, estimate.high)
                records.append(
                    Record("beyond-across", label, one.setting, question, metric, *value, one.runs)
                )
    return result


def pool(groups: list[Group]) -> dict[str, list[Pooled]]:
    """Each setting of a question against its paper variant, on the success tasks both ran."""
    by_question: dict[str, dict[str, dict[str, list[float]]]] = {}
    for group in groups:
        if group.measure != "success":
            continue
        for row in group.rows:
            label = f"{row.comparison.variant} ({row.comparison.policy_name})"
            if row.comparison.variant == PAPER:
                label = PAPER
            by_question.setdefault(group.name, {}).setdefault(label, {})[group.task] = row.finals
    pooled: dict[str, list[Pooled]] = {}
    paper_iqms: dict[tuple[tuple[str, ...], int], Estimate] = {}
    for name, settings in by_question.items():
        paper = settings.get(PAPER, {})
        for setting, finals in settings.items():
            tasks = [task for task in finals if task in paper]
            if setting == PAPER or len(tasks) < 2:
                continue
            runs = min(len(values) for t in tasks for values in (finals[t], paper[t]))
            mine = np.array([finals[t][:runs] for t in tasks]).T
            theirs = np.array([paper[t][:runs] for t in tasks]).T
            key = (tuple(tasks), runs)
            if key not in paper_iqms:
                paper_iqms[key] = aggregates.iqm({PAPER: theirs})[PAPER]
            better = aggregates.improvement({setting: (mine, theirs)})[setting]
            iqm = aggregates.iqm({setting: mine})[setting]
            pooled.setdefault(name, []).append(
                Pooled(setting, tasks, runs, iqm, paper_iqms[key], better)
            )
    return pooled


def _sticky(
    sweep: Sweep, requests: list[RunRequest], task: str, variant: str, setting: str
) -> dict[float, Record]:
    """Per sticky chance, the final policies' success over the seeds that evaluated it."""
    evaluations = [rates for r in requests if (rates := sweep.sticky_rates(r)) is not None]
    levels = sorted({level for e in evaluations for level in e})
    return {
        level: _record(
            task,
            variant,
            setting,
            f"success at sticky {level:g}",
            [e[level] for e in evaluations],
            RATE,
        )
        for level in levels
        if all(level in e for e in evaluations)
    }


def _first_stored(rows: list[dict[str, float]]) -> float:
    for row in rows:
        if row["buffer_episodes"] > 0:
            return float(row["iteration"])
    return float("nan")


def _record(
    task: str,
    variant: str,
    setting: str,
    metric: str,
    values: Iterable[float],
    bounds: tuple[float, float] | None = None,
) -> Record:
    numbers = [float(v) for v in values]
    mean, low, high = mean_ci(numbers, bounds=bounds)
    return Record("beyond", task, variant, setting, metric, mean, low, high, len(numbers))
