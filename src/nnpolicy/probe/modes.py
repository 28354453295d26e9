"""What one call of ``nnpolicy probe`` does, and the rebuild of any probe folder's pages.

``probe_or_export`` chooses among probing one task, probing a suite, and exporting either
(``nnpolicy.probe.run.export_probe``, ``nnpolicy.probe.benchmark_suites.export_suite``), and
refuses the settings that do not go together. ``rebuild_probe`` redraws what a probe folder or
a suite's folder holds from its files alone, telling the two apart by those files: a probe
folder has a ``probe.json``, a suite's folder a probed folder for every task of one of
``SUITES``. Both return a ``Probed``: the page written and one verdict line per task.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.probe.benchmark_suites import (
    SUITES,
    SuiteTask,
    export_suite,
    probe_suite,
    suite_tasks,
    write_suite,
)
from nnpolicy.probe.card import verdict_line, write_card
from nnpolicy.probe.run import PROBE_FILE, Job, export_probe, probe


@dataclass(frozen=True)
class Probed:
    """A page written by a probe, an export or a rebuild, and the verdicts it holds."""

    page: str
    """``card`` for one task's card, ``table`` for a suite's table."""
    path: Path
    verdicts: tuple[str, ...]
    """One line per task: its verdict (a suite's lines start with the task's id)."""


def _card(path: Path) -> Probed:
    card = json.loads((path.parent / "card.json").read_text())
    return Probed("card", path, (verdict_line(card),))


def _table(path: Path) -> Probed:
    rows = json.loads((path.parent / "suite.json").read_text())["tasks"]
    return Probed("table", path, tuple(f"{row['env_id']}: {row['verdict']}" for row in rows))


def probe_or_export(
    out: Path,
    *,
    env_id: str | None = None,
    suite: str | None = None,
    export: Path | None = None,
    threshold: float | None = None,
    success: str = "return",
    env_kwargs: dict[str, Any] | None = None,
    on_task: Callable[[SuiteTask], None] | None = None,
    on_plan: Callable[[list[Job]], None] | None = None,
    on_done: Callable[[Job], None] | None = None,
    **settings: Any,
) -> Probed:
    """Probe ``env_id`` into ``out`` (``nnpolicy.probe.probe``), or every task of ``suite``
    into a folder each under ``out`` (``probe_suite``, ``on_task`` told of each); with
    ``export``, copy the finished probe (or suite) in ``out`` there instead, running nothing.

    ``settings`` are ``probe``'s budget, seeds, iterations, eval_episodes, sticky_episodes,
    ppo, workers, nn_options and preset. A suite sets each task, its threshold and its success
    itself, so ``env_id``, ``threshold``, ``success`` other than ``return`` and ``env_kwargs``
    are refused with one.
    """
    if suite is not None:
        tasks = suite_tasks(suite)
        given = [
            flag
            for flag, value in (
                ("--env", env_id),
                ("--threshold", threshold),
                ("--success", success if success != "return" else None),
                ("--env-kwargs", env_kwargs),
            )
            if value is not None
        ]
        if given:
            raise NNPolicyError(
                f"--suite sets each task and its success itself; leave out {', '.join(given)}"
            )
        if export is not None:
            return _table(export_suite(tasks, out, export))
        return _table(
            probe_suite(tasks, out, on_task=on_task, on_plan=on_plan, on_done=on_done, **settings)
        )
    if export is not None:
        return _card(export_probe(out, export))
    if not env_id:
        raise NNPolicyError(
            "nnpolicy probe needs --env ID, or --suite NAME (nnpolicy report DIR redraws a card "
            "from its files)"
        )
    path = probe(
        env_id,
        out,
        threshold=threshold,
        success=success,
        env_kwargs=env_kwargs,
        on_plan=on_plan,
        on_done=on_done,
        **settings,
    )
    return _card(path)


def suite_in(folder: Path) -> tuple[SuiteTask, ...] | None:
    """The tasks of the largest suite of ``SUITES`` whose every task ``folder`` holds probed
    (a folder of the task's name with a ``probe.json``), or None when it holds none.
    """
    found = [
        tasks
        for tasks in SUITES.values()
        if tasks and all((folder / task.folder / PROBE_FILE).is_file() for task in tasks)
    ]
    return max(found, key=len) if found else None


def is_probe(folder: Path) -> bool:
    """Whether ``folder`` holds a probe, or a suite's probes."""
    return (folder / PROBE_FILE).is_file() or suite_in(folder) is not None


def rebuild_probe(folder: Path) -> Probed:
    """Redraw the card of the probe in ``folder``, or every card and the table of the suite
    in it, from its files alone (an exported copy too).
    """
    if (folder / PROBE_FILE).is_file():
        return _card(write_card(folder))
    tasks = suite_in(folder)
    if tasks is None:
        raise NNPolicyError(
            f"{folder} holds no probe: no {PROBE_FILE}, nor the probed tasks of a suite"
        )
    for task in tasks:
        write_card(folder / task.folder)
    return _table(write_suite(tasks, folder))


def export_probed(folder: Path, target: Path) -> Probed:
    """Copy the finished probe (or suite) in ``folder`` to ``target`` without checkpoints, with
    its card (or every card and the table).
    """
    if (folder / PROBE_FILE).is_file():
        return _card(export_probe(folder, target))
    tasks = suite_in(folder)
    if tasks is None:
        raise NNPolicyError(
            f"{folder} holds no probe: no {PROBE_FILE}, nor the probed tasks of a suite"
        )
    return _table(export_suite(tasks, folder, target))
