"""``nnpolicy report``: any committed report rebuilt from its folder's files, or exported."""

from __future__ import annotations

import argparse

from rich.markup import escape

from nnpolicy.cli.common import Help, Subparsers, command_line, console, folder


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy report`` and its flags to the commands."""
    report = sub.add_parser(
        "report",
        help="rebuild a report from its folder's files: a sweep, a study or a probe",
        description="Write the report in FOLDER again from its files, running nothing: a sweep "
        "of nnpolicy reproduce (report.md, summary.json), a study of nnpolicy ablate "
        "(ablations.md), a probe of nnpolicy probe (card.md) or a probed suite (every card "
        "and suite.md). Which one FOLDER holds is read from its files (plan.json, probe.json, "
        "the suite's task folders). An exported copy rebuilds as its source does.",
        formatter_class=Help,
    )
    report.add_argument(
        "folder", metavar="FOLDER", help="folder written by nnpolicy reproduce, ablate or probe"
    )
    report.add_argument(
        "--export",
        default=None,
        metavar="DIR",
        help="copy the plain results (no checkpoints) here and write the report there, for "
        "committing",
    )
    report.add_argument(
        "--no-frames",
        action="store_true",
        help="a sweep's frame strips kept as drawn (no checkpoint is loaded; the other reports "
        "load none)",
    )
    report.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> None:
    """Rebuild the report in a folder from its files, or export its plain results."""
    from nnpolicy.reports import export_report, rebuild_report

    source = folder(args.folder, "the report's folder")
    if args.export is not None:
        done = export_report(source, folder(args.export, "--export"), command=command_line(args))
    else:
        done = rebuild_report(source, frames=not args.no_frames, command=command_line(args))
    for line in done.lines:
        console.print(escape(line), highlight=False)
    label = {"probe": "card", "suite": "table"}.get(done.kind, "report")
    console.print(f"{label}: {escape(str(done.path))}", highlight=False)
