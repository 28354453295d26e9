"""The paper's experiments, run and reported: ``nnpolicy reproduce`` and ``nnpolicy report``.

The runs are ``nnpolicy.experiments``' (which knows nothing of reports) and the report is
``nnpolicy.analysis``' (which reads run files and runs nothing); this module puts the two
together, so that neither package imports the other's way round.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from nnpolicy.analysis import aggregates, report
from nnpolicy.analysis.report import Filmer, write_report
from nnpolicy.experiments.filming import film_final_policies
from nnpolicy.experiments.reproduce import SweepOptions, export_runs, run_sweep

__all__ = ["SweepOptions", "export", "rebuild", "reproduce"]


def reproduce(
    out: Path,
    options: SweepOptions | None = None,
    *,
    frames: bool = True,
    **changes: Any,
) -> Path:
    """Run every run the chosen experiments need (skipping finished ones), then write the
    report (``report.md``, ``summary.json``, figures) in ``out``; returns the report's path.

    ``options`` (``nnpolicy.experiments.reproduce.SweepOptions``, its defaults without it)
    says what to run and how; ``changes`` are fields of it to set
    (``reproduce(out, quick=True, workers=4)``), an unknown name refused. ``frames=False``
    films no final policy.
    """
    chosen = dataclasses.replace(options or SweepOptions(), **changes)
    aggregates.require()
    return run_sweep(
        out, chosen, then=lambda folder: write_report(folder, _filmer(folder) if frames else None)
    )


def _filmer(folder: Path) -> Filmer:
    """Films the final policies of the sweep in ``folder`` for the report's frame strips."""
    return lambda requests: film_final_policies(folder / "runs", requests)


def rebuild(folder: Path, frames: bool = True) -> Path:
    """Write the report of the sweep in ``folder`` again from its files; with ``frames``, the
    frame strips are filmed again from the runs' checkpoints (the only episodes it runs),
    without, those already in ``figures/`` are kept.
    """
    aggregates.require()
    return report.rebuild(folder, _filmer(folder) if frames else None)


def export(sweep: Path, target: Path) -> Path:
    """Copy a sweep's plain results (no checkpoints) to ``target`` and write its report there.

    The copy can be committed; ``nnpolicy report TARGET --no-frames`` rebuilds the same
    ``summary.json`` from it anywhere. Returns the report's path.
    """
    aggregates.require()
    return export_runs(sweep, target, then=lambda folder: write_report(folder))
