"""The ablation study's report: ``ablations.md`` and one figure per task and policy.

Numbers come from the run folders only. Each variant is compared with the default on the same
seeds: its final success (mean of the last iterations), the per-seed difference from the
default, and whether the curve has flattened.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from nnpolicy.analysis import paper_values
from nnpolicy.analysis.stats import (
    FLAT_RULE,
    FLAT_WINDOW,
    INTERVALS,
    RATE,
    curve_band,
    final_value,
    flat_text,
    flatness,
    gain_bounds,
    interval_text,
    mean_ci,
)
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.ablations import Study, study_requests
from nnpolicy.experiments.backends import SEARCH_FILE
from nnpolicy.experiments.export import PlainFiles, export_folder
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.run_folder import CONFIG_FILE, read_metrics
from nnpolicy.files import write_json_atomic, write_text_atomic

if TYPE_CHECKING:
    from nnpolicy.experiments.diagnose import Diagnosis

STUDY_FILE = "study.json"
"""The command that made the study; a rebuild names it again."""


def _interval(values: list[float]) -> str:
    """A success rate's mean and interval (every plain interval here is one)."""
    return interval_text(*mean_ci(values, bounds=RATE), 3)


def _signed_interval(values: list[float]) -> str:
    return interval_text(*mean_ci(values), 3, signed=True)


def write_study_report(out: Path, study: Study, command: str) -> Path:
    """Write ``out/ablations.md`` and its figures from the runs in ``out/runs``."""
    groups: dict[tuple[str, str], dict[str, list[RunRequest]]] = defaultdict(dict)
    for request in study_requests(study):
        variant = request.variant.split("/", 1)[1]
        groups[(request.task, request.policy)].setdefault(variant, []).append(request)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Ablation study",
        "",
        f"Rebuilt with `{command}`. {study.seeds} seeds per setting; one iteration is "
        f"{study.train_episodes} training episodes then {study.eval_episodes} evaluation "
        "episodes. *Final* is the mean evaluation success of a run's last 3 iterations; the "
        f"table gives the mean over seeds with its {INTERVALS}, and *vs default* the "
        "mean per-seed difference from the default on the same seed. *Best single evaluation* "
        "is the highest of a run's per-iteration evaluations (100 episodes each), the figure a "
        "report of the best iteration would give. *Gain, last 5* is the "
        f"mean of the last {FLAT_WINDOW} iterations minus the {FLAT_WINDOW} before; {FLAT_RULE}.",
        "",
    ]
    found = False
    for (task, policy), variants in sorted(groups.items()):
        curves: dict[str, list[list[float]]] = {}
        for variant, requests in variants.items():
            ordered = sorted(requests, key=lambda r: r.seed)
            rows = [read_metrics(out / "runs" / r.name) for r in ordered]
            if all(len(run) >= r.iterations for run, r in zip(rows, ordered, strict=True)):
                common = min(len(run) for run in rows)  # seeds compared over the same iterations
                curves[variant] = [
                    [row["eval_success_rate"] for row in run[:common]] for run in rows
                ]
        if "default" not in curves:
            continue
        found = True
        repeat = variants["default"][0].config.action_repeat
        paper = paper_values.FIG2_FINAL_SUCCESS.get(
            (task, policy if repeat == 1 else f"{policy}-repeat{repeat}")
        )
        length = study.iterations[(task, policy)]  # where every variant is compared
        longest = {variant: max(len(c) for c in runs) for variant, runs in curves.items()}
        seeds = len(curves["default"])
        lines += [
            f"## {task}, {policy.upper()} ({length} iterations"
            + (f", {seeds} seeds" if seeds != study.seeds else "")
            + ")",
            "",
            f"The paper: {paper[0]:.2f} ({paper[1]})." if paper else "",
            "",
        ]
        longer = {v: n for v, n in longest.items() if v != "default" and n > length}
        if longer:
            named = ", ".join(f"{variant} to iteration {n}" for variant, n in longer.items())
            lines += [
                f"Some variants ran on ({named}); *final*, *vs default* and *best* compare them "
                f"at iteration {length} too, *gain* and *flat* read each run's whole curve.",
                "",
            ]
        if longest["default"] > length:
            at_end = [final_value_of(curve) for curve in curves["default"]]
            lines += [
                f"The default ran on to iteration {longest['default']}, to see where its curve "
                "flattens "
                f"(its final there: {_interval(at_end)}); *final*, *vs default* and *best* "
                f"compare every variant at iteration {length}, *gain* and *flat* read each "
                "run's whole curve.",
                "",
            ]
        lines += [
            "| variant | what changes | final | vs default | best single evaluation | gain, last 5 "
            "| flat |",
            "|---|---|---|---|---|---|---|",
        ]
        base = [final_value_of(curve[:length]) for curve in curves["default"]]
        questions = {
            a.variant: a.question for a in study.ablations if (a.task, a.policy) == (task, policy)
        }
        for variant, runs in curves.items():
            finals = [final_value_of(curve[:length]) for curve in runs]
            gains = [flatness(curve) for curve in runs]
            difference = (
                "—"
                if variant == "default"
                else _signed_interval([f - b for f, b in zip(finals, base, strict=True)])
            )
            if np.isnan(gains).any():
                gain_text, flat = "—", "—"
            else:
                gain_text = interval_text(*mean_ci(gains), 3, signed=True)
                flat = flat_text(*gain_bounds(gains))
            best = [float(max(curve[:length])) for curve in runs]
            lines.append(
                f"| {variant} | {questions[variant]} | {_interval(finals)} | {difference} | "
                f"{_interval(best)} | {gain_text} | {flat} |"
            )
        picture = figures / f"ablation_{task}_{policy}.png"
        _plot(curves, f"{task} {policy.upper()}", paper[0] if paper else None, picture)
        lines += ["", f"![{task} {policy}](figures/{picture.name})", ""]
        lines += _search_lines(out, variants.get("default", []))
        lines += _diagnosis_lines(out, task, policy, study)
    if not found:
        raise NNPolicyError(f"{out} holds no finished default run; nothing to report")
    path = out / "ablations.md"
    write_text_atomic(path, "\n".join(lines) + "\n")
    write_json_atomic(out / STUDY_FILE, {"command": command})
    return path


