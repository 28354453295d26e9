"""The reproduction report: ``report.md`` and ``summary.json`` of a sweep, from its files only.

The numbers are gathered by ``nnpolicy.analysis.records`` and the figures drawn by
``nnpolicy.analysis.report_figures``; this module writes the markdown around them and the records as
JSON. Nothing is run here: ``rebuild`` reports on whatever the sweep's folder holds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from nnpolicy.analysis import report_figures
from nnpolicy.analysis.across_tasks import across_section, across_tasks, draw_across
from nnpolicy.analysis.aggregates import Estimate
from nnpolicy.analysis.beyond_records import Beyond, Group, Pooled, beyond
from nnpolicy.analysis.confirmation_report import confirmation_section
from nnpolicy.analysis.confirmation_report import gather as gather_confirmation
from nnpolicy.analysis.records import (
    FIG3_LABELS,
    REACH_LEVELS,
    Fig2,
    Fig3,
    Fig4,
    Record,
    Sweep,
    Table1,
    best_final_policies,
    fig2_runs,
    gather,
    run_clocks,
    task_order,
)
from nnpolicy.analysis.selection_records import gather as gather_selection
from nnpolicy.analysis.selection_report import selection_section
from nnpolicy.analysis.stats import (
    FINAL_ITERATIONS,
    FLAT_RULE,
    FLAT_WINDOW,
    INTERVALS,
    flat_text,
    interval_text,
)
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import provenance
from nnpolicy.experiments.backends import is_done, read_plan
from nnpolicy.experiments.paper_runs import STICKY_LEVELS, RunRequest
from nnpolicy.validation import Field, check_fields

Filmer = Callable[
    [list[RunRequest]], Iterable[tuple[RunRequest, Sequence[np.ndarray] | None, bool]]
]
"""Films the final policies of the runs it is given: each run's request, the frames of its
evaluation episode 0 (``None`` for a run without its checkpoint) and the episode's success."""

SWEEP_FIELDS = {
    "command": Field("str", optional=True),
    "scale": Field("str", optional=True),
    "machine": Field("str", optional=True),
    "versions": Field("str", optional=True),
}


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


ACROSS_FILE = "fig2_across_tasks.png"
LABELS = {"nn1": "NN-1", "nn2": "NN-2"}


def _interval(record: Record, digits: int = 2) -> str:
    return interval_text(record.mean, record.ci_low, record.ci_high, digits)


def _signed_interval(record: Record, digits: int = 3) -> str:
    return interval_text(record.mean, record.ci_low, record.ci_high, digits, signed=True)


def _diff(record: Record, digits: int = 2) -> str:
    if record.paper_value is None:
        return "-"
    return f"{record.mean - record.paper_value:+.{digits}f}"


def _median_iteration(reached: list[float], runs: int) -> str:
    """The median iteration over the seeds that reached it, and how many of ``runs`` did."""
    if not reached:
        return f"never (0/{runs})"
    return f"{np.median(reached):.0f} ({len(reached)}/{runs} seeds)"


