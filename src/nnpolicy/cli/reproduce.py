"""``nnpolicy reproduce``: the paper's experiments, run, then reported."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from nnpolicy.cli.common import Help, Subparsers, command_line, console, folder, list_flag

PAPER = ("fig2", "fig3", "fig4", "table1")
"""The paper's experiments (``nnpolicy.experiments.paper_runs.PAPER_EXPERIMENTS``)."""


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy reproduce`` and its flags to the commands."""
    reproduce = sub.add_parser(
        "reproduce",
        help="run the paper's experiments and write the report",
        description="Run every run the chosen experiments need, keeping those already finished "
        "in --out, then write the report (report.md, summary.json, figures). Stopped, the same "
        "command again continues; nnpolicy report FOLDER rebuilds the report alone from its files.",
        formatter_class=Help,
    )
    what = reproduce.add_argument_group("what to run")
    what.add_argument("--out", required=True, help="sweep folder (runs/, figures, report)")
    what.add_argument(
        "--quick", action="store_true", help="the same experiments, smaller: a few minutes"
    )
    what.add_argument(
        "--seeds", type=int, default=None, help="seeds per setting (default 5, or 2 with --quick)"
    )
    list_flag(
        what,
        "--only",
        str,
        PAPER,
        "experiments, comma-separated: the paper's fig2, fig3, fig4, table1, and beyond "
        "(options that go past the paper, each beside the paper's variant), selection "
        "(the recommended presets' candidates beside the paper's, as their protocol fixes) and "
        "confirmation (the recommended presets beside the paper's, seeds 5 on)",
        metavar="NAME,...",
    )
    what.add_argument(
        "--scale", default=None, help="JSON file with a custom sweep size (fields of Scale)"
    )
    list_flag(
        what,
        "--runs",
        str,
        (),
        "shell patterns over run names, comma-separated (fig2/SparseHalfCheetah/nn2*): run "
        "only those; the report still covers every run already in --out",
        metavar="PATTERN,...",
    )
    what.add_argument(
        "--force", action="store_true", help="discard runs in --out made with other settings"
    )
    how = reproduce.add_argument_group("where to run")
    how.add_argument("--workers", type=int, default=2, help="runs at a time")
    how.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="a local process pool, or Ray (nnpolicy[ray])",
    )
    how.add_argument("--ray-address", default=None, help="join this Ray cluster")
    how.add_argument(
        "--tensorboard",
        default=None,
        metavar="DIR",
        help="when the sweep ends, log every NN run's metrics as TensorBoard scalars, one "
        "sub-folder of DIR per run at its path under --out (nnpolicy[tensorboard])",
    )
    reproduce.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args: argparse.Namespace) -> None:
    """Run the paper's experiments and write the report."""
    from nnpolicy.experiments.paper_runs import scale_from_json
    from nnpolicy.reproduction import reproduce

    logs = None if args.tensorboard is None else folder(args.tensorboard, "--tensorboard")
    if logs is not None:
        from nnpolicy.tensorboard import require

        require()  # the extra, before any work
    state = {"done": 0, "runs": 0}
    running: set[str] = set()
    started = time.perf_counter()
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[counts]}"),
        TimeRemainingColumn(),
        console=console,
    ) as progress:
        bar = progress.add_task("reproduce", total=None, counts="planning")

        def show() -> None:
            left = state["runs"] - state["done"] - len(running)
            progress.update(
                bar, counts=f"{state['done']} done, {len(running)} running, {left} left"
            )

        def on_plan(requests: list) -> None:  # type: ignore[type-arg]
            state["runs"] = len(requests)
            progress.update(bar, total=sum(r.cost for r in requests))
            show()

        def on_start(request) -> None:  # type: ignore[no-untyped-def]
            running.add(request.name)
            show()

        def on_done(request) -> None:  # type: ignore[no-untyped-def]
            running.discard(request.name)
            state["done"] += 1
            progress.advance(bar, request.cost)
            show()

        scale = scale_from_json(Path(args.scale)) if args.scale else None
        report = reproduce(
            Path(args.out),
            scale=scale,
            quick=args.quick,
            seeds=args.seeds,
            only=args.only,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            command=command_line(args),
            force=args.force,
            runs=args.runs,
            on_plan=on_plan,
            on_start=on_start,
            on_done=on_done,
        )
    console.print(f"report: {report} ({time.perf_counter() - started:.0f} s)")
    if logs is not None:
        from nnpolicy.experiments.tensorboard_logs import log_runs

        written = log_runs(Path(args.out), logs)
        console.print(f"TensorBoard: {len(written)} runs in {logs}")
