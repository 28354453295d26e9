"""The numbers of the reproduction report, gathered from a sweep's files.

Pure functions of the run files (``plan.json``, each run's ``metrics.jsonl``, ``sticky.json``
and ``result.json``): nothing here draws or writes. Each experiment's function returns what its
figure and its table show, with the ``Record`` rows that ``summary.json`` holds, in the order
it holds them. Nothing is typed in but the paper's own values (``paper_values``).
"""

from __future__ import annotations

import functools
import json
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nnpolicy.analysis import paper_values
from nnpolicy.analysis.stats import (
    FINAL_ITERATIONS,
    FLAT_WINDOW,
    NORM,
    RATE,
    curve_band,
    final_value,
    first_iteration_reaching,
    flatness,
    gain_bounds,
    is_flat,
    mean_ci,
    median_ci,
)
from nnpolicy.experiments.backends import STICKY_FILE, is_done
from nnpolicy.experiments.paper_runs import FIG2_TASKS, STICKY_LEVELS, RunRequest
from nnpolicy.experiments.parametric import read_result
from nnpolicy.experiments.run_folder import read_metrics
from nnpolicy.experiments.thresholds import read_returns

REACH_LEVELS = (0.5, 0.9)
"""Success levels whose first iteration Fig. 2's table reports."""
FIG3_LABELS = ("NN1", "NN2", "PPO, penalty", "PPO, no penalty")
"""Fig. 3's bars, in their order."""
PPO_LABELS = {"ppo-penalty": "PPO, penalty", "ppo-no-penalty": "PPO, no penalty"}
ORDER = tuple(task.removeprefix("Sparse") for task in FIG2_TASKS)
"""The paper's order of the tasks (the registry's, as the suite runs them)."""


def task_order(task: str) -> int:
    """A task's place in the paper's order (Sparse and Dense variants together; others last)."""
    name = task.removeprefix("Sparse").removeprefix("Dense")
    return ORDER.index(name) if name in ORDER else len(ORDER)


@dataclass
class Record:
    """One number of the report, as ``summary.json`` holds it."""

    experiment: str
    task: str
    variant: str
    setting: str
    metric: str
    mean: float
    """The number: the mean over seeds, or the median where ``metric`` begins ``median_``
    (iterations to a level, over the seeds that reached it, as the report gives it)."""
    ci_low: float
    ci_high: float
    """The 95% interval of that statistic: Student t for a mean (``stats.mean_ci``), order
    statistics for a median; the 90% t-interval for the bounds on a gain."""
    seeds: int
    paper_value: float | None = None
    paper_note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, with NaN as null."""

        def clean(value: Any) -> Any:
            return None if isinstance(value, float) and math.isnan(value) else value

        return {key: clean(value) for key, value in self.__dict__.items()}


class Sweep:
    """A sweep's requests and the plain files of its runs (checkpoints are not needed)."""

    def __init__(self, root: Path, requests: Sequence[RunRequest]):
        self.root = root
        self.runs = root / "runs"
        self.requests = list(requests)

    @functools.cached_property
    def explored(self) -> dict[str, list[float]]:
        """The exploring returns the sweep measured per dense task (none: empty), read once."""
        return read_returns(self.root) or {}

    def finished(self, request: RunRequest) -> bool:
        """Whether the run's plain files show it finished."""
        return is_done(request, self.runs / request.name, checkpoint=False)

    def metrics(self, request: RunRequest) -> list[dict[str, float]]:
        """The run's metrics rows."""
        return read_metrics(self.runs / request.name)

    def sticky_rates(self, request: RunRequest) -> dict[float, float] | None:
        """The final policy's success per sticky-action chance (``sticky.json``), if evaluated."""
        path = self.runs / request.name / STICKY_FILE
        if not request.sticky or not path.is_file():
            return None
        return {e["sticky"]: e["success_rate"] for e in json.loads(path.read_text())}

    def of(self, experiment: str) -> list[RunRequest]:
        """The requests of one experiment, finished or not."""
        return [r for r in self.requests if r.experiment == experiment]

    def groups(self, experiment: str) -> dict[tuple[str, str], list[RunRequest]]:
        """The finished runs of one experiment by (task, variant), in the plan's order.

        Only finished runs: a report made while a sweep runs shows fewer seeds, not half-done
        curves.
        """
        groups: dict[tuple[str, str], list[RunRequest]] = defaultdict(list)
        for request in self.of(experiment):
            if self.finished(request):
                groups[(request.task, request.variant)].append(request)
        return dict(groups)

    def metrics_of(self, requests: list[RunRequest]) -> list[list[dict[str, float]]]:
        """The metrics of ``requests``, leaving out runs with no row."""
        return [m for m in (self.metrics(r) for r in requests) if m]


