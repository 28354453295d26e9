"""Any committed report rebuilt, or exported, from its folder: ``nnpolicy report FOLDER``.

Four commands write a report into a folder, and the folder's files tell which one did:

- ``sweep``: ``nnpolicy reproduce`` (``plan.json`` of the paper's runs; ``report.md``);
- ``study``: ``nnpolicy ablate`` (``plan.json`` of ablation runs only; ``ablations.md``);
- ``probe``: ``nnpolicy probe --env`` (``probe.json``; ``card.md``);
- ``suite``: ``nnpolicy probe --suite`` (a probed folder for every task of a suite; ``suite.md``).

``rebuild_report`` writes the report again from those files, running nothing; an exported copy
(no checkpoints) rebuilds as its source does. ``export_report`` copies the plain results to
another folder and writes the report there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from nnpolicy.errors import NNPolicyError

KINDS = ("sweep", "study", "probe", "suite")


@dataclass(frozen=True)
class Rebuilt:
    """The report written, what kind of folder it is in, and the lines worth showing."""

    kind: str
    path: Path
    lines: tuple[str, ...] = ()
    """A probe's verdict, or one per task of a suite; nothing for sweeps and studies."""


def report_kind(folder: Path) -> str:
    """Which of ``KINDS`` of report ``folder`` holds, from its files; refused when none."""
    from nnpolicy.experiments.ablations import is_study
    from nnpolicy.probe.modes import suite_in
    from nnpolicy.probe.run import PROBE_FILE

    if not folder.is_dir():
        raise NNPolicyError(f"{folder} is not a folder; name a sweep, study or probe folder")
    if (folder / PROBE_FILE).is_file():
        return "probe"
    if (folder / "plan.json").is_file():
        return "study" if is_study(folder) else "sweep"
    if suite_in(folder) is not None:
        return "suite"
    raise NNPolicyError(
        f"{folder} holds no report to rebuild: no plan.json (a sweep of nnpolicy reproduce or a "
        f"study of nnpolicy ablate), no {PROBE_FILE} (a probe) and no probed suite"
    )


def rebuild_report(folder: Path, *, frames: bool = True, command: str = "") -> Rebuilt:
    """Write the report in ``folder`` again from its files, whichever command made it.

    ``frames=False`` keeps a sweep's frame strips as drawn (no checkpoint is loaded); the
    other reports load none. A study's report names the command recorded in its
    ``study.json``, or ``command`` when it has none.
    """
    kind = report_kind(folder)
    if kind == "sweep":
        from nnpolicy.reproduction import rebuild

        return Rebuilt(kind, rebuild(folder, frames=frames))
    if kind == "study":
        from nnpolicy.analysis.ablation_report import rebuild_study
        from nnpolicy.experiments.ablations import study_of

        return Rebuilt(kind, rebuild_study(folder, study_of(folder), command))
    from nnpolicy.probe.modes import rebuild_probe

    probed = rebuild_probe(folder)
    return Rebuilt(kind, probed.path, probed.verdicts)


def export_report(folder: Path, target: Path, *, command: str = "") -> Rebuilt:
    """Copy the plain results (no checkpoints) of the report in ``folder`` to ``target`` and
    write the report there; the copy can be committed and rebuilt anywhere. A study's report
    names the command recorded in its ``study.json``, or ``command`` when it has none.
    """
    kind = report_kind(folder)
    if kind == "sweep":
        from nnpolicy.reproduction import export

        return Rebuilt(kind, export(folder, target))
    if kind == "study":
        from nnpolicy.analysis.ablation_report import export_study, recorded_command
        from nnpolicy.experiments.ablations import study_of

        study = study_of(folder)
        return Rebuilt(kind, export_study(folder, target, study, recorded_command(folder, command)))
    from nnpolicy.probe.modes import export_probed

    probed = export_probed(folder, target)
    return Rebuilt(kind, probed.path, probed.verdicts)