def _diagnosis_name(task: str, policy: str) -> str:
    return f"diagnosis_{task}_{policy}"


def write_diagnoses(
    out: Path, diagnosed: Iterable[tuple[RunRequest, Diagnosis, int]]
) -> list[Path]:
    """Write each diagnosis of a default run of seed 0 (``nnpolicy.experiments.diagnose.
    diagnose_study`` measures them: the run's request, its diagnosis, the iterations done).

    Writes the summary (``diagnoses/NAME.json``) and the figure (``figures/NAME.png``) that
    ``write_study_report`` shows; a copy of the study without checkpoints keeps them as files,
    and a run without its checkpoint (an exported one) keeps the diagnosis it has. Returns the
    figures.
    """
    from nnpolicy.analysis.diagnostics import write_diagnosis

    written = []
    for request, diagnosis, iterations in diagnosed:
        name = _diagnosis_name(request.task, request.policy)
        _, figure = write_diagnosis(
            diagnosis,
            out / "diagnoses" / f"{name}.json",
            out / "figures" / f"{name}.png",
            iterations=iterations,
            episodes=False,
        )
        written.append(figure)
    return written


def _search_lines(out: Path, requests: list[RunRequest]) -> list[str]:
    """Approximate against exact search on the same final policies, where the runs measured it."""
    from nnpolicy.experiments.backends import SEARCH_FILE

    checks = [
        json.loads(path.read_text())
        for path in (out / "runs" / r.name / SEARCH_FILE for r in sorted(requests, key=_seed))
        if path.is_file()
    ]
    if not checks:
        return []
    approximate = [c["approximate"]["success_rate"] for c in checks]
    exact = [c["exact"]["success_rate"] for c in checks]
    recalls = [c["index"].get("recall") for c in checks if c["index"].get("recall") is not None]
    keys = [c["keys"] for c in checks]
    return [
        f"**Search.** The final policies of the {len(checks)} default runs evaluated on the same "
        f"{checks[0]['episodes']} episodes with the index they ran with "
        f"({checks[0]['index']['backend']}) and with exact search over the same keys "
        f"({min(keys):,} to {max(keys):,} keys): approximate {_interval(approximate)}, exact "
        f"{_interval(exact)}, exact minus approximate "
        f"{_signed_interval([e - a for e, a in zip(exact, approximate, strict=True)])}"
        + (
            f"; the recall each index measured at its last build: {min(recalls):.3f} to "
            f"{max(recalls):.3f}."
            if recalls
            else "."
        ),
        "",
    ]


def _seed(request: RunRequest) -> int:
    return request.seed


