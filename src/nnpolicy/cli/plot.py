"""``nnpolicy plot``: evaluation success against iterations, for one or more runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from nnpolicy.cli.common import Help, Subparsers, console


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy plot`` and its flags to the commands."""
    plot = sub.add_parser(
        "plot", help="plot evaluation success against iterations", formatter_class=Help
    )
    plot.add_argument("runs", nargs="+", help="run folders")
    plot.add_argument("--out", default="success.png", help="PNG file to write")
    plot.add_argument("--title", default=None, help="figure title")
    plot.set_defaults(func=cmd_plot)


def cmd_plot(args: argparse.Namespace) -> None:
    """Plot evaluation success against iterations."""
    from nnpolicy.analysis.run_curves import plot_success

    out = plot_success([Path(run) for run in args.runs], Path(args.out), args.title)
    console.print(f"wrote {out}")
