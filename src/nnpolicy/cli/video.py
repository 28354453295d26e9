"""``nnpolicy video``: a video of a run's final policy."""

from __future__ import annotations

import argparse
from pathlib import Path

from nnpolicy.cli.common import Help, Subparsers, console, folder


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy video`` and its flags to the commands."""
    video = sub.add_parser(
        "video", help="write a video of a run's final policy", formatter_class=Help
    )
    video.add_argument("run", help="run folder")
    video.add_argument("--out", required=True, help=".mp4 or .gif file")
    video.add_argument(
        "--episodes", type=int, default=1, help="evaluation episodes, one after the other"
    )
    video.add_argument("--fps", type=int, default=30, help="frames per second")
    video.add_argument("--size", type=int, default=240, help="frame width and height")
    video.set_defaults(func=cmd_video)


def cmd_video(args: argparse.Namespace) -> None:
    """Write a video of a run's final policy."""
    from nnpolicy.watching import write_run_video

    path, outcomes = write_run_video(
        folder(args.run, "the run folder"),
        Path(args.out),
        episodes=args.episodes,
        fps=args.fps,
        size=args.size,
    )
    plural = "s" if args.episodes != 1 else ""
    console.print(
        f"wrote {path}: {args.episodes} evaluation episode{plural} ({', '.join(outcomes)})"
    )
