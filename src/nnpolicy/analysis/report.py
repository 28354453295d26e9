"""The reproduction report: figures, ``report.md`` and ``summary.json``, from run folders only.

Every number here is computed from the files the runs wrote; nothing is typed in but the
paper's own values (``paper_values``), which stand beside ours.
"""

from __future__ import annotations

import json
import math
import platform
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from nnpolicy.analysis import paper_values
from nnpolicy.analysis.stats import (
    FINAL_ITERATIONS,
    curve_band,
    final_value,
    first_iteration_reaching,
    mean_ci,
)
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.backends import STICKY_FILE, is_done
from nnpolicy.experiments.parametric import read_result
from nnpolicy.experiments.run_folder import read_metrics
from nnpolicy.experiments.suite import FIG2_TASKS, STICKY_LEVELS, RunRequest
from nnpolicy.validation import Field, check_fields

PACKAGES = (
    "nnpolicy",
    "gymnasium",
    "mujoco",
    "box2d",
    "faiss-cpu",
    "numpy",
    "scipy",
    "stable-baselines3",
    "torch",
    "ray",
)


@dataclass
class Record:
    """One number of the report, as ``summary.json`` holds it."""

    experiment: str
    task: str
    variant: str
    setting: str
    metric: str
    mean: float
    ci_low: float
    ci_high: float
    seeds: int
    paper_value: float | None = None
    paper_note: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, with NaN as null."""

        def clean(value: Any) -> Any:
            return None if isinstance(value, float) and math.isnan(value) else value

        return {key: clean(value) for key, value in self.__dict__.items()}


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def _interval(record: Record, digits: int = 2) -> str:
    low, high = _fmt(record.ci_low, digits), _fmt(record.ci_high, digits)
    return f"{_fmt(record.mean, digits)} [{low}, {high}]"


def _diff(record: Record, digits: int = 2) -> str:
    if record.paper_value is None:
        return "-"
    return f"{record.mean - record.paper_value:+.{digits}f}"


class Report:
    """Reads a finished sweep and writes its report."""

    def __init__(self, root: Path, requests: Sequence[RunRequest]):
        self.root = root
        self.runs = root / "runs"
        self.requests = list(requests)
        self.records: list[Record] = []
        self.sections: list[str] = []
        self.figures = root / "figures"
        self.figures.mkdir(parents=True, exist_ok=True)

    def _group(self, experiment: str) -> dict[tuple[str, str], list[RunRequest]]:
        groups: dict[tuple[str, str], list[RunRequest]] = defaultdict(list)
        for request in self.requests:
            # only finished runs: a report made while a sweep runs shows fewer seeds, not
            # half-done curves
            if request.experiment == experiment and self.finished(request):
                groups[(request.task, request.variant)].append(request)
        return dict(groups)

    def finished(self, request: RunRequest) -> bool:
        """Whether the run's plain files show it finished (checkpoints are not needed)."""
        return is_done(request, self.runs / request.name, checkpoint=False)

    def _metrics(self, request: RunRequest) -> list[dict[str, float]]:
        return read_metrics(self.runs / request.name)

    # ----- Fig. 2 ----------------------------------------------------------------------------
    def fig2(self) -> None:
        """Success curves, final success and iterations to 50% and 90%."""
        groups = self._group("fig2")
        if not groups:
            return
        tasks = sorted({task for task, _ in groups}, key=_task_order)
        columns = min(3, len(tasks))
        rows_of_plots = math.ceil(len(tasks) / columns)
        figure = Figure(figsize=(4.2 * columns, 3.2 * rows_of_plots))
        axes = figure.subplots(rows_of_plots, columns, squeeze=False)
        lines = [
            "| task | variant | final success (mean [95% CI]) | paper | difference | "
            "iterations to 50% | iterations to 90% |",
            "|---|---|---|---|---|---|---|",
        ]
        for axis, task in zip(axes.flat, tasks, strict=False):
            for (group_task, variant), requests in sorted(groups.items()):
                if group_task != task:
                    continue
                runs = [m for m in (self._metrics(r) for r in requests) if m]
                if not runs:
                    continue
                curve_mean, low, high = curve_band(
                    [[row["eval_success_rate"] for row in m] for m in runs]
                )
                iterations = np.arange(1, len(curve_mean) + 1)
                axis.plot(iterations, curve_mean, label=variant)
                axis.fill_between(iterations, low, high, alpha=0.2)
                paper = paper_values.FIG2_FINAL_SUCCESS.get((task, variant))
                finals = [final_value(m, "eval_success_rate") for m in runs]
                record = Record(
                    "fig2",
                    task,
                    variant,
                    f"last {FINAL_ITERATIONS} iterations",
                    "final_eval_success_rate",
                    *mean_ci(finals),
                    len(runs),
                    paper[0] if paper else None,
                    paper[1] if paper else "",
                )
                self.records.append(record)
                reach = []
                for level in (0.5, 0.9):
                    firsts = [first_iteration_reaching(m, level) for m in runs]
                    reached = [f for f in firsts if not math.isnan(f)]
                    if reached:
                        self.records.append(
                            Record(
                                "fig2",
                                task,
                                variant,
                                f"seeds reaching {level:.0%}: {len(reached)}",
                                f"iterations_to_{int(level * 100)}",
                                *mean_ci(reached),
                                len(reached),
                            )
                        )
                    reach.append(
                        f"{np.median(reached):.0f} ({len(reached)}/{len(runs)} seeds)"
                        if reached
                        else f"never (0/{len(runs)})"
                    )
                lines.append(
                    f"| {task} | {variant} | {_interval(record)} | "
                    f"{_fmt(record.paper_value)} {record.paper_note} | {_diff(record)} | "
                    f"{reach[0]} | {reach[1]} |"
                )
            axis.set_title(task.removeprefix("Sparse"))
            axis.xaxis.set_major_locator(MaxNLocator(integer=True))
            axis.set_xlabel("iteration")
            axis.set_ylabel("evaluation success")
            axis.set_ylim(-0.02, 1.02)
            axis.grid(alpha=0.3)
            axis.legend(fontsize=7)
        for axis in list(axes.flat)[len(tasks) :]:
            axis.axis("off")
        figure.tight_layout()
        figure.savefig(self.figures / "fig2_success.png", dpi=110)
        self.sections.append(
            "## Fig. 2: success rate against iterations\n\n"
            "Each iteration is the training episodes (noise on) followed by the evaluation "
            "episodes (noise off); curves are the mean over seeds with a 95% bootstrap band. "
            f"Final success is the mean of a run's last {FINAL_ITERATIONS} iterations; iterations "
            "to a level are the median over the seeds that reached it.\n\n"
            "![Fig. 2](figures/fig2_success.png)\n\n" + "\n".join(lines) + "\n"
        )

    # ----- Fig. 3 ----------------------------------------------------------------------------
    def fig3(self) -> None:
        """Action norms of the final NN policies and of PPO, with and without the penalty."""
        nn_groups = self._group("fig2")
        ppo_groups = self._group("fig3")
        if not ppo_groups and not any(self.request_experiments("fig3")):
            return
        norms: dict[str, dict[str, Record]] = defaultdict(dict)
        for (task, variant), requests in nn_groups.items():
            if variant not in ("nn1", "nn2"):
                continue
            runs = [m for m in (self._metrics(r) for r in requests) if m]
            if runs:
                values = [final_value(m, "action_norm_mean") for m in runs]
                record = Record(
                    "fig3",
                    task,
                    variant,
                    "final policy",
                    "action_norm_mean",
                    *mean_ci(values),
                    len(runs),
                )
                self.records.append(record)
                norms[task.removeprefix("Sparse")][variant.upper()] = record
        sparse_success: dict[str, Record] = {}
        for (task, variant), requests in ppo_groups.items():
            results = [r for r in (read_result(self.runs / q.name) for q in requests) if r]
            if not results:
                continue
            label = {
                "ppo-penalty": "PPO, penalty",
                "ppo-no-penalty": "PPO, no penalty",
                "ppo-sparse": "PPO, sparse",
            }[variant]
            metric = "success_rate" if variant == "ppo-sparse" else "action_norm_mean"
            record = Record(
                "fig3",
                task,
                variant,
                f"{results[0]['steps']} steps",
                metric,
                *mean_ci([r[metric] for r in results]),
                len(results),
            )
            self.records.append(record)
            if variant == "ppo-sparse":
                sparse_success[task] = record
            else:
                norms[task][label] = record
        if not norms:
            return
        tasks = sorted(norms, key=lambda t: _task_order("Sparse" + t))
        labels = ["NN1", "NN2", "PPO, penalty", "PPO, no penalty"]
        figure = Figure(figsize=(1.6 * len(tasks) + 2, 3.4))
        axis = figure.subplots()
        width = 0.2
        for offset, label in enumerate(labels):
            heights, errors = [], []
            for task in tasks:
                top = max(r.mean for r in norms[task].values())
                bar = norms[task].get(label)
                heights.append(bar.mean / top if bar else 0.0)
                errors.append(
                    [(bar.mean - bar.ci_low) / top, (bar.ci_high - bar.mean) / top]
                    if bar
                    else [0, 0]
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
        figure.savefig(self.figures / "fig3_action_norms.png", dpi=110)
        lines = [
            "| task | " + " | ".join(labels) + " | PPO success on the sparse reward |",
            "|---|" + "---|" * (len(labels) + 1),
        ]
        for task in tasks:
            cells = [
                _interval(norms[task][label], 3) if label in norms[task] else "-"
                for label in labels
            ]
            sparse = sparse_success.get(task)
            lines.append(
                f"| {task} | " + " | ".join(cells) + f" | {_interval(sparse) if sparse else '-'} |"
            )
        self.sections.append(
            "## Fig. 3: average action norm of the final policies\n\n"
            "Mean Euclidean norm of the executed (normalised, clipped) action over evaluation "
            "episodes. The parametric reference is Stable-Baselines3's PPO trained on the dense "
            "reward, with Gymnasium's action penalty and with it set to zero; the paper used "
            "ACKTR, which Stable-Baselines3 lacks, and PPO is its nearest relative there (an "
            "on-policy actor-critic whose updates stay in a trust region). The paper gives no "
            "numbers, only the bars scaled so that each task's largest is 1, as here.\n\n"
            "![Fig. 3](figures/fig3_action_norms.png)\n\n" + "\n".join(lines) + "\n"
        )

    def request_experiments(self, experiment: str) -> list[RunRequest]:
        """The requests of one experiment."""
        return [r for r in self.requests if r.experiment == experiment]

    # ----- Fig. 4 ----------------------------------------------------------------------------
    def fig4(self) -> None:
        """Final return of NN-1 against the threshold, on the dense tasks."""
        groups = self._group("fig4")
        if not groups:
            return
        tasks = sorted({task for task, _ in groups})
        figure = Figure(figsize=(4.4 * len(tasks), 3.2))
        axes = figure.subplots(1, len(tasks), squeeze=False)
        lines = [
            "| task | tau | final return (mean [95% CI]) | final buffer (episodes) | paper |",
            "|---|---|---|---|---|",
        ]
        for axis, task in zip(axes.flat, tasks, strict=True):
            points = []
            for (group_task, variant), requests in groups.items():
                if group_task != task:
                    continue
                runs = [m for m in (self._metrics(r) for r in requests) if m]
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
                self.records.append(record)
                buffer = np.mean([m[-1]["buffer_episodes"] for m in runs])
                points.append((tau, record, buffer))
            points.sort(key=lambda p: p[0])
            best = max(points, key=lambda p: p[1].mean)[1] if points else None
            paper = paper_values.FIG4_BEST_RETURN.get(task)
            if best is not None and paper is not None:
                self.records.append(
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
            for tau, record, buffer in points:
                note = f"{paper[0]:g} ({paper[1]})" if paper and record is best else "-"
                lines.append(
                    f"| {task} | {tau:g} | {_interval(record, 1)} | {buffer:.0f} | {note} |"
                )
            axis.errorbar(
                [p[0] for p in points],
                [p[1].mean for p in points],
                yerr=[
                    [p[1].mean - p[1].ci_low for p in points],
                    [p[1].ci_high - p[1].mean for p in points],
                ],
                marker="o",
                capsize=3,
                label="NN-1",
            )
            if paper is not None:
                axis.axhline(paper[0], linestyle=":", color="grey", label="paper's best NN-1")
            axis.set_title(task)
            axis.set_xlabel("threshold tau")
            axis.set_ylabel("final average return")
            axis.grid(alpha=0.3)
            axis.legend(fontsize=7)
        figure.tight_layout()
        figure.savefig(self.figures / "fig4_threshold.png", dpi=110)
        self.sections.append(
            "## Fig. 4: NN-1's return against the threshold, dense rewards\n\n"
            "An episode enters the buffer when its dense return reaches tau; the final return "
            f"is the mean evaluation return of a run's last {FINAL_ITERATIONS} iterations.\n\n"
            "![Fig. 4](figures/fig4_threshold.png)\n\n" + "\n".join(lines) + "\n"
        )

    # ----- Table 1 ---------------------------------------------------------------------------
    def table1(self) -> None:
        """Success under sticky actions of the clean Sparse Reacher policies."""
        rows = []
        for variant in ("nn1", "nn2"):
            requests = [r for r in self.requests if r.sticky and r.variant == variant]
            evaluations = []
            for request in requests:
                path = self.runs / request.name / STICKY_FILE
                if path.is_file():
                    evaluations.append(
                        {e["sticky"]: e["success_rate"] for e in json.loads(path.read_text())}
                    )
            if not evaluations:
                continue
            cells = []
            for level in STICKY_LEVELS:
                record = Record(
                    "table1",
                    "SparseReacher",
                    variant,
                    f"sticky={level:g}",
                    "success_rate",
                    *mean_ci([e[level] for e in evaluations]),
                    len(evaluations),
                    paper_values.TABLE1_STICKY[(variant, level)],
                    "Table 1",
                )
                self.records.append(record)
                cells.append(
                    f"{_interval(record)} (paper {record.paper_value:.2f}, {_diff(record)})"
                )
            rows.append(f"| {variant.upper()} | " + " | ".join(cells) + " |")
        if rows:
            header = "| policy | " + " | ".join(f"{p:.0%}" for p in STICKY_LEVELS) + " |"
            self.sections.append(
                "## Table 1: sticky actions at test time, Sparse Reacher\n\n"
                "Policies trained on clean actuation (the Fig. 2 runs), then evaluated with "
                "Gymnasium's `StickyAction`: with the given chance the previous action is issued "
                "again. Success rate, mean [95% CI] over seeds.\n\n"
                + header
                + "\n|---|"
                + "---|" * len(STICKY_LEVELS)
                + "\n"
                + "\n".join(rows)
                + "\n"
            )

    # ----- frames ----------------------------------------------------------------------------
    def frames(self) -> None:
        """A strip of frames of each Fig. 2 task's best final policy, seed 0."""
        from nnpolicy.analysis.frames import episode_frames, write_strip
        from nnpolicy.experiments.run_folder import CHECKPOINT
        from nnpolicy.policies import NNPolicy

        best: dict[str, tuple[float, RunRequest]] = {}
        for request in self.request_experiments("fig2"):
            if request.seed != 0 or not self.finished(request):
                continue
            metrics = self._metrics(request)
            score = final_value(metrics, "eval_success_rate")
            if request.task not in best or score > best[request.task][0]:
                best[request.task] = (score, request)
        images = []
        for task in sorted(best, key=_task_order):
            request = best[task][1]
            policy = NNPolicy.load(self.runs / request.name / CHECKPOINT)
            frames, success = episode_frames(policy, size=160)
            name = f"frames_{task}.png"
            write_strip(
                frames,
                self.figures / name,
                f"{task} {request.variant} seed 0, evaluation episode 0: "
                f"{'success' if success else 'failure'}",
            )
            images.append(f"![{task}](figures/{name})")
        if images:
            self.sections.append("## The final policies at work\n\n" + "\n\n".join(images) + "\n")

    # ----- writing ---------------------------------------------------------------------------
    def write(self, command: str, scale_name: str, seeds: int, frames: bool = True) -> Path:
        """Compute everything and write ``report.md`` and ``summary.json``; returns the report."""
        self.fig2()
        self.fig3()
        self.fig4()
        self.table1()
        if frames:
            self.frames()
        else:  # strips drawn before (an exported sweep keeps them, not the checkpoints)
            strips = sorted(
                self.figures.glob("frames_*.png"),
                key=lambda p: _task_order(p.stem.removeprefix("frames_")),
            )
            if strips:
                self.sections.append(
                    "## The final policies at work\n\n"
                    + "\n\n".join(
                        f"![{p.stem.removeprefix('frames_')}](figures/{p.name})" for p in strips
                    )
                    + "\n"
                )
        (self.root / "summary.json").write_text(
            json.dumps([r.as_dict() for r in self.records], indent=1) + "\n"
        )
        header = [
            "# nnpolicy: the paper's experiments, reproduced",
            "",
            f"Produced by `{command}` ({scale_name} scale, seeds 0 to {seeds - 1}). Every number "
            "below is computed from the run folders under `runs/`; `summary.json` holds them "
            "as records.",
            "",
            f"- Machine: {platform.platform()}, {platform.machine()}, "
            f"{_cpu_count()} CPUs, Python {platform.python_version()}",
            "- Versions: " + ", ".join(f"{name} {_version(name)}" for name in PACKAGES),
            "",
        ]
        path = self.root / "report.md"
        path.write_text("\n".join(header) + "\n" + "\n".join(self.sections))
        return path


def _cpu_count() -> int:
    import os

    return os.cpu_count() or 1


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


ORDER = tuple(task.removeprefix("Sparse") for task in FIG2_TASKS)


def _task_order(task: str) -> int:
    name = task.removeprefix("Sparse").removeprefix("Dense")
    return ORDER.index(name) if name in ORDER else len(ORDER)


SWEEP_FIELDS = {
    "command": Field("str", optional=True),
    "scale": Field("str", optional=True),
}


def rebuild(root: Path, frames: bool = True) -> Path:
    """Write the report of the sweep in ``root`` again from its files, running nothing.

    Refused, leaving the folder as it is, while another command writes the sweep or when it
    holds no finished run (an empty report would replace the one there).
    """
    from nnpolicy.files import locked

    _finished_requests(root)  # refused before the lock, which would add a file
    with locked(root):
        return write_report(root, frames)


def _finished_requests(root: Path) -> list[RunRequest]:
    """The sweep's requests, or a clear error when it has none finished."""
    from nnpolicy.experiments.backends import read_plan

    requests = read_plan(root / "plan.json")
    runs = root / "runs"
    if not any(is_done(r, runs / r.name, checkpoint=False) for r in requests):
        raise NNPolicyError(
            f"{root} holds no finished run, so there is nothing to report; the report there "
            "is left as it is"
        )
    return requests


def write_report(root: Path, frames: bool = True) -> Path:
    """``rebuild`` for a caller that already holds the sweep's lock."""
    requests = _finished_requests(root)
    meta_path = root / "sweep.json"
    try:
        meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{meta_path} is not valid JSON ({error})") from None
    check_fields(meta, SWEEP_FIELDS, str(meta_path))
    seeds = 1 + max((r.seed for r in requests), default=0)
    return Report(root, requests).write(
        meta.get("command", "nnpolicy reproduce"), meta.get("scale", "unknown"), seeds, frames
    )