def fig2_section(fig2: Fig2, image: str) -> str:
    """Fig. 2's text and table."""
    lines = [
        "| task | variant | final success (mean [95% CI]) | paper | difference | "
        f"iterations to 50% | iterations to 90% | iterations | gain, last {FLAT_WINDOW} | flat |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for task in fig2.tasks:
        for curve in fig2.curves[task]:
            reach = [_median_iteration(curve.reached[level], curve.runs) for level in REACH_LEVELS]
            final = curve.final
            gain = "-" if curve.gain is None else _signed_interval(curve.gain)
            bounds = curve.gain_bounds
            flat = "-" if bounds is None else flat_text(bounds.ci_low, bounds.ci_high)
            lines.append(
                f"| {task} | {curve.variant} | {_interval(final)} | "
                f"{_fmt(final.paper_value)} {final.paper_note} | {_diff(final)} | "
                f"{reach[0]} | {reach[1]} | {len(curve.mean)} | {gain} | {flat} |"
            )
    return (
        "## Fig. 2: success rate against iterations\n\n"
        "Each iteration is the training episodes (noise on) followed by the evaluation "
        "episodes (noise off); curves are the mean over seeds with a band of their "
        f"{INTERVALS}, as every interval here is unless named. Final success is the mean of a "
        f"run's last {FINAL_ITERATIONS} iterations; iterations to a level are the median over "
        f"the seeds that reached it. *Gain* is the mean of a run's last {FLAT_WINDOW} "
        f"iterations minus the {FLAT_WINDOW} before (mean over seeds [95% CI]); {FLAT_RULE}."
        "\n\n"
        f"![Fig. 2]({image})\n\n" + "\n".join(lines) + "\n"
    )


def fig3_section(fig3: Fig3, image: str) -> str:
    """Fig. 3's text and tables."""
    lines = [
        "| task | " + " | ".join(FIG3_LABELS) + " | PPO success on the sparse reward |",
        "|---|" + "---|" * (len(FIG3_LABELS) + 1),
    ]
    for task in fig3.tasks:
        norms = fig3.norms[task]
        cells = [_interval(norms[label], 3) if label in norms else "-" for label in FIG3_LABELS]
        sparse = fig3.sparse_success.get(task)
        lines.append(
            f"| {task} | " + " | ".join(cells) + f" | {_interval(sparse) if sparse else '-'} |"
        )
    learned = ""
    if fig3.returns:
        labels = ("PPO, penalty", "PPO, no penalty", "random")
        rows = [
            "| task | PPO's training steps | PPO, penalty | PPO, no penalty | uniform random |",
            "|---|---|---|---|---|",
        ]
        for task in fig3.tasks:
            returns = fig3.returns.get(task, {})
            steps = next(
                (r.setting for r in returns.values() if r.variant != "uniform random"), "-"
            )
            cells = [_interval(returns[label], 1) if label in returns else "-" for label in labels]
            rows.append(f"| {task} | {steps} | " + " | ".join(cells) + " |")
        learned = (
            "\nWhat PPO learned: the mean dense return of its final policy (deterministic, "
            "over the evaluation episodes; mean over seeds [95% CI]) on the reward it was "
            "trained on, beside uniform random actions on the task's full dense reward "
            "(interval over episodes). The paper gives no returns for its parametric "
            "policies.\n\n" + "\n".join(rows) + "\n"
        )
    return (
        "## Fig. 3: average action norm of the final policies\n\n"
        "Mean Euclidean norm of the executed (normalised, clipped) action over evaluation "
        "episodes. The parametric reference is Stable-Baselines3's PPO trained on the dense "
        "reward: on Reacher and Half-Cheetah with Gymnasium's action penalty and with it set "
        "to zero, on the three Box2D tasks on rllab's dense rewards, which have none. The "
        "paper used ACKTR, which Stable-Baselines3 lacks, and PPO is its nearest relative "
        "there (an on-policy actor-critic whose updates stay in a trust region). The paper "
        "gives no numbers, only the bars scaled so that each task's largest is 1, as here.\n\n"
        f"![Fig. 3]({image})\n\n" + "\n".join(lines) + "\n" + learned
    )


def fig4_section(fig4: Fig4, image: str) -> str:
    """Fig. 4's text and table."""
    lines = [
        "| task | tau | exploring episodes reaching tau | final return (mean [95% CI]) "
        "| final buffer (episodes) | paper |",
        "|---|---|---|---|---|---|",
    ]
    for curve in fig4.curves:
        paper = curve.paper
        for point in curve.points:
            note = f"{paper[0]:g} ({paper[1]})" if paper and point.record is curve.best else "-"
            share = "-" if point.exploring_share is None else f"{point.exploring_share:.1%}"
            lines.append(
                f"| {curve.task} | {point.tau:g} | {share} | {_interval(point.record, 1)} | "
                f"{point.buffer_episodes:.0f} | {note} |"
            )
    placed = ""
    if fig4.explored:
        summaries = []
        for task, values in sorted(fig4.explored.items()):
            q = np.quantile(values, [0.5, 0.9, 0.99])
            summaries.append(
                f"{task}: {len(values)} episodes, median {q[0]:.1f}, 90% {q[1]:.1f}, "
                f"99% {q[2]:.1f}, highest {max(values):.1f}"
            )
        placed = (
            "The thresholds sit on the measured returns of exploring episodes (uniform random "
            "actions, as every episode takes while the buffer is empty), so that each admits "
            "episodes from the first iteration on: " + "; ".join(summaries) + ".\n\n"
        )
    return (
        "## Fig. 4: NN-1's return against the threshold, dense rewards\n\n"
        "An episode enters the buffer when its dense return reaches tau; the final return "
        f"is the mean evaluation return of a run's last {FINAL_ITERATIONS} iterations. "
        + placed
        + f"![Fig. 4]({image})\n\n"
        + "\n".join(lines)
        + "\n"
    )


def table1_section(table1: Table1) -> str:
    """Table 1's text and table."""
    rows = [
        f"| {variant.upper()} | "
        + " | ".join(
            f"{_interval(record)} (paper {record.paper_value:.2f}, {_diff(record)})"
            for record in cells
        )
        + " |"
        for variant, cells in table1.rows
    ]
    header = "| policy | " + " | ".join(f"{p:.0%}" for p in STICKY_LEVELS) + " |"
    return (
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


def beyond_section(result: Beyond, image: str) -> str:
    """The beyond section: each group's settings beside the paper's variant, with their cost."""
    parts = [
        "## Beyond the paper\n\n"
        "Options that go past the paper's policies (`nnpolicy reproduce --only beyond`), each "
        "run on the same seeds as the paper's variant of its group. *Final* is the mean of a "
        f"run's last {FINAL_ITERATIONS} iterations (evaluation success, or mean evaluation return "
        f"on the dense tasks), mean over seeds [{INTERVALS}]; *minus the paper's* is "
        "the mean per-seed difference with its interval. *First stored* is the median over "
        "seeds of the first iteration that ended with an episode in the buffer (how many seeds "
        "ever stored one); steps and time are a run's training environment steps and its "
        "iterations' own wall clock, mean over seeds; *sticky* columns are the final policies' "
        "success with that chance of repeating the previous action (as Table 1).\n\n"
        f"![Beyond the paper]({image})\n"
    ]
    for group in result.groups:
        levels = sorted({level for row in group.rows for level in row.sticky})
        lines = [
            f"### {group.name[0].upper()}{group.name[1:]}: {group.task}",
            "",
            f"| setting | what changes | final {group.measure} | minus the paper's | "
            "first stored | training steps | wall time | action norm |"
            + "".join(f" sticky {level:.0%} |" for level in levels),
            "|---|---|---|---|---|---|---|---|" + "---|" * len(levels),
        ]
        digits = 2 if group.measure == "success" else 1
        for row in group.rows:
            stored = [i for i in row.first_stored if not math.isnan(i)]
            first = _median_iteration(stored, len(row.first_stored))
            difference = "-" if row.difference is None else _signed_interval(row.difference, digits)
            lines.append(
                f"| {row.comparison.variant} ({row.comparison.policy_name}) | "
                f"{row.comparison.question} | {_interval(row.final, digits)} | {difference} | "
                f"{first} | {row.train_steps:,.0f} | {_seconds(row.wall_s)} | "
                f"{_interval(row.action_norm)} |"
                + "".join(
                    f" {_interval(row.sticky[level])} |" if level in row.sticky else " - |"
                    for level in levels
                )
            )
        parts.append("\n".join(lines) + "\n")
        if group is _last_of(result.groups, group.name) and group.name in result.pooled:
            parts.append(_pooled_table(group.name, result.pooled[group.name]))
    return "\n".join(parts)


def _last_of(groups: list[Group], name: str) -> Group:
    return [g for g in groups if g.name == name][-1]


def _pooled_table(name: str, settings: list[Pooled]) -> str:
    """A question's settings against the paper's variant across its success tasks."""
    lines = [
        f"### {name[0].upper()}{name[1:]}: across tasks",
        "",
        "Each setting against the paper's variant on the success tasks of this question that "
        "both ran, as `rliable` computes it: the interquartile mean of the runs' final success "
        "over those tasks, and the probability that a run of the setting ends above a run of "
        "the paper's variant on the same task (ties count half), averaged over the tasks; 95% "
        "stratified-bootstrap intervals.",
        "",
        "| setting | tasks | IQM of final success | the paper's IQM there | "
        "probability of improvement |",
        "|---|---|---|---|---|",
    ]
    for one in settings:
        lines.append(
            f"| {one.setting} | {', '.join(one.tasks)} | {_estimate(one.iqm)} | "
            f"{_estimate(one.paper_iqm)} | {_estimate(one.improvement)} |"
        )
    return "\n".join(lines) + "\n"


def _estimate(estimate: Estimate) -> str:
    return interval_text(estimate.value, estimate.low, estimate.high)


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


def frames_section(strips: list[Path]) -> str:
    """The frame strips, in the paper's task order."""
    strips = sorted(strips, key=lambda p: (task_order(_strip_task(p)), p.name))
    images = [f"![{_strip_task(p)}](figures/{p.name})" for p in strips]
    return "## The final policies at work\n\n" + "\n\n".join(images) + "\n"


def _strip_task(path: Path) -> str:
    return path.stem.removeprefix(report_figures.FRAMES_PREFIX)


def write(
    root: Path,
    requests: list[RunRequest],
    command: str,
    scale_name: str,
    film: Filmer | None = None,
    machine: str | None = None,
    versions: str | None = None,
) -> Path:
    """Gather, draw and write ``report.md`` and ``summary.json`` in ``root``; returns the report.

    ``film`` films the best final policies it is given (``nnpolicy.reproduction`` passes
    ``nnpolicy.experiments.filming.film_final_policies``) for their frame strips; without it
    nothing is filmed and the report shows the strips already in ``figures/`` (an exported
    sweep keeps them, not the checkpoints they were filmed from). ``machine`` and ``versions``
    name where the runs were made (``sweep.json`` records them); without them the report names
    this machine and its packages.
    """
    sweep = Sweep(root, requests)
    folder = root / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    gathered = gather(sweep)
    sections = []
    across = None
    if gathered.fig2 is not None:
        image = report_figures.draw_fig2(gathered.fig2, folder)
        sections.append(fig2_section(gathered.fig2, f"figures/{image.name}"))
        finals, curves = fig2_runs(sweep, ("nn1", "nn2"))
        across = across_tasks(finals, [("nn1", "nn2")], "fig2-across", curves)
        if across is not None:
            path = draw_across(across, LABELS, folder / ACROSS_FILE)
            title = "## Fig. 2 across the tasks"
            sections.append(across_section(across, LABELS, f"figures/{path.name}", title))
    if gathered.fig3 is not None and gathered.fig3.norms:
        image = report_figures.draw_fig3(gathered.fig3, folder)
        sections.append(fig3_section(gathered.fig3, f"figures/{image.name}"))
    if gathered.fig4 is not None:
        image = report_figures.draw_fig4(gathered.fig4, folder)
        sections.append(fig4_section(gathered.fig4, f"figures/{image.name}"))
    if gathered.table1 is not None:
        sections.append(table1_section(gathered.table1))
    past = beyond(sweep)
    if past is not None:
        image = report_figures.draw_beyond(past, folder)
        sections.append(beyond_section(past, f"figures/{image.name}"))
    chosen = gather_selection(sweep)
    if chosen is not None:
        sections.append(selection_section(chosen))
    confirmed = gather_confirmation(sweep)
    if confirmed is not None:
        sections.append(confirmation_section(confirmed))
    if film is not None:
        strips = report_figures.draw_frame_strips(film(best_final_policies(sweep)), folder)
    else:
        strips = list(folder.glob(f"{report_figures.FRAMES_PREFIX}*.png"))
    if strips:
        sections.append(frames_section(strips))
    (root / "summary.json").write_text(
        json.dumps(
            [
                r.as_dict()
                for r in gathered.records
                + (across.records if across else [])
                + (past.records if past else [])
                + (chosen.records if chosen else [])
                + (confirmed.records if confirmed else [])
            ],
            indent=1,
        )
        + "\n"
    )
    title = (
        "the paper's experiments, reproduced"
        if gathered.records
        else "beyond the paper"
        if past is not None or (chosen is None and confirmed is None)
        else "the recommended presets' selection"
        if chosen is not None
        else "the recommended presets' confirmation"
    )
    seeds = sorted({r.seed for r in requests}) or [0]
    header = [
        "# nnpolicy: " + title,
        "",
        f"Produced by `{command}` ({scale_name} scale, seeds {seeds[0]} to {seeds[-1]}). "
        "Every number below is computed from the run folders under `runs/`; `summary.json` "
        "holds them as records.",
        "",
        f"- Machine: {machine or provenance.machine()}",
        f"- Versions: {versions or provenance.versions()}",
        *_time_line(run_clocks(sweep)),
        "",
    ]
    path = root / "report.md"
    path.write_text("\n".join(header) + "\n" + "\n".join(sections))
    return path


def _time_line(seconds: dict[tuple[str, str, str], float]) -> list[str]:
    """The report's line on what the runs cost, by their own clocks, in minutes of one core."""
    if not seconds:
        return []
    by_experiment: dict[str, float] = {}
    for (experiment, _, _), spent in seconds.items():
        by_experiment[experiment] = by_experiment.get(experiment, 0.0) + spent
    parts = ", ".join(f"{name} {spent / 60:.0f}" for name, spent in by_experiment.items())
    costliest = sorted(seconds.items(), key=lambda item: -item[1])[:3]
    named = ", ".join(f"{key[1]} {key[2]} {spent / 60:.0f}" for key, spent in costliest)
    total = sum(seconds.values()) / 60
    return [
        f"- Time: the finished runs' own clocks (NN iterations, PPO's training) add up to "
        f"{total:.0f} minutes of one core ({parts}; the costliest settings: {named})"
    ]


def rebuild(root: Path, film: Filmer | None = None) -> Path:
    """Write the report of the sweep in ``root`` again from its files, running nothing but
    ``film`` (as ``write``'s, for the frame strips).

    Refused, leaving the folder as it is, while another command writes the sweep or when it
    holds no finished run (an empty report would replace the one there).
    """
    from nnpolicy.files import locked

    _finished_requests(root)  # refused before the lock, which would add a file
    with locked(root):
        return write_report(root, film)


def _finished_requests(root: Path) -> list[RunRequest]:
    """The sweep's requests, or a clear error when it has none finished."""
    requests = read_plan(root / "plan.json")
    runs = root / "runs"
    if not any(is_done(r, runs / r.name, checkpoint=False) for r in requests):
        raise NNPolicyError(
            f"{root} holds no finished run, so there is nothing to report; the report there "
            "is left as it is"
        )
    return requests


def write_report(root: Path, film: Filmer | None = None) -> Path:
    """``rebuild`` for a caller that already holds the sweep's lock."""
    requests = _finished_requests(root)
    meta_path = root / "sweep.json"
    try:
        meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{meta_path} is not valid JSON ({error})") from None
    check_fields(meta, SWEEP_FIELDS, str(meta_path))
    return write(
        root,
        requests,
        meta.get("command", "nnpolicy reproduce"),
        meta.get("scale", "unknown"),
        film,
        machine=meta.get("machine"),
        versions=meta.get("versions"),
    )
