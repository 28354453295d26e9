"""What every command shares: the consoles, progress bars, one-line errors, the help format,
and the parsing of folders, JSON objects and list flags.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shlex
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from nnpolicy.errors import NNPolicyError

console = Console()
errors = Console(stderr=True)

Subparsers = argparse._SubParsersAction  # type: ignore[type-arg]


def counting_progress(unit: str, transient: bool = False) -> Progress:
    """A progress bar that counts done ``unit`` (episodes, runs, parts) against the total."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(unit),
        TimeRemainingColumn(),
        console=console,
        transient=transient,
    )


class LateBar:
    """A ``counting_progress`` bar that appears with the first plan, so that input refused
    before any work is planned shows no bar; ``stack`` closes it.
    """

    def __init__(self, stack: contextlib.ExitStack, unit: str, description: str) -> None:
        self.stack, self.unit, self.description = stack, unit, description
        self.progress: Progress | None = None
        self.task: Any = None

    def describe(self, description: str) -> None:
        """Name the next part of the work; its count starts again."""
        self.description = description
        if self.progress is not None:
            self.progress.update(self.task, description=description, completed=0, total=None)

    def plan(self, total: int) -> None:
        """Show the bar, counting to ``total``."""
        if self.progress is None:
            self.progress = self.stack.enter_context(counting_progress(self.unit))
            self.task = self.progress.add_task(self.description, total=total)
        else:
            self.progress.update(self.task, description=self.description, total=total)

    def advance(self) -> None:
        """One more done."""
        if self.progress is not None:
            self.progress.advance(self.task)


def print_error(message: str) -> None:
    """``message`` as one line on stderr."""
    # escaped: messages name pip extras, 'nnpolicy[baselines]', that rich would read as markup
    errors.print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)


class Parser(argparse.ArgumentParser):
    """argparse, with usage errors in one line on stderr (exit 2), like every other error."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` as one line and exit with code 2."""
        print_error(f"{self.prog}: {message} (see {self.prog} --help)")
        raise SystemExit(2)


class CommaList(argparse.Action):
    """A list flag: its values comma-separated in one argument (``--sticky 0,0.05,0.5``).

    Given again, the flag adds to the list; the first one replaces the default. Each part is
    converted by ``item`` (str, int, float) and a part that is not one is a usage error.
    """

    def __init__(
        self,
        option_strings: Sequence[str],
        dest: str,
        item: Callable[[str], Any] = str,
        default: Sequence[Any] = (),
        **kwargs: Any,
    ) -> None:
        super().__init__(option_strings, dest, default=tuple(default), **kwargs)
        self.item = item

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        """Add the comma-separated ``values`` to the list (the first time, in the default's
        place).
        """
        earlier = getattr(namespace, self.dest, None)
        items = [] if earlier is None or earlier is self.default else list(earlier)
        for part in str(values).split(","):
            if not part.strip():
                continue
            try:
                items.append(self.item(part.strip()))
            except ValueError:
                kind = getattr(self.item, "__name__", "list")
                raise argparse.ArgumentError(
                    self, f"invalid {kind} value: {part.strip()!r}"
                ) from None
        setattr(namespace, self.dest, tuple(items))


class Help(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in the help of every optional flag that has one; required flags say so; a
    list flag's default comma-separated, as it is written.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if isinstance(action, CommaList) and "(default" not in (action.help or ""):
            shown = ",".join(
                f"{value:g}" if isinstance(value, float) else str(value) for value in action.default
            )
            return f"{action.help} (default: {shown or 'none'})"
        if action.required or action.default is None or isinstance(action, CommaList):
            return action.help
        return super()._get_help_string(action)


def list_flag(
    group: argparse._ActionsContainer,
    name: str,
    item: Callable[[str], Any],
    default: Sequence[Any],
    help: str,
    metavar: str,
) -> None:
    """Add the list flag ``name`` (see ``CommaList``) to a parser or argument group."""
    group.add_argument(
        name, action=CommaList, item=item, default=default, help=help, metavar=metavar
    )


def folder(text: str, flag: str) -> Path:
    """The folder a flag names, refused when the text is empty."""
    if not text.strip():
        raise NNPolicyError(f"{flag} is empty; name a folder, e.g. {flag} runs/reacher")
    return Path(text)


def json_object(text: str | None, flag: str, example: str) -> dict[str, object]:
    """The JSON object a flag was given ({} for none), refused with ``example`` otherwise."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise NNPolicyError(f"{flag} must be a JSON object: {error}") from None
    if not isinstance(value, dict):
        raise NNPolicyError(f"{flag} must be a JSON object, for example '{example}'")
    return value


def env_kwargs(text: str | None) -> dict[str, object]:
    """The keyword arguments for ``gymnasium.make`` given to ``--env-kwargs``."""
    return json_object(text, "--env-kwargs", '{"sparse": false}')


def command_line(args: argparse.Namespace) -> str:
    """The command line as typed (``nnpolicy`` and its arguments, shell-quoted), for the
    reports and tables that record what made them.
    """
    return " ".join(["nnpolicy", *(shlex.quote(arg) for arg in args.argv)])
