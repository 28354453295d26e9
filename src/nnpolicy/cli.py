"""The ``nnpolicy`` command line: parses, calls the library, prints."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rich.console import Console
from rich.table import Table

from nnpolicy.errors import NNPolicyError

console = Console()


def cmd_envs(args: argparse.Namespace) -> None:
    """Print the registered tasks."""
    from nnpolicy.envs import TASKS

    table = Table(title="nnpolicy tasks")
    table.add_column("id", no_wrap=True)
    for column in ("sim", "obs", "act", "horizon", "success (reward 1)"):
        table.add_column(column)
    for task in TASKS:
        if task.paper_task or args.all:
            table.add_row(task.env_id, task.simulator, str(task.observation_size),
                          str(task.action_size), str(task.max_episode_steps), task.success)
    console.print(table)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="nnpolicy", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    envs = sub.add_parser("envs", help="list the tasks")
    envs.add_argument("--all", action="store_true", help="also the dense variants and PointMass")
    envs.set_defaults(func=cmd_envs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nnpolicy`` command."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except NNPolicyError as error:
        console.print(f"[red]error:[/red] {error}", highlight=False)
        return 2
    except KeyboardInterrupt:
        console.print("[yellow]interrupted[/yellow]")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
