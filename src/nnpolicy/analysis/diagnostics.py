"""Drawing and writing a diagnosis (``nnpolicy.experiments.diagnose`` measures it): the figure
of three panels and the JSON of its summary and episodes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from nnpolicy.experiments.diagnose import Diagnosis


def plot_diagnosis(diagnosis: Diagnosis, path: Path) -> Path:
    """Three panels: success by key distance, drift by outcome, and the key's dimensions."""
    summary = diagnosis.summary()
    figure = Figure(figsize=(12.0, 3.8))
    left, middle, right = figure.subplots(1, 3)
    quartiles = summary["success_by_key_distance_quartile"]
    left.bar(
        [f"{q['from']:.2g}-{q['to']:.2g}" for q in quartiles],
        [q["success_rate"] for q in quartiles],
        color="tab:blue",
    )
    left.set_ylim(0, 1.02)
    left.set_xlabel("key distance (equal-count bins)")
    left.set_ylabel("evaluation success rate")
    left.tick_params(axis="x", labelsize=7)
    for wanted, colour, label in ((True, "tab:green", "successes"), (False, "tab:red", "failures")):
        drifts = [e.drift for e in diagnosis.episodes if e.success == wanted and e.drift]
        if not drifts:
            continue
        longest = max(len(d) for d in drifts)
        matrix = np.full((len(drifts), longest), np.nan)
        for row, drift in enumerate(drifts):
            matrix[row, : len(drift)] = drift
        middle.plot(
            np.arange(1, longest + 1),
            np.nanmedian(matrix, axis=0),
            color=colour,
            label=f"{label} ({len(drifts)})",
        )
    middle.set_xlabel("step")
    middle.set_ylabel(
        "distance to the stored state" if diagnosis.kind == "nn1" else "distance to nearest key"
    )
    middle.set_title("median over episodes", fontsize=9)
    middle.legend(fontsize=8)
    shares = diagnosis.dimension_share
    right.bar(range(len(shares)), shares, color="tab:gray")
    right.set_xlabel("observation dimension")
    right.set_ylabel("share of the retrieval distance")
    figure.suptitle(
        f"{diagnosis.kind.upper()} on {diagnosis.env_id}: {summary['episodes']} evaluation "
        f"episodes, success {summary['success_rate']:.2f}",
        fontsize=10,
    )
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path


def write_diagnosis(
    diagnosis: Diagnosis,
    path: Path,
    figure: Path,
    *,
    iterations: int,
    episodes: bool = True,
) -> tuple[Path, Path]:
    """Write ``diagnosis`` as JSON at ``path`` and its figure at ``figure``, making their folders.

    The JSON is the summary with the diagnosed policy's ``iterations``; with ``episodes`` it is
    ``{"summary": ..., "episodes": [...]}``, every episode's diagnosis beside the summary (as
    ``Diagnosis.to_dict``). Returns both paths.
    """
    from nnpolicy.files import write_json_atomic

    summary = {**diagnosis.summary(), "iterations": iterations}
    data: dict[str, Any] = summary
    if episodes:
        data = {"summary": summary, "episodes": [dataclasses.asdict(e) for e in diagnosis.episodes]}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, data)
    return path, plot_diagnosis(diagnosis, figure)
