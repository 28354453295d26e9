"""``nnpolicy envs``: the registered tasks."""

from __future__ import annotations

import argparse

from rich.table import Table

from nnpolicy.cli.common import Help, Subparsers, console


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy envs`` and its flags to the commands."""
    envs = sub.add_parser("envs", help="list the tasks", formatter_class=Help)
    envs.add_argument("--all", action="store_true", help="also the dense variants and PointMass")
    envs.set_defaults(func=cmd_envs)


def cmd_envs(args: argparse.Namespace) -> None:
    """Print the registered tasks."""
    from nnpolicy.envs import TASKS

    table = Table(title="nnpolicy tasks")
    table.add_column("id", no_wrap=True)
    for column in ("sim", "obs", "act", "horizon", "success (reward 1)"):
        table.add_column(column)
    for task in TASKS:
        if task.paper_task or args.all:
            table.add_row(
                task.env_id,
                task.simulator,
                str(task.observation_size),
                str(task.action_size),
                str(task.max_episode_steps),
                task.success,
            )
    console.print(table)