# ----- Fig. 2 --------------------------------------------------------------------------------
@dataclass
class Curve:
    """One variant's success curve on one task, over its seeds."""

    task: str
    variant: str
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    """The 95% t-interval band, per iteration."""
    final: Record
    """Final success: the mean of each run's last ``FINAL_ITERATIONS`` iterations."""
    runs: int
    reached: dict[float, list[float]]
    """For each of ``REACH_LEVELS``, the first iteration of each seed that reached it."""
    gain: Record | None = None
    """The gain of the last ``FLAT_WINDOW`` iterations over those before (None if shorter)."""
    gain_bounds: Record | None = None
    """The same gain with its 90% interval: the bounds the equivalence test reads."""

    @property
    def flat(self) -> bool | None:
        """Whether the curve is shown flat (``stats.is_flat``); None when too short to say."""
        if self.gain_bounds is None:
            return None
        return is_flat(self.gain_bounds.ci_low, self.gain_bounds.ci_high)


@dataclass
class Fig2:
    """Success against iterations: each task's curves, variants in name order."""

    tasks: list[str]
    curves: dict[str, list[Curve]]
    records: list[Record] = field(default_factory=list)


def fig2(sweep: Sweep) -> Fig2 | None:
    """Fig. 2's curves, final success and iterations to 50% and 90%; None without runs."""
    groups = sweep.groups("fig2")
    if not groups:
        return None
    tasks = sorted({task for task, _ in groups}, key=task_order)
    result = Fig2(tasks, {task: [] for task in tasks})
    for task in tasks:
        for (group_task, variant), requests in sorted(groups.items()):
            if group_task != task:
                continue
            runs = sweep.metrics_of(requests)
            if not runs:
                continue
            mean, low, high = curve_band(
                [[row["eval_success_rate"] for row in m] for m in runs], bounds=RATE
            )
            paper = paper_values.FIG2_FINAL_SUCCESS.get((task, variant))
            final = Record(
                "fig2",
                task,
                variant,
                f"last {FINAL_ITERATIONS} iterations",
                "final_eval_success_rate",
                *mean_ci([final_value(m, "eval_success_rate") for m in runs], bounds=RATE),
                len(runs),
                paper[0] if paper else None,
                paper[1] if paper else "",
            )
            result.records.append(final)
            reached: dict[float, list[float]] = {}
            for level in REACH_LEVELS:
                firsts = [first_iteration_reaching(m, level) for m in runs]
                reached[level] = [f for f in firsts if not math.isnan(f)]
                if reached[level]:
                    result.records.append(
                        Record(
                            "fig2",
                            task,
                            variant,
                            f"seeds reaching {level:.0%}: {len(reached[level])}",
                            f"median_iterations_to_{int(level * 100)}",
                            *median_ci(reached[level]),
                            len(reached[level]),
                        )
                    )
            gains = [flatness([row["eval_success_rate"] for row in m]) for m in runs]
            gain = bounds = None
            if not np.isnan(gains).any():
                setting = f"last {FLAT_WINDOW} iterations minus the {FLAT_WINDOW} before"
                gain = Record(
                    "fig2",
                    task,
                    variant,
                    setting,
                    "gain_last_iterations",
                    *mean_ci(gains),
                    len(runs),
                )
                bounds = Record(
                    "fig2",
                    task,
                    variant,
                    setting,
                    "gain_last_iterations_90",
                    gain.mean,
                    *gain_bounds(gains),
                    len(runs),
                )
                result.records += [gain, bounds]
            result.curves[task].append(
                Curve(task, variant, mean, low, high, final, len(runs), reached, gain, bounds)
            )
    return result


def fig2_runs(
    sweep: Sweep, variants: Sequence[str]
) -> tuple[dict[str, dict[str, list[float]]], dict[str, dict[str, list[list[float]]]]]:
    """Per variant, then task (the paper's order), each seed's final success and its success
    curve, in seed order: what ``across_tasks`` compares.
    """
    finals: dict[str, dict[str, list[float]]] = {v: {} for v in variants}
    curves: dict[str, dict[str, list[list[float]]]] = {v: {} for v in variants}
    groups = sweep.groups("fig2")
    for (task, variant), requests in sorted(groups.items(), key=lambda g: task_order(g[0][0])):
        if variant not in finals:
            continue
        runs = sweep.metrics_of(sorted(requests, key=lambda r: r.seed))
        if runs:
            name = task.removeprefix("Sparse")
            finals[variant][name] = [final_value(m, "eval_success_rate") for m in runs]
            curves[variant][name] = [[row["eval_success_rate"] for row in m] for m in runs]
    return finals, curves


