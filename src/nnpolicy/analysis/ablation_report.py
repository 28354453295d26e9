"""The ablation study's report: ``ablations.md`` and one figure per task and policy.

Numbers come from the run folders only. Each variant is compared with the default on the same
seeds: its final success (mean of the last iterations), the per-seed difference from the
default, and whether the curve has flattened.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from nnpolicy.analysis import paper_values
from nnpolicy.analysis.stats import curve_band, final_value, mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.ablations import Study, study_requests
from nnpolicy.experiments.run_folder import read_metrics
from nnpolicy.experiments.suite import RunRequest
from nnpolicy.files import write_text_atomic

FLAT_WINDOW = 5
"""A curve is flat when its last ``FLAT_WINDOW`` iterations gain less than ``FLAT_GAIN`` over the
``FLAT_WINDOW`` before them (mean over seeds, with the interval including no gain)."""
FLAT_GAIN = 0.02


def flatness(curve: list[float], window: int = FLAT_WINDOW) -> float:
    """Mean of the last ``window`` values minus the mean of the ``window`` before (NaN if short)."""
    if len(curve) < 2 * window:
        return float("nan")
    return float(np.mean(curve[-window:]) - np.mean(curve[-2 * window : -window]))


def _interval(values: list[float]) -> str:
    mean, low, high = mean_ci(values)
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def _signed_interval(values: list[float]) -> str:
    mean, low, high = mean_ci(values)
    return f"{mean:+.3f} [{low:+.3f}, {high:+.3f}]"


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
        "table gives the mean over seeds with a 95% bootstrap interval, and *vs default* the "
        "mean per-seed difference from the default on the same seed. *Best single evaluation* "
        "is the highest of a run's per-iteration evaluations (100 episodes each), the figure a "
        "report of the best iteration would give. *Gain, last 5* is the "
        f"mean of the last {FLAT_WINDOW} iterations minus the {FLAT_WINDOW} before: a curve "
        f"counts as flat when it is below {FLAT_GAIN} and its interval includes 0.",
        "",
    ]
    found = False
    for (task, policy), variants in sorted(groups.items()):
        curves: dict[str, list[list[float]]] = {}
        for variant, requests in variants.items():
            rows = [
                read_metrics(out / "runs" / r.name) for r in sorted(requests, key=lambda r: r.seed)
            ]
            if all(len(r) >= study.iterations[(task, policy)] for r in rows):
                curves[variant] = [[row["eval_success_rate"] for row in run] for run in rows]
        if "default" not in curves:
            continue
        found = True
        paper = paper_values.FIG2_FINAL_SUCCESS.get((task, policy))
        lines += [
            f"## {task}, {policy.upper()} ({study.iterations[(task, policy)]} iterations)",
            "",
            f"The paper: {paper[0]:.2f} ({paper[1]})." if paper else "",
            "",
            "| variant | what changes | final | vs default | best single evaluation | gain, last 5 "
            "| flat |",
            "|---|---|---|---|---|---|---|",
        ]
        base = [final_value_of(curve) for curve in curves["default"]]
        questions = {
            a.variant: a.question for a in study.ablations if (a.task, a.policy) == (task, policy)
        }
        for variant, runs in curves.items():
            finals = [final_value_of(curve) for curve in runs]
            gains = [flatness(curve) for curve in runs]
            difference = (
                "—"
                if variant == "default"
                else _signed_interval([f - b for f, b in zip(finals, base, strict=True)])
            )
            if np.isnan(gains).any():
                gain_text, flat = "—", "—"
            else:
                mean, low, high = mean_ci(gains)
                gain_text = f"{mean:+.3f} [{low:+.3f}, {high:+.3f}]"
                flat = "yes" if abs(mean) < FLAT_GAIN and low <= 0.0 <= high else "no"
            best = [float(max(curve)) for curve in runs]
            lines.append(
                f"| {variant} | {questions[variant]} | {_interval(finals)} | {difference} | "
                f"{_interval(best)} | {gain_text} | {flat} |"
            )
        picture = figures / f"ablation_{task}_{policy}.png"
        _plot(curves, f"{task} {policy.upper()}", paper[0] if paper else None, picture)
        lines += ["", f"![{task} {policy}](figures/{picture.name})", ""]
    if not found:
        raise NNPolicyError(f"{out} holds no finished default run; nothing to report")
    path = out / "ablations.md"
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def final_value_of(curve: list[float]) -> float:
    """A run's final evaluation success, as the paper's reproduction reports it."""
    return final_value([{"s": value} for value in curve], "s")


def _plot(
    curves: dict[str, list[list[float]]], title: str, paper: float | None, path: Path
) -> None:
    figure = Figure(figsize=(6.4, 4.0))
    axes = figure.subplots()
    for variant, runs in curves.items():
        mean, low, high = curve_band(runs)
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
