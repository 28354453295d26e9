"""Copying a folder's plain results (no checkpoints) for committing, then writing its report.

A sweep, a study and a probe export the same way (``export_folder``); what each copies is data,
a ``PlainFiles`` per kind (``nnpolicy.experiments.reproduce.SWEEP_FILES``,
``nnpolicy.analysis.ablation_report.STUDY_FILES``, ``nnpolicy.probe.run.PROBE_FILES``), and its
report writer is called on the copy.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.run_folder import (
    CHECKPOINT,
    METRICS_CSV,
    METRICS_JSONL,
    read_metrics,
    write_metrics,
)
from nnpolicy.files import locked

T = TypeVar("T")

LIGHT_FILES = (
    "config.json",
    "metrics.csv",
    "metrics.jsonl",
    "sticky.json",
    "search.json",
    "result.json",
    "evaluations.jsonl",
)
"""A run folder's plain files: its settings, metrics and results, without its checkpoint."""


@dataclass(frozen=True)
class PlainFiles:
    """The plain results of one kind of folder: all its report is computed from."""

    files: tuple[str, ...]
    """Glob patterns (or names) under the folder, each file they match copied."""
    run_files: tuple[str, ...]
    """Names copied from each run folder where present; ``metrics.jsonl`` is written with only
    the rows the run's checkpoint vouches for (the copy has no checkpoint), with its CSV view."""
    folders: tuple[str, ...] = ()
    """Folders made in the copy even when nothing is copied into them."""
    run_needs: str | None = None
    """A run folder without this file is not copied; with it, its metrics are always written
    (an empty table where it has none)."""
    every_run: bool = False
    """Each run folder is made in the copy even when nothing is copied into it."""


def export_folder(
    source: Path,
    target: Path,
    files: PlainFiles,
    then: Callable[[Path], T],
    *,
    runs: Iterable[str] = (),
    what: str = "the folder",
    check: Callable[[], None] | None = None,
) -> T:
    """Copy the plain results of ``source`` that ``files`` names to ``target``, then return
    ``then(target)`` (the kind's report writer), called while ``target`` is still locked.

    ``runs`` are the run folders (relative to ``source``) whose ``files.run_files`` are copied.
    ``target`` must be another folder than ``source`` (``what`` names the source in the
    refusal) and hold no checkpoint (an export, not a run's own folder) and no symbolic link;
    ``check`` refuses whatever else the kind refuses before anything is written. An earlier
    export in ``target`` is brought up to date: a file that ``files`` names at its top, or in a
    run folder that ``source`` has, is removed where ``source`` no longer has it (a run started
    again, a frame strip not filmed). A run folder that ``source`` lacks is left as the earlier
    export holds it, so that a sweep of a few runs merges into it; other files are left alone.
    """
    if target.resolve() == source.resolve():
        raise NNPolicyError(f"--export must name another folder than {what}")
    if check is not None:
        check()
    linked = next((path for path in target.rglob("*") if path.is_symlink()), None)
    if target.is_symlink() or linked is not None:
        # a link could lead the copy, and the removal of stale files, into a run's own folder
        raise NNPolicyError(
            f"--export {target} holds a symbolic link ({linked or target}); an export holds "
            "plain files only: name a new folder, or remove the link"
        )
    held = next(target.rglob(CHECKPOINT), None) if target.is_dir() else None
    if held is not None:
        raise NNPolicyError(
            f"--export {target} holds a checkpoint ({held}), so it is not an export; name a new "
            "folder or an earlier export"
        )
    target.mkdir(parents=True, exist_ok=True)
    with locked(target):
        for pattern in files.files:
            for stale in sorted(target.glob(pattern)):
                if stale.is_file() and not (source / stale.relative_to(target)).is_file():
                    stale.unlink()
            for path in sorted(source.glob(pattern)):
                if path.is_file():
                    copy = target / path.relative_to(source)
                    copy.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(path, copy)
        for folder in files.folders:
            (target / folder).mkdir(parents=True, exist_ok=True)
        for run in runs:
            _copy_run(source / run, target / run, files)
        return then(target)


def _copy_run(source: Path, copy: Path, files: PlainFiles) -> None:
    if not source.is_dir():
        return  # not in this sweep's folder: the earlier export's copy stands
    written = _copy_run_files(source, copy, files)
    for name in {*files.run_files, METRICS_JSONL, METRICS_CSV} - written:
        # an earlier export's, for a run that no longer has it
        (copy / name).unlink(missing_ok=True)


def _copy_run_files(source: Path, copy: Path, files: PlainFiles) -> set[str]:
    """Copy what ``files`` names of one run folder; the names written."""
    if files.run_needs is not None and not (source / files.run_needs).is_file():
        return set()
    if files.every_run:
        copy.mkdir(parents=True, exist_ok=True)
    written = set()
    for name in files.run_files:
        if name != METRICS_JSONL and (source / name).is_file():
            copy.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source / name, copy / name)
            written.add(name)
    if files.run_needs is not None or (source / METRICS_JSONL).is_file():
        # only the rows the checkpoint vouches for: the copy has no checkpoint
        copy.mkdir(parents=True, exist_ok=True)
        write_metrics(copy, read_metrics(source))
        written |= {METRICS_JSONL, METRICS_CSV}
    return written
