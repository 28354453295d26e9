"""``nnpolicy evaluate``: a run's saved policy, at one or more sticky-action levels."""

from __future__ import annotations

import argparse

from rich.table import Table

from nnpolicy.cli.common import Help, Subparsers, console, folder, list_flag


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy evaluate`` and its flags to the commands."""
    evaluate = sub.add_parser(
        "evaluate",
        help="evaluate a run's saved policy",
        description="Evaluate a run's saved policy (noise off, buffer frozen) at each sticky "
        "level, print the table and add one line per level to the run's evaluations.jsonl.",
        formatter_class=Help,
    )
    evaluate.add_argument("run", help="run folder")
    evaluate.add_argument(
        "--episodes", type=int, default=100, help="evaluation episodes per sticky level"
    )
    list_flag(
        evaluate,
        "--sticky",
        float,
        (0.0,),
        "chances of repeating the previous action, comma-separated, e.g. 0,0.05,0.25,0.5",
        metavar="P,...",
    )
    evaluate.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args: argparse.Namespace) -> None:
    """Evaluate a run's saved policy, optionally with sticky actions."""
    from nnpolicy.experiments.run_folder import evaluate_run

    run = folder(args.run, "the run folder")
    result = evaluate_run(run, args.episodes, args.sticky)
    table = Table(title=f"{result.kind.upper()} on {result.env_id}, {result.episodes} episodes")
    for column in ("sticky p", "success rate", "mean return", "mean |a|"):
        table.add_column(column)
    for record in result.records:
        table.add_row(
            f"{record['sticky']:.2f}",
            f"{record['success_rate']:.3f}",
            f"{record['return_mean']:.3f}",
            f"{record['action_norm_mean']:.3f}",
        )
    console.print(table)