# ----- Fig. 3 --------------------------------------------------------------------------------
@dataclass
class Fig3:
    """Action norms of the final NN policies and of PPO, per task (short names)."""

    tasks: list[str]
    norms: dict[str, dict[str, Record]]
    """Task, then bar label (``FIG3_LABELS``), to its record."""
    sparse_success: dict[str, Record]
    """Task to PPO's success on the sparse reward."""
    records: list[Record] = field(default_factory=list)
    returns: dict[str, dict[str, Record]] = field(default_factory=dict)
    """Task, then ``PPO, penalty``, ``PPO, no penalty`` or ``random``, to the dense return: PPO's
    final policy's on the reward it was trained on, uniform random actions' on the full one."""


def fig3(sweep: Sweep) -> Fig3 | None:
    """Fig. 3's numbers; None when the sweep has no Fig. 3 run. No bars without norms."""
    if not sweep.of("fig3"):
        return None
    result = Fig3([], defaultdict(dict), {})
    for (task, variant), requests in sweep.groups("fig2").items():
        if variant not in ("nn1", "nn2"):
            continue
        runs = sweep.metrics_of(requests)
        if runs:
            record = Record(
                "fig3",
                task,
                variant,
                "final policy",
                "action_norm_mean",
                *mean_ci([final_value(m, "action_norm_mean") for m in runs], bounds=NORM),
                len(runs),
            )
            result.records.append(record)
            result.norms[task.removeprefix("Sparse")][variant.upper()] = record
    for (task, variant), requests in sweep.groups("fig3").items():
        results = [r for r in (read_result(sweep.runs / q.name) for q in requests) if r]
        if not results:
            continue
        metric = "success_rate" if variant == "ppo-sparse" else "action_norm_mean"
        record = Record(
            "fig3",
            task,
            variant,
            f"{results[0]['steps']} steps",
            metric,
            *mean_ci([r[metric] for r in results], bounds=_bounds_of(metric)),
            len(results),
        )
        result.records.append(record)
        if variant == "ppo-sparse":
            result.sparse_success[task] = record
            continue
        result.norms[task][PPO_LABELS[variant]] = record
        dense = Record(
            "fig3",
            task,
            variant,
            f"{results[0]['steps']} steps",
            "dense_return",
            *mean_ci([r["return_mean"] for r in results]),
            len(results),
        )
        result.records.append(dense)
        result.returns.setdefault(task, {})[PPO_LABELS[variant]] = dense
    explored = sweep.explored
    for task in list(result.returns):
        values = explored.get(f"Dense{task}")
        if values:
            random = Record(
                "fig3",
                task,
                "uniform random",
                f"{len(values)} episodes (interval over episodes)",
                "dense_return",
                *mean_ci(values),
                1,
            )
            result.records.append(random)
            result.returns[task]["random"] = random
    result.norms = dict(result.norms)
    result.tasks = sorted(result.norms, key=lambda t: task_order("Sparse" + t))
    return result


def _bounds_of(metric: str) -> tuple[float, float]:
    return RATE if metric == "success_rate" else NORM


# ----- Fig. 4 --------------------------------------------------------------------------------
@dataclass
class ThresholdPoint:
    """NN-1's final return at one threshold tau, over seeds."""

    tau: float
    record: Record
    buffer_episodes: float
    """The mean over seeds of the final buffer's episodes."""
    exploring_share: float | None = None
    """The share of the sweep's measured exploring episodes whose return reaches tau."""


@dataclass
class ThresholdCurve:
    """One dense task's points, by increasing tau, and the best of them."""

    task: str
    points: list[ThresholdPoint]
    best: Record | None
    """The record of the point with the highest mean (one of ``points``)."""
    paper: tuple[float, str] | None


@dataclass
class Fig4:
    """NN-1's final return against the threshold, per dense task (name order)."""

    curves: list[ThresholdCurve]
    records: list[Record] = field(default_factory=list)
    explored: dict[str, list[float]] = field(default_factory=dict)
    """Each task's measured exploring returns (``experiments.thresholds``), where measured."""


