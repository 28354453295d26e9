"""The paper's experiments, run and reported: ``nnpolicy reproduce`` and ``nnpolicy report``.

The runs are ``nnpolicy.experiments``' (which knows nothing of reports) and the report is
``nnpolicy.analysis``' (which reads run files and runs nothing); this module puts the two
together, so that neither package imports the other's way round.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from nnpolicy.analysis import report
from nnpolicy.analysis.report import Filmer, write_report
from nnpolicy.experiments.filming import film_final_policies
from nnpolicy.experiments.paper_runs import PAPER_EXPERIMENTS, RunRequest, Scale
from nnpolicy.experiments.reproduce import export_runs, run_sweep

__all__ = ["export", "rebuild", "reproduce"]


def reproduce(
    out: Path,
    *,
    quick: bool = False,
    seeds: int | None = None,
    only: tuple[str, ...] = PAPER_EXPERIMENTS,
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    command: str = "nnpolicy reproduce",
    scale: Scale | None = None,
    force: bool = False,
    runs: Sequence[str] = (),
    frames: bool = True,
    on_plan: Callable[[list[RunRequest]], None] | None = None,
    on_start: Callable[[RunRequest], None] | None = None,
    on_done: Callable[[RunRequest], None] | None = None,
) -> Path:
    """Run every run the chosen experiments need (skipping finished ones), then write the
    report (``report.md``, ``summary.json``, figures) in ``out``; returns the report's path.

    The arguments are ``nnpolicy.experiments.reproduce.run_sweep``'s; ``frames=False`` films
    no final policy.
    """
    return run_sweep(
        out,
        quick=quick,
        seeds=seeds,
        only=only,
        workers=workers,
        backend=backend,
        ray_address=ray_address,
        command=command,
        scale=scale,
        force=force,
        runs=runs,
        on_plan=on_plan,
        on_start=on_start,
        on_done=on_done,
        then=lambda folder: write_report(folder, _filmer(folder) if frames else None),
    )


def _filmer(folder: Path) -> Filmer:
    """Films the final policies of the sweep in ``folder`` for the report's frame strips."""
    return lambda requests: film_final_policies(folder / "runs", requests)


def rebuild(folder: Path, frames: bool = True) -> Path:
    """Write the report of the sweep in ``folder`` again from its files; with ``frames``, the
    frame strips are filmed again from the runs' checkpoints (the only episodes it runs),
    without, those already in ``figures/`` are kept.
    """
    return report.rebuild(folder, _filmer(folder) if frames else None)


def export(sweep: Path, target: Path) -> Path:
    """Copy a sweep's plain results (no checkpoints) to ``target`` and write its report there.

    The copy can be committed; ``nnpolicy report TARGET --no-frames`` rebuilds the same
    ``summary.json`` from it anywhere. Returns the report's path.
    """
    return export_runs(sweep, target, then=lambda folder: write_report(folder))
