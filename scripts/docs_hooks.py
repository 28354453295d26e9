"""MkDocs hooks: pages are filled from the code, so that nothing is written down twice.

A line ``<!-- help: nnpolicy train -->`` in a page becomes the output of
``nnpolicy train --help``, taken from the parser that the command itself uses. A line
``<!-- api: nnpolicy.policies config base -->`` becomes an API section (mkdocstrings' ``:::``)
for every module of the package (not its subpackages): the named ones first, then the others
in alphabetical order, so that a new module appears without being listed.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import re
from typing import Any

HELP = re.compile(r"^<!-- help: nnpolicy(?P<command>( [a-z]+)?) -->$", re.MULTILINE)
API = re.compile(r"^<!-- api: (?P<package>[\w.]+)(?P<first>( \w+)*) -->$", re.MULTILINE)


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


def _api(package: str, first: list[str]) -> str:
    path = importlib.import_module(package).__path__
    names = sorted(module.name for module in pkgutil.iter_modules(path) if not module.ispkg)
    ordered = first + [name for name in names if name not in first]
    return "\n\n".join(f"::: {package}.{name}" for name in ordered)


def on_page_markdown(markdown: str, **_: Any) -> str:
    """Replace each help marker by the help it names, and each API marker by its modules."""
    markdown = HELP.sub(lambda m: f"```text\n{_help(m['command'].strip())}```", markdown)
    return API.sub(lambda m: _api(m["package"], m["first"].split()), markdown)
