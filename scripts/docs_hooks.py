"""MkDocs hooks: pages show the command line's own help, so the flags are written down once.

A line ``<!-- help: nnpolicy train -->`` in a page becomes the output of
``nnpolicy train --help``, taken from the parser that the command itself uses.
"""

from __future__ import annotations

import os
import re
from typing import Any

HELP = re.compile(r"^<!-- help: nnpolicy(?P<command>( [a-z]+)?) -->$", re.MULTILINE)


def _help(command: str) -> str:
    from nnpolicy.cli import build_parser

    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal's width
    try:
        parser = build_parser()
        if command:
            subparsers = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
            parser = subparsers[command]
        return parser.format_help()
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous


def on_page_markdown(markdown: str, **_: Any) -> str:
    """Replace each help marker by the help it names, as a code block."""
    return HELP.sub(lambda m: f"```text\n{_help(m['command'].strip())}```", markdown)
