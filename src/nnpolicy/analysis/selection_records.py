"""The numbers of the recommended presets' selection, gathered from its run folders (pure).

Per policy, each candidate preset beside the paper's variant on every task of the protocol
(``docs/results/recommended/protocol.md``): the final success of each seed, the difference
from the paper's paired by seed, and the protocol's criterion. A candidate **qualifies** when
on every task the lower end of the 95% t-interval of that difference is above ``-MARGIN``; of
those that qualify, the one with the highest interquartile mean of final success over the tasks
(rliable) is chosen, and when none does the paper's variant stays.

A task rules a candidate out only once both it and the paper's variant have every selection
seed there, and then whatever its other tasks give: so a policy's choice is made as soon as
every candidate is either ruled out or has all its runs, the same choice all the runs would
give. Until then nothing is chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nnpolicy.analysis import aggregates
from nnpolicy.analysis.aggregates import Estimate
from nnpolicy.analysis.records import Record, Sweep
from nnpolicy.analysis.stats import RATE, final_value, mean_ci
from nnpolicy.experiments import selection
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.selection import PAPER

MARGIN = 0.03
"""How far below the paper's variant a candidate may be on a task, at the lower end of the
paired interval, and still qualify (the protocol's)."""
STICKY_LEVEL = 0.5
"""The sticky-action chance of the protocol's sticky task (Table 1's hardest)."""


@dataclass(frozen=True)
class Task:
    """One of the protocol's tasks: a row's final success, or its final policies' under sticky
    actions.
    """

    row: str
    """The row's name (``selection.Row.name``)."""
    sticky: bool = False

    @property
    def label(self) -> str:
        """The task as the report names it."""
        return f"{self.row}, {STICKY_LEVEL:.0%} sticky" if self.sticky else self.row


def tasks() -> tuple[Task, ...]:
    """The protocol's seven tasks, in its table's order: each row, and after a row that asks
    for sticky evaluations its sticky task.
    """
    return tuple(
        task
        for row in selection.ROWS
        for task in (Task(row.name), *((Task(row.name, True),) if row.sticky else ()))
    )


@dataclass
class Setting:
    """One preset of one policy over the protocol's tasks."""

    preset: str
    policy: str
    finals: dict[str, dict[int, float]]
    """Per task label, each finished seed's final success."""
    seeds: tuple[int, ...] = field(default_factory=lambda: tuple(selection.SEEDS))
    """The seeds it runs on (the selection's; the confirmation's are others)."""
    experiment: str = "selection"
    final: dict[str, Record] = field(default_factory=dict)
    """Per task label, the final success over the finished seeds."""
    differences: dict[str, Record] = field(default_factory=dict)
    """Per task label, the paired difference from the paper's variant (candidates only)."""
    iqm: Estimate | None = None
    """Over the tasks and seeds, once every run of the setting and of the paper's is there."""
    improvement: Estimate | None = None
    """The probability that a run of it ends above one of the paper's on the same task."""

    @property
    def missing(self) -> list[str]:
        """The tasks lacking a selection seed."""
        return [t.label for t in tasks() if len(self.finals.get(t.label, {})) < len(self.seeds)]

    @property
    def ruled_out_by(self) -> list[str]:
        """The tasks, each with every seed of both, where the paired interval reaches below
        ``-MARGIN``.
        """
        return [
            task
            for task, d in self.differences.items()
            if d.seeds == len(self.seeds) and d.ci_low <= -MARGIN
        ]

    @property
    def qualifies(self) -> bool | None:
        """Whether the criterion admits it: False once a task rules it out, True once every
        task is compared on every seed and none does; None until then (and for the paper's).
        """
        if self.preset == PAPER:
            return None
        if self.ruled_out_by:
            return False
        compared = [
            t
            for t in tasks()
            if (d := self.differences.get(t.label)) and d.seeds == len(self.seeds)
        ]
        return True if len(compared) == len(tasks()) else None


@dataclass
class Selection:
    """Every setting per policy, the choice per policy, and the records for ``summary.json``."""

    settings: dict[str, list[Setting]]
    """Per policy (nn1, nn2), the paper's variant first, then the candidates in listed order."""
    chosen: dict[str, str | None]
    """Per policy, the chosen preset (``paper`` when none qualifies), None while undecided."""
    finished: int
    planned: int
    records: list[Record]


def gather(sweep: Sweep) -> Selection | None:
    """The selection's numbers from the finished runs; None when the sweep ran none of it."""
    planned = sweep.of("selection")
    finished = [r for r in planned if sweep.finished(r)]
    if not finished:
        return None
    settings: dict[str, list[Setting]] = {}
    records: list[Record] = []
    chosen: dict[str, str | None] = {}
    for policy in ("nn1", "nn2"):
        presets = [s.preset for s in selection.SETTINGS if s.policy == policy]
        runs = {
            preset: [r for r in finished if r.policy == policy and preset_of(r) == preset]
            for preset in dict.fromkeys(presets)
        }
        settings[policy], found = compared(sweep, policy, runs, tuple(selection.SEEDS), "selection")
        records += found
        chosen[policy] = _choice(settings[policy])
    return Selection(settings, chosen, len(finished), len(planned), records)


def preset_of(request: RunRequest) -> str:
    """The preset of a selection (or confirmation) run: its variant, ``paper`` for the paper's."""
    return PAPER if request.variant.endswith(f"-{PAPER}") else request.variant


def compared(
    sweep: Sweep,
    policy: str,
    runs: dict[str, list[RunRequest]],
    seeds: tuple[int, ...],
    experiment: str,
) -> tuple[list[Setting], list[Record]]:
    """Each preset's setting from its finished ``runs`` (the paper's first), each compared
    with the paper's, and their records: finals, differences, then the aggregates.
    """
    found = [
        setting_of(sweep, policy, preset, requests, seeds, experiment)
        for preset, requests in runs.items()
    ]
    paper = found[0]
    records: list[Record] = []
    for one in found:
        one.final = final_records(one)
        records += list(one.final.values())
    for one in found[1:]:
        compare(one, paper)
        records += comparison_records(one)
    if paper.iqm is None and not paper.missing:  # no candidate whole yet, or none at all
        paper.iqm = aggregates.iqm({PAPER: matrix(paper)})[PAPER]
    records += comparison_records(paper)
    return found, records


def setting_of(
    sweep: Sweep,
    policy: str,
    preset: str,
    requests: list[RunRequest],
    seeds: tuple[int, ...] | None = None,
    experiment: str = "selection",
) -> Setting:
    """One setting's final success per task and seed, from its finished ``requests`` (on
    ``seeds``, the selection's unless given).
    """
    seeds = tuple(selection.SEEDS) if seeds is None else seeds
    finals: dict[str, dict[int, float]] = {}
    for request in sorted(requests, key=lambda r: r.seed):
        row = request.name.split("/")[1]
        finals.setdefault(row, {})[request.seed] = final_value(
            sweep.metrics(request), "eval_success_rate"
        )
        rates = sweep.sticky_rates(request)
        if rates is not None and STICKY_LEVEL in rates:
            finals.setdefault(Task(row, True).label, {})[request.seed] = rates[STICKY_LEVEL]
    return Setting(preset, policy, finals, seeds, experiment)


def compare(one: Setting, paper: Setting) -> None:
    """Fill ``one``'s paired differences from ``paper`` and, when both are whole, its
    aggregates across the tasks.
    """
    for task in tasks():
        mine, theirs = one.finals.get(task.label, {}), paper.finals.get(task.label, {})
        common = sorted(set(mine) & set(theirs))
        if common:
            values = [mine[seed] - theirs[seed] for seed in common]
            mean, low, high = mean_ci(values)
            one.differences[task.label] = Record(
                one.experiment,
                task.label,
                one.preset,
                f"{one.policy}: {one.preset}",
                "final success minus the paper's",
                mean,
                low,
                high,
                len(values),
            )
    if one.missing or paper.missing:
        return
    x, y = matrix(one), matrix(paper)
    one.iqm = aggregates.iqm({one.preset: x})[one.preset]
    if paper.iqm is None:  # the same bootstrap for every candidate: computed once
        paper.iqm = aggregates.iqm({PAPER: y})[PAPER]
    one.improvement = aggregates.improvement({one.preset: (x, y)})[one.preset]


def matrix(one: Setting) -> np.ndarray:
    """Runs x tasks: each selection seed's final success on each task."""
    return np.array(
        [[one.finals[t.label][seed] for t in tasks()] for seed in one.seeds], dtype=float
    )


def _choice(found: list[Setting]) -> str | None:
    candidates = found[1:]
    if any(c.qualifies is None for c in candidates):
        return None
    qualified = [c for c in candidates if c.qualifies and c.iqm is not None]
    if not qualified:
        return PAPER
    return max(qualified, key=lambda c: c.iqm.value if c.iqm else -1.0).preset


def final_records(one: Setting) -> dict[str, Record]:
    """Per task, the setting's final success over its finished seeds."""
    records = {}
    for task in tasks():
        values = list(one.finals.get(task.label, {}).values())
        if values:
            mean, low, high = mean_ci(values, bounds=RATE)
            records[task.label] = Record(
                one.experiment,
                task.label,
                one.preset,
                f"{one.policy}: {one.preset}",
                "final success",
                mean,
                low,
                high,
                len(values),
            )
    return records


def comparison_records(one: Setting) -> list[Record]:
    """Its paired differences and, once computed, its aggregates across the tasks."""
    records = list(one.differences.values())
    aggregated = (("iqm_final_success", one.iqm), ("probability_of_improvement", one.improvement))
    for metric, estimate in aggregated:
        if estimate is not None:
            records.append(
                Record(
                    one.experiment,
                    f"{len(tasks())} tasks",
                    one.preset,
                    f"{one.policy}: {one.preset}",
                    metric,
                    estimate.value,
                    estimate.low,
                    estimate.high,
                    len(one.seeds),
                )
            )
    return records
