"""The report's confirmation section: each policy's recommended preset beside the paper's
variant on the seeds the selection never saw (``nnpolicy.experiments.confirmation``).

The numbers are the selection's (``selection_records``: final success per task, the paired
difference from the paper's, rliable's interquartile mean and probability of improvement),
on the confirmation's seeds, with each task's target (``confirmation.TARGETS``).
"""

from __future__ import annotations

from dataclasses import dataclass

from nnpolicy.analysis import aggregates
from nnpolicy.analysis.records import Record, Sweep
from nnpolicy.analysis.selection_records import MARGIN, Setting, compared, preset_of, tasks
from nnpolicy.analysis.stats import INTERVALS, interval_text
from nnpolicy.experiments.confirmation import TARGETS
from nnpolicy.experiments.selection import PAPER

NAMES = {"nn1": "NN-1", "nn2": "NN-2"}


@dataclass
class Confirmation:
    """Per policy, the paper's variant and (where it differs) the recommended preset."""

    settings: dict[str, list[Setting]]
    """Per policy (nn1, nn2) with runs planned: the paper's variant first, then the
    recommended preset when it is not the paper's."""
    seeds: tuple[int, ...]
    finished: int
    planned: int
    records: list[Record]


def gather(sweep: Sweep) -> Confirmation | None:
    """The confirmation's numbers from its finished runs; None when the sweep ran none of it."""
    planned = sweep.of("confirmation")
    finished = [r for r in planned if sweep.finished(r)]
    if not finished:
        return None
    seeds = tuple(sorted({r.seed for r in planned}))
    settings: dict[str, list[Setting]] = {}
    records: list[Record] = []
    for policy in ("nn1", "nn2"):
        presets = sorted(
            {preset_of(r) for r in planned if r.policy == policy}, key=lambda name: name != PAPER
        )
        if not presets:
            continue
        runs = {
            p: [r for r in finished if r.policy == policy and preset_of(r) == p] for p in presets
        }
        settings[policy], found = compared(sweep, policy, runs, seeds, "confirmation")
        records += found
    return Confirmation(settings, seeds, len(finished), len(planned), records)


def confirmation_section(result: Confirmation) -> str:
    """Per policy: final success per task beside its target, the paired differences, the
    aggregates across the tasks.
    """
    seeds = f"seeds {result.seeds[0]} to {result.seeds[-1]}"
    parts = [
        "## The recommended presets: the confirmation\n\n"
        f"Each policy's recommended preset and the paper's variant on {seeds}, which the "
        "selection never saw, on the selection's tasks (`nnpolicy reproduce --only "
        f"confirmation`). *Final success* is the mean over seeds of a run's last iterations "
        f"[{INTERVALS}]; *minus the paper's* is paired by seed; *no worse* asks that the lower "
        f"end of that interval be above -{MARGIN:g}; a *target* is the final success the "
        "recommended preset was set to reach, *met* when the mean reaches it. "
        f"{result.finished} of {result.planned} runs finished.\n"
    ]
    for policy, found in result.settings.items():
        parts.append(_policy_part(policy, found, len(result.seeds)))
    return "\n".join(parts)


def _policy_part(policy: str, found: list[Setting], seeds: int) -> str:
    name = NAMES[policy]
    paper, recommended = found[0], found[-1]
    if recommended is paper:
        lines = [
            f"### {name}: the paper's {name}",
            "",
            f"The recommended {name} is the paper's (no candidate qualified in the selection).",
            "",
            "| task | final success | target | met |",
            "|---|---|---|---|",
        ]
        for task in tasks():
            record = paper.final.get(task.label)
            target = TARGETS.get((task.label, policy))
            lines.append(
                f"| {task.label} | {_final(record, seeds)} | {_target(target)} "
                f"| {_met(record, target, seeds)} |"
            )
        lines += ["", f"Interquartile mean over the tasks: {_estimate(paper.iqm)}.", ""]
        return "\n".join(lines)
    lines = [
        f"### {name}: {recommended.preset}",
        "",
        f"| task | the paper's {name} | {recommended.preset} | minus the paper's | no worse "
        "| target | met |",
        "|---|---|---|---|---|---|---|",
    ]
    for task in tasks():
        ours, theirs = recommended.final.get(task.label), paper.final.get(task.label)
        difference = recommended.differences.get(task.label)
        target = TARGETS.get((task.label, policy))
        lines.append(
            f"| {task.label} | {_final(theirs, seeds)} | {_final(ours, seeds)} "
            f"| {_difference(difference)} | {_no_worse(difference, seeds)} | {_target(target)} "
            f"| {_met(ours, target, seeds)} |"
        )
    lines += [
        "",
        f"Interquartile mean over the tasks: {recommended.preset} {_estimate(recommended.iqm)}, "
        f"the paper's {_estimate(paper.iqm)}; probability that a run of {recommended.preset} "
        f"ends above one of the paper's on the same task: {_estimate(recommended.improvement)}.",
        "",
    ]
    return "\n".join(lines)


def _final(record: Record | None, seeds: int) -> str:
    if record is None:
        return "-"
    text = interval_text(record.mean, record.ci_low, record.ci_high)
    return text if record.seeds >= seeds else f"{text} ({record.seeds} seeds)"


def _difference(record: Record | None) -> str:
    if record is None:
        return "-"
    return interval_text(record.mean, record.ci_low, record.ci_high, signed=True)


def _no_worse(record: Record | None, seeds: int) -> str:
    if record is None or record.seeds < seeds:
        return "-"
    return "yes" if record.ci_low > -MARGIN else "no"


def _target(target: float | None) -> str:
    return "-" if target is None else f">= {target:g}"


def _met(record: Record | None, target: float | None, seeds: int) -> str:
    if target is None or record is None or record.seeds < seeds:
        return "-"
    return "yes" if record.mean >= target else f"no ({record.mean:.2f})"


def _estimate(estimate: aggregates.Estimate | None) -> str:
    return "-" if estimate is None else interval_text(estimate.value, estimate.low, estimate.high)
