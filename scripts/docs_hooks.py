"""MkDocs hooks: pages are filled from the code, so that nothing is written down twice.

A line ``<!-- help: nnpolicy train -->`` in a page becomes the output of
``nnpolicy train --help``, taken from the parser that the command itself uses. A line
``<!-- api: nnpolicy.policies config base -->`` becomes an API section (mkdocstrings' ``:::``)
for every module of the package (not its subpackages): the named ones first, then the others
in alphabetical order, so that a new module appears without being listed. A line
``<!-- options: exploration -->`` becomes the table of the options of that section of
``nnpolicy.policies.config.OPTIONS`` (``the paper's protocol``, or an option group's title),
``<!-- options -->`` the table of every option: flag, Python field, default and help, read from
the config's field metadata as ``nnpolicy train --help`` is.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import pkgutil
import re
from typing import Any

HELP = re.compile(r"^<!-- help: nnpolicy(?P<command>( [a-z]+)?) -->$", re.MULTILINE)
API = re.compile(r"^<!-- api: (?P<package>[\w.]+)(?P<first>( \w+)*) -->$", re.MULTILINE)
OPTIONS = re.compile(r"^<!-- options(: (?P<section>[^>]*?))? -->$", re.MULTILINE)


def _help(command: str) -> str:
    from nnpolicy.cli import build_parser

    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal's width
    try:
        parser = build_parser()
        if command:
            subparsers = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
            parser = subparsers[command]  # type: ignore[index]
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


def _python_fields(cls: type | None = None) -> dict[str, str]:
    """Each flag name of ``NNConfig``'s options, and the Python field that holds it.

    A leaf is ``Class.field``; a flag that turns a group on without being one of its fields
    (``empty_buffer``) is the field that holds the group.
    """
    from nnpolicy.policies.config import NNConfig
    from nnpolicy.policies.options import flag_of

    cls = cls or NNConfig
    found: dict[str, str] = {}
    for f in dataclasses.fields(cls):
        if "group" not in f.metadata:
            found[flag_of(f)] = f"{cls.__name__}.{f.name}"
            continue
        switch = f.metadata.get("switch")
        if switch is not None and switch[2] is not None:
            found[switch[0]] = f"{cls.__name__}.{f.name}"
        found.update(_python_fields(f.metadata["group"]))
    return found


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _default(value: Any) -> str:
    return "unset" if value is None else f"`{value}`"


def _options(section: str | None) -> str:
    from nnpolicy.policies.config import OPTIONS

    sections = list(dict.fromkeys(option.section for option in OPTIONS))
    if section is not None and section not in sections:
        raise ValueError(f"<!-- options: {section} -->: no such section; the sections: {sections}")
    fields = _python_fields()
    rows = [
        f"| `--{o.flag.replace('_', '-')}` | `{fields[o.flag]}` | {_default(o.default)} | "
        f"{_cell(o.help)} |"
        for o in OPTIONS
        if section is None or o.section == section
    ]
    head = "| flag | Python field | default | what it does |\n|---|---|---|---|\n"
    return head + "\n".join(rows)


def on_page_markdown(markdown: str, **_: Any) -> str:
    """Replace each help, API and options marker by the help, modules or table it names."""
    markdown = HELP.sub(lambda m: f"```text\n{_help(m['command'].strip())}```", markdown)
    markdown = OPTIONS.sub(lambda m: _options(m["section"]), markdown)
    return API.sub(lambda m: _api(m["package"], m["first"].split()), markdown)
