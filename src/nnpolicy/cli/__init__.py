"""The ``nnpolicy`` command line: parses, calls the library, prints.

One module per command (``envs``, ``train``, ``evaluate``, ...), each with ``add_parser`` and
its ``cmd_`` function; what they share is in ``common``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from nnpolicy.cli import (
    ablate,
    diagnose,
    envs,
    evaluate,
    explore,
    export_dataset,
    plot,
    probe,
    report,
    reproduce,
    train,
    video,
)
from nnpolicy.cli.common import Parser, errors, print_error
from nnpolicy.errors import NNPolicyError

__all__ = ["build_parser", "main"]

COMMANDS = (
    envs,
    train,
    evaluate,
    plot,
    reproduce,
    report,
    video,
    diagnose,
    ablate,
    probe,
    explore,
    export_dataset,
)
"""The commands' modules, in the order ``nnpolicy --help`` lists them."""

DESCRIPTION = """\
Nearest-neighbour policies for continuous control: NN-1 replays the stored successful
episode whose initial state is nearest to the new one, NN-2 takes at every step the action of
the nearest stored state history. Train them on any Gymnasium task with a continuous action
space (the paper's five sparse tasks are built in), evaluate and plot the runs, and reproduce
the paper's experiments.
"""

EPILOG = """\
examples:
  nnpolicy envs
  nnpolicy train --env nnpolicy/SparseReacher-v0 --policy nn1 --iterations 30 --out runs/r1
  nnpolicy evaluate runs/r1 --sticky 0,0.05,0.25,0.5
  nnpolicy reproduce --out runs/paper --quick
  nnpolicy report runs/paper
  nnpolicy export-dataset runs/r1 --id nnpolicy/reacher-nn1-v0

Every error is one line on stderr, with exit code 2. `nnpolicy COMMAND --help` lists a
command's flags with their defaults; a list flag takes its values comma-separated.
"""

RESUME_HINTS = {
    "train": "the same command with --resume continues",
    "reproduce": "the same command again continues the sweep",
    "ablate": "the same command again continues the study",
    "probe": "the same command again continues the probe",
}
"""How to go on from what a stopped command saved (the commands that save as they go)."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = Parser(
        prog="nnpolicy",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("nnpolicy")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        from nnpolicy import __version__

        return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nnpolicy`` command: 0 on success, 2 on bad input, 130 if stopped."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as stop:  # --help, or a usage error already reported in one line
        return int(stop.code or 0)
    args.argv = argv  # for the commands that record the command line that made their files
    try:
        args.func(args)
    except NNPolicyError as error:
        print_error(str(error))
        return 2
    except OSError as error:  # the file system refused (permissions, a full disk, ...)
        where = f": {error.filename}" if error.filename else ""
        print_error(f"{error.strerror or error}{where}")
        return 2
    except KeyboardInterrupt:
        going_on = RESUME_HINTS.get(args.command)
        saved = f": finished iterations are saved; {going_on}" if going_on else ""
        errors.print(f"[yellow]interrupted{saved}[/yellow]")
        return 130
    return 0
