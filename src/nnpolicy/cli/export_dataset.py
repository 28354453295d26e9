"""``nnpolicy export-dataset``: a run's stored episodes as a local Minari dataset."""

from __future__ import annotations

import argparse

from rich.markup import escape

from nnpolicy.cli.common import Help, Subparsers, console, folder


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy export-dataset`` and its flags to the commands."""
    export = sub.add_parser(
        "export-dataset",
        help="write a run's stored episodes as a Minari dataset",
        description="Write the episodes a run's checkpoint stores (its buffer: observations, "
        "actions, rewards) as a local Minari dataset, with the environment's spec (so that "
        "minari.load_dataset(ID).recover_environment() makes it), each episode's reset seed, "
        "and the policy's success rule and threshold in its metadata (nnpolicy[minari]).",
        formatter_class=Help,
    )
    export.add_argument("run", help="run folder")
    export.add_argument(
        "--id",
        required=True,
        dest="dataset_id",
        metavar="ID",
        help="the dataset's Minari id, (namespace/)name-vN, e.g. nnpolicy/reacher-nn1-v0 "
        "(required)",
    )
    export.add_argument(
        "--datasets",
        default=None,
        metavar="DIR",
        help="the folder of local Minari datasets (default: $MINARI_DATASETS_PATH, else "
        "~/.minari/datasets)",
    )
    export.add_argument("--description", default=None, help="the dataset's description")
    export.add_argument("--author", default=None, help="the dataset's author")
    export.add_argument("--author-email", default=None, help="the author's email")
    export.add_argument(
        "--code-permalink", default=None, help="a link to the code that made the dataset"
    )
    export.set_defaults(func=cmd_export_dataset)


def cmd_export_dataset(args: argparse.Namespace) -> None:
    """Export a run's buffer as a Minari dataset and say where it went."""
    from nnpolicy.experiments.run_folder import CHECKPOINT, locked_run
    from nnpolicy.policies import NNPolicy
    from nnpolicy.policies.datasets import minari_module

    minari_module()  # the extra, before anything is read
    run = folder(args.run, "the run folder")
    with locked_run(run):
        policy = NNPolicy.load(run / CHECKPOINT)
        path = policy.export_dataset(
            args.dataset_id,
            datasets_path=args.datasets,
            description=args.description,
            author=args.author,
            author_email=args.author_email,
            code_permalink=args.code_permalink,
        )
    console.print(
        f"{policy.buffer.episodes} episodes ({policy.buffer.steps:,} steps) of "
        f"{policy.kind.upper()} on {escape(policy.env_id)} -> Minari dataset "
        f"{escape(args.dataset_id)}: {escape(str(path))}",
        highlight=False,
    )
