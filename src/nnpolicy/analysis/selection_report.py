"""The report's selection section: the recommended presets' candidates beside the paper's."""

from __future__ import annotations

from nnpolicy.analysis.aggregates import Estimate
from nnpolicy.analysis.selection_records import (
    MARGIN,
    STICKY_LEVEL,
    Selection,
    Setting,
    tasks,
)
from nnpolicy.analysis.stats import INTERVALS, interval_text
from nnpolicy.experiments.selection import PAPER, SEEDS

NAMES = {"nn1": "NN-1", "nn2": "NN-2"}


def selection_section(result: Selection) -> str:
    """Per policy: final success per task, the paired differences, the aggregates, the choice."""
    parts = [
        "## The recommended presets: the selection\n\n"
        "Each candidate preset and the paper's variant, on the protocol's tasks and seeds "
        "(`docs/results/recommended/protocol.md`, `nnpolicy reproduce --only selection`). "
        f"*Final success* is the mean over seeds of a run's last iterations [{INTERVALS}]; the "
        f"sticky task is Sparse Reacher's final policies with a {STICKY_LEVEL:.0%} chance of "
        "repeating the previous action. A candidate qualifies when, on every task, "
        "the lower end of the 95% t-interval of its difference from the paper's variant "
        f"(paired by seed) is above -{MARGIN:g}; of those that qualify, the highest "
        "interquartile mean over the tasks is chosen (rliable, 95% stratified-bootstrap "
        "intervals; *P(better)* is the probability that a run of it ends above a run of the "
        f"paper's on the same task). {result.finished} of {result.planned} runs finished.\n"
    ]
    for policy, settings in result.settings.items():
        parts.append(_policy_part(policy, settings, result.chosen[policy]))
    return "\n".join(parts)


def _policy_part(policy: str, settings: list[Setting], chosen: str | None) -> str:
    name = NAMES[policy]
    shown = tasks()
    columns = "| setting | " + " | ".join(t.label for t in shown)
    header, rule = columns + " |", "|---|" + "---|" * len(shown)
    finals = [f"### {name}", "", "Final success:", "", header, rule]
    for one in settings:
        cells = [_mean_of(one, t.label) for t in shown]
        finals.append(f"| {_label(one)} | " + " | ".join(cells) + " |")
    differences = [
        "",
        "Minus the paper's, paired by seed, and across the tasks:",
        "",
        columns + " | IQM | P(better) | verdict |",
        rule + "---|---|---|",
    ]
    paper = settings[0]
    for one in settings[1:]:
        cells = [
            interval_text(d.mean, d.ci_low, d.ci_high, signed=True)
            if (d := one.differences.get(t.label)) is not None
            else "-"
            for t in shown
        ]
        differences.append(
            f"| {one.preset} | "
            + " | ".join(cells)
            + f" | {_estimate(one.iqm)} | {_estimate(one.improvement)} | {_verdict(one)} |"
        )
    differences.append(
        f"| {_label(paper)} | "
        + " | ".join("-" for _ in shown)
        + f" | {_estimate(paper.iqm)} | - | - |"
    )
    return "\n".join([*finals, *differences, "", _choice_line(name, settings, chosen), ""])


def _label(one: Setting) -> str:
    return f"the paper's {NAMES[one.policy]}" if one.preset == PAPER else one.preset


def _mean_of(one: Setting, task: str) -> str:
    record = one.final.get(task)
    if record is None:
        return "-"
    text = interval_text(record.mean, record.ci_low, record.ci_high)
    return text if record.seeds >= len(SEEDS) else f"{text} ({record.seeds} seeds)"


def _estimate(estimate: Estimate | None) -> str:
    return "-" if estimate is None else interval_text(estimate.value, estimate.low, estimate.high)


def _verdict(one: Setting) -> str:
    if one.qualifies is None:
        count = len(one.missing)
        return f"runs missing on {count} task" + ("s" if count > 1 else "")
    if one.qualifies:
        return "qualifies"
    # the protocol's promise: say where the interval's width, not a worse mean, rules it out
    reasons = [
        f"{task}" + (" (a mean no worse)" if one.differences[task].mean >= 0 else "")
        for task in one.ruled_out_by
    ]
    return "ruled out by " + ", ".join(reasons)


def _choice_line(name: str, settings: list[Setting], chosen: str | None) -> str:
    if chosen is None:
        open_ = [one for one in settings[1:] if one.qualifies is None]
        missing = sum(len(one.missing) for one in open_)
        return (
            f"**{name}: not decided.** {len(open_)} candidate"
            + (" is" if len(open_) == 1 else "s are")
            + f" neither ruled out nor complete ({missing} (setting, task) pairs lack a run); "
            "the choice is made once every candidate is one or the other."
        )
    if chosen == PAPER:
        line = f"**{name}: no candidate qualifies; the paper's {name} stays the recommendation.**"
    else:
        best = next(one for one in settings if one.preset == chosen)
        line = f"**{name}: {chosen} is chosen** (interquartile mean {_estimate(best.iqm)})."
    width = sum(
        one.differences[task].mean >= 0 for one in settings[1:] for task in one.ruled_out_by
    )
    if width:
        line += (
            f" {width} of the rulings above come with a mean no worse than the paper's (marked): "
            f"there the interval over {len(SEEDS)} seeds is too wide to show the candidate no "
            f"more than {MARGIN:g} worse, and the protocol's bound is kept, not relaxed."
        )
    skipped = sum(len(one.missing) for one in settings[1:] if one.qualifies is False)
    if skipped:
        line += (
            f" {skipped} (setting, task) pairs of ruled-out candidates have no runs: no result "
            "there could change the choice."
        )
    return line