def fig4(sweep: Sweep) -> Fig4 | None:
    """Fig. 4's points and, where the paper gives one, the best tau beside its value."""
    groups = sweep.groups("fig4")
    if not groups:
        return None
    explored = sweep.explored
    result = Fig4([])
    for task in sorted({task for task, _ in groups}):
        values = explored.get(task)
        if values:
            result.explored[task] = values
        points = []
        for (group_task, variant), requests in groups.items():
            if group_task != task:
                continue
            runs = sweep.metrics_of(requests)
            if not runs:
                continue
            tau = requests[0].config.threshold
            record = Record(
                "fig4",
                task,
                variant,
                f"tau={tau:g}",
                "final_eval_return_mean",
                *mean_ci([final_value(m, "eval_return_mean") for m in runs]),
                len(runs),
            )
            result.records.append(record)
            buffer = float(np.mean([m[-1]["buffer_episodes"] for m in runs]))
            share = float(np.mean(np.asarray(values) >= tau)) if values else None
            points.append(ThresholdPoint(tau, record, buffer, share))
        points.sort(key=lambda p: p.tau)
        best = max(points, key=lambda p: p.record.mean).record if points else None
        paper = paper_values.FIG4_BEST_RETURN.get(task)
        if best is not None and paper is not None:
            result.records.append(
                Record(
                    "fig4",
                    task,
                    best.variant,
                    "best tau",
                    "best_final_eval_return_mean",
                    best.mean,
                    best.ci_low,
                    best.ci_high,
                    best.seeds,
                    paper[0],
                    paper[1],
                )
            )
        result.curves.append(ThresholdCurve(task, points, best, paper))
    return result


# ----- Table 1 -------------------------------------------------------------------------------
@dataclass
class Table1:
    """Success of the clean Sparse Reacher policies under sticky actions, per policy."""

    rows: list[tuple[str, list[Record]]]
    """(variant, one record per ``STICKY_LEVELS``)."""
    records: list[Record] = field(default_factory=list)


def table1(sweep: Sweep) -> Table1 | None:
    """Table 1 from the runs' ``sticky.json``; None when no run has one."""
    result = Table1([])
    for variant in ("nn1", "nn2"):
        evaluations = [
            rates
            for request in sweep.of("fig2")
            if request.variant == variant and (rates := sweep.sticky_rates(request)) is not None
        ]
        if not evaluations:
            continue
        cells = [
            Record(
                "table1",
                "SparseReacher",
                variant,
                f"sticky={level:g}",
                "success_rate",
                *mean_ci([e[level] for e in evaluations], bounds=RATE),
                len(evaluations),
                paper_values.TABLE1_STICKY[(variant, level)],
                "Table 1",
            )
            for level in STICKY_LEVELS
        ]
        result.records.extend(cells)
        result.rows.append((variant, cells))
    return result if result.rows else None


# ----- the policies filmed -------------------------------------------------------------------
def best_final_policies(sweep: Sweep) -> list[RunRequest]:
    """Per Fig. 2 task, in the paper's order, the finished seed-0 run of highest final success."""
    best: dict[str, tuple[float, RunRequest]] = {}
    for request in sweep.of("fig2"):
        if request.seed != 0 or not sweep.finished(request):
            continue
        score = final_value(sweep.metrics(request), "eval_success_rate")
        if request.task not in best or score > best[request.task][0]:
            best[request.task] = (score, request)
    return [best[task][1] for task in sorted(best, key=task_order)]


# ----- time ----------------------------------------------------------------------------------
def run_clocks(sweep: Sweep) -> dict[tuple[str, str, str], float]:
    """Seconds per (experiment, task, variant), summed over its finished runs' own clocks.

    An NN run's clock is the sum of its iterations' ``wall_time_s``, a PPO run's its training
    time; sticky-action and search-check evaluations are not timed. Plan order.
    """
    seconds: dict[tuple[str, str, str], float] = {}
    for request in sweep.requests:
        if not sweep.finished(request):
            continue
        if request.policy == "ppo":
            result = read_result(sweep.runs / request.name) or {}
            spent = float(result.get("wall_time_s", 0.0))
        else:
            spent = float(sum(row.get("wall_time_s", 0.0) for row in sweep.metrics(request)))
        key = (request.experiment, request.task, request.variant)
        seconds[key] = seconds.get(key, 0.0) + spent
    return seconds


# ----- all of them ---------------------------------------------------------------------------
@dataclass
class Gathered:
    """Everything the report shows; ``records`` in ``summary.json``'s order."""

    fig2: Fig2 | None
    fig3: Fig3 | None
    fig4: Fig4 | None
    table1: Table1 | None

    @property
    def records(self) -> list[Record]:
        """Every record, Fig. 2's first."""
        parts = (self.fig2, self.fig3, self.fig4, self.table1)
        return [record for part in parts if part is not None for record in part.records]


def gather(sweep: Sweep) -> Gathered:
    """The numbers of every experiment the sweep holds."""
    return Gathered(fig2(sweep), fig3(sweep), fig4(sweep), table1(sweep))