def _diagnosis_lines(out: Path, task: str, policy: str, study: Study) -> list[str]:
    name = _diagnosis_name(task, policy)
    path = out / "diagnoses" / f"{name}.json"
    if not path.is_file():
        return []
    summary = json.loads(path.read_text())
    quartiles = ", ".join(
        f"{q['success_rate']:.2f}" for q in summary["success_by_key_distance_quartile"]
    )
    terciles = ", ".join(
        f"{q['success_rate']:.2f} ({q['from']:.3g} to {q['to']:.3g})"
        for q in summary["success_by_neighbour_return_tercile"]
    )
    drift = "; ".join(
        f"{outcome}: "
        + ", ".join(
            f"step {point['step']} {point['median']:.3g}"
            for point in summary[f"median_drift_{outcome}"]
        )
        for outcome in ("success", "failure")
        if summary.get(f"median_drift_{outcome}")
    )
    shares = summary["dimension_share"]
    top = sorted(range(len(shares)), key=lambda i: -shares[i])[:4]
    what = "drift from the stored episode's state" if policy == "nn1" else "distance to the key"
    lines = [
        f"**Diagnosis** of the default run of seed 0 after {summary['iterations']} "
        f"iterations, on {summary['episodes']} evaluation episodes (success "
        f"{summary['success_rate']:.2f}): success by key-distance quartile, nearest first: "
        f"{quartiles}; by the retrieved memory's stored return (tercile, lowest first): "
        f"{terciles}; median {what} by outcome: {drift}; the key dimensions that make up most "
        "of the retrieval distance: " + ", ".join(f"{i} ({shares[i]:.0%})" for i in top) + ".",
    ]
    if policy == "nn2" and "same_episode_share" in summary:
        lines[-1] += (
            f" {summary['same_episode_share']:.0%} of steps retrieve the tuple that follows the "
            "last step's in the same stored episode."
        )
    return [*lines, "", f"![diagnosis](figures/{name}.png)", ""]


def final_value_of(curve: list[float]) -> float:
    """A run's final evaluation success, as the paper's reproduction reports it."""
    return final_value([{"s": value} for value in curve], "s")


def _plot(
    curves: dict[str, list[list[float]]], title: str, paper: float | None, path: Path
) -> None:
    figure = Figure(figsize=(6.4, 4.0))
    axes = figure.subplots()
    for variant, runs in curves.items():
        mean, low, high = curve_band(runs, bounds=RATE)
        x = np.arange(1, len(mean) + 1)
        axes.plot(x, mean, label=variant, linewidth=2.0 if variant == "default" else 1.2)
        axes.fill_between(x, low, high, alpha=0.15)
    if paper is not None:
        axes.axhline(paper, color="black", linestyle="--", linewidth=1, label="the paper")
    axes.set_xlabel("iteration")
    axes.set_ylabel("evaluation success rate")
    axes.set_ylim(-0.02, 1.02)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    axes.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


STUDY_FILES = PlainFiles(
    files=("plan.json", "diagnoses/*.json", "figures/diagnosis_*.png"),
    run_files=(CONFIG_FILE, SEARCH_FILE),
    folders=("diagnoses", "figures"),
    run_needs=CONFIG_FILE,
)
"""A study's plain results: the plan, each run's config and search (and the metrics rows its
checkpoint vouches for), the diagnoses and their figures."""


def export_study(out: Path, target: Path, study: Study, command: str) -> Path:
    """Copy the study's plain results (``STUDY_FILES``, no checkpoints) to ``target`` and write
    its report there.

    What is copied is all the report is computed from: each run's ``config.json`` and the
    metrics rows its checkpoint vouches for, the plan, the diagnoses and the figures; so the
    copy can be committed and its report rebuilt anywhere with ``rebuild_study``.
    """
    from nnpolicy.experiments.reproduce import check_sweep_out

    return export_folder(
        out,
        target,
        STUDY_FILES,
        lambda folder: write_study_report(folder, study, command),
        runs=[f"runs/{request.name}" for request in study_requests(study)],
        what="the study",
        check=lambda: check_sweep_out(target),
    )


def rebuild_study(folder: Path, study: Study, command: str) -> Path:
    """Write the report of a study (or an exported copy) again from its files."""
    from nnpolicy.files import locked

    if not (folder / "plan.json").is_file():
        raise NNPolicyError(f"{folder} is not a study folder: it has no plan.json")
    command = recorded_command(folder, command)
    with locked(folder):
        return write_study_report(folder, study, command)


def recorded_command(folder: Path, command: str) -> str:
    """The command that made the study in ``folder``, as its ``study.json`` records it (not the
    one that rebuilds or exports it); ``command`` when it records none.
    """
    recorded = folder / STUDY_FILE
    if not recorded.is_file():
        return command
    try:
        return str(json.loads(recorded.read_text())["command"])
    except (json.JSONDecodeError, KeyError, TypeError):
        raise NNPolicyError(f"{recorded} is damaged; remove it to rebuild") from None
