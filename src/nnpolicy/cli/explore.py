"""``nnpolicy explore``: the chance that one pure-exploration episode reaches the goal."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from nnpolicy.cli.common import (
    Help,
    Subparsers,
    command_line,
    console,
    counting_progress,
    list_flag,
)


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy explore`` and its flags to the commands."""
    explore = sub.add_parser(
        "explore",
        help="the chance that one exploring episode reaches the goal, per kind of exploration",
        description="Before any learning: the chance that one pure-exploration episode reaches "
        "the goal, for uniform random actions (the paper's empty buffer), the same held, and "
        "each noise process alone around the centre action (sigma 0.2 and 1), with 95% Wilson "
        "intervals. Episode k is drawn as training episode k % 100 of iteration k // 100.",
        formatter_class=Help,
    )
    list_flag(
        explore,
        "--env",
        str,
        (),
        "task ids, comma-separated (default: the five paper tasks)",
        metavar="ID,...",
    )
    explore.add_argument("--episodes", type=int, default=200, help="episodes per cell")
    list_flag(
        explore,
        "--task-episodes",
        str,
        (),
        "episodes per cell for some tasks instead, comma-separated",
        metavar="ID=N,...",
    )
    explore.add_argument("--seed", type=int, default=0, help="the runs' seed")
    explore.add_argument(
        "--threshold", type=float, default=1.0, help="success: return >= this (tau)"
    )
    explore.add_argument(
        "--out", default=None, help="also write this .md file and the .json beside it"
    )
    explore.set_defaults(func=cmd_explore)


def cmd_explore(args: argparse.Namespace) -> None:
    """Print (and write) the chance that one pure-exploration episode reaches the goal."""
    from nnpolicy.analysis.exploration import write_table
    from nnpolicy.experiments.exploration import KINDS, episode_counts, exploration_table

    env_ids, counts = episode_counts(args.env, args.episodes, args.task_episodes, args.out)
    with counting_progress("cells", transient=True) as progress:
        bar = progress.add_task("exploring", total=len(env_ids) * len(KINDS))
        table = exploration_table(
            env_ids,
            counts,
            seed=args.seed,
            threshold=args.threshold,
            on_cell=lambda env_id, kind, cell: progress.advance(bar),
        )
    shown = Table(title=f"P(one exploring episode reaches return >= {args.threshold:g}), 95% CI")
    shown.add_column("exploration")
    for env_id, task in table["tasks"].items():
        shown.add_column(f"{env_id.removeprefix('nnpolicy/')} ({task['episodes']})")
    for kind in KINDS:
        shown.add_row(
            kind.label,
            *(
                f"{c['rate']:.3f} [{c['low']:.2f}, {c['high']:.2f}]"
                for c in (task["cells"][kind.name] for task in table["tasks"].values())
            ),
        )
    console.print(shown)
    if args.out:
        written = write_table(table, Path(args.out), command_line(args))
        console.print(f"wrote {written[0]} and {written[1]}")
