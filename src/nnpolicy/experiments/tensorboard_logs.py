"""TensorBoard logs of every run folder under a sweep or probe folder (``nnpolicy[tensorboard]``).

``nnpolicy reproduce --tensorboard DIR`` and ``nnpolicy probe --tensorboard DIR`` log their runs
when they end: each run folder under the output folder gets a sub-folder of ``DIR`` at the same
relative path (``runs/nn1/seed0``, ...), written from its ``metrics.jsonl`` (the rows its
checkpoint vouches for), one scalar per metric at step = the iteration. A sub-folder is
rewritten whole each time, so running the command again gives the same logs, not doubled ones.
"""

from __future__ import annotations

from pathlib import Path

from nnpolicy.experiments.run_folder import CONFIG_FILE, is_run_folder, read_metrics
from nnpolicy.tensorboard import ScalarLog, clear, require


def run_folders(root: Path) -> list[Path]:
    """The run folders under ``root`` (``root`` itself included), in path order; hidden ones
    (a run being built or replaced) are left out.
    """
    found = []
    for config in root.rglob(CONFIG_FILE):
        relative = config.parent.relative_to(root)
        if not any(part.startswith(".") for part in relative.parts) and is_run_folder(
            config.parent
        ):
            found.append(config.parent)
    return sorted(found)


def log_runs(root: Path, logdir: Path) -> list[Path]:
    """Write the TensorBoard log of every run folder under ``root`` into ``logdir``.

    Returns the sub-folders written, one per run (at the run's path relative to ``root``).
    """
    require()
    written = []
    for folder in run_folders(root):
        target = logdir / folder.relative_to(root)
        target.mkdir(parents=True, exist_ok=True)
        clear(target)
        with ScalarLog(target) as log:
            log.write_rows(read_metrics(folder))
        written.append(target)
    return written


__all__ = ["log_runs", "run_folders"]
