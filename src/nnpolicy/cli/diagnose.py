"""``nnpolicy diagnose``: what retrieval gives each evaluation episode of a run's policy."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from nnpolicy.cli.common import Help, Subparsers, console, folder


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy diagnose`` and its flags to the commands."""
    diagnose = sub.add_parser(
        "diagnose",
        help="what retrieval gives each evaluation episode of a run's policy",
        formatter_class=Help,
    )
    diagnose.add_argument("run", help="run folder")
    diagnose.add_argument("--episodes", type=int, default=200, help="evaluation episodes")
    diagnose.add_argument(
        "--out",
        default=None,
        help="folder for diagnosis.json and diagnosis.png (default: RUN/diagnosis)",
    )
    diagnose.set_defaults(func=cmd_diagnose)


def cmd_diagnose(args: argparse.Namespace) -> None:
    """Diagnose a run's saved policy: what retrieval gives each evaluation episode."""
    from nnpolicy.watching import diagnose_run

    run = folder(args.run, "the run folder")
    diagnosis, out = diagnose_run(run, args.episodes, Path(args.out) if args.out else None)
    summary = diagnosis.summary()
    table = Table(title=f"{summary['kind'].upper()} on {summary['env_id']}")
    for column in ("key distance", "success rate", "episodes"):
        table.add_column(column)
    for part in summary["success_by_key_distance_quartile"]:
        table.add_row(
            f"{part['from']:.3g} to {part['to']:.3g}",
            f"{part['success_rate']:.2f}",
            str(part["episodes"]),
        )
    console.print(table)
    console.print(f"success {summary['success_rate']:.3f}; files in {out}")
