"""``nnpolicy ablate``: the ablation study of the protocol's choices, run and reported."""

from __future__ import annotations

import argparse
from pathlib import Path

from nnpolicy.cli.common import Help, Subparsers, command_line, console, counting_progress, folder


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy ablate`` and its flags to the commands."""
    ablate = sub.add_parser(
        "ablate",
        help="run the ablation study of the protocol's choices and write ablations.md",
        description="Run every ablation not yet finished in --out, diagnose the default runs "
        "of seed 0 and write ablations.md. Stopped, the same command again continues; "
        "nnpolicy report FOLDER rebuilds the report alone from its files.",
        formatter_class=Help,
    )
    ablate.add_argument("--out", required=True, help="study folder (runs/, figures, report)")
    ablate.add_argument("--quick", action="store_true", help="2 seeds, 3 short iterations")
    ablate.add_argument("--workers", type=int, default=2, help="runs at a time")
    ablate.add_argument(
        "--export",
        default=None,
        help="then copy the plain results (no checkpoints) here and write the report there",
    )
    ablate.set_defaults(func=cmd_ablate)


def cmd_ablate(args: argparse.Namespace) -> None:
    """Run the ablation study and write its report."""
    from nnpolicy.analysis.ablation_report import export_study, write_study_report
    from nnpolicy.experiments.ablations import STUDIES, run_study
    from nnpolicy.watching import diagnose_study_runs

    study = STUDIES["quick" if args.quick else "full"]
    out = folder(args.out, "--out")
    with counting_progress("runs") as progress:
        bar = progress.add_task("ablations", total=None)
        run_study(
            out,
            study,
            workers=args.workers,
            on_plan=lambda requests: progress.update(bar, total=len(requests)),
            on_done=lambda request: progress.advance(bar),
        )
    diagnose_study_runs(out, study)
    command = command_line(args)
    if args.export:
        console.print(f"report: {export_study(out, Path(args.export), study, command)}")
    else:
        console.print(f"report: {write_study_report(out, study, command)}")
