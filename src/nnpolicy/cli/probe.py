"""``nnpolicy probe``: how hard a task (or a suite) is without optimisation, its card."""

from __future__ import annotations

import argparse
import contextlib

from rich.markup import escape

from nnpolicy.cli.common import (
    Help,
    LateBar,
    Subparsers,
    console,
    env_kwargs,
    folder,
    json_object,
)


def add_parser(sub: Subparsers) -> None:
    """Add ``nnpolicy probe`` and its flags to the commands."""
    probe = sub.add_parser(
        "probe",
        help="how hard a task is without optimisation: its difficulty card",
        description="Run uniform random exploration, NN-1, NN-2 and (with nnpolicy[baselines]) "
        "PPO on one task, each within --budget environment steps of experience per seed, "
        "evaluate the final NN policies under sticky actions (p = 0, 0.05, 0.25, 0.5), and "
        "write the task's difficulty card (card.md, card.json, card.png) in --out. Run again "
        "with the same settings, it keeps what is done and resumes the rest; "
        "nnpolicy report DIR redraws a card (or a suite's cards and table) from its files.",
        formatter_class=Help,
    )
    what = probe.add_argument_group("what to probe")
    what.add_argument(
        "--env", metavar="ID", help="Gymnasium id of the task (required unless --suite)"
    )
    what.add_argument(
        "--suite",
        default=None,
        metavar="NAME",
        help="probe every task of this suite, each into a folder of its own under --out, with "
        "its own success threshold, and write suite.md beside published returns "
        "(dmc-sparse: five DeepMind Control sparse tasks, needs nnpolicy[dmc]; gymnasium: "
        "four Gymnasium tasks; benchmarks: both)",
    )
    what.add_argument(
        "--out", required=True, metavar="DIR", help="probe folder: runs/ and card.* (required)"
    )
    what.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="X",
        help="an episode succeeds when its return is >= this (--success return)",
    )
    what.add_argument(
        "--success",
        choices=("return", "info"),
        default="return",
        help="return: judged by --threshold; info: the task's info['is_success'] on a step",
    )
    what.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="a JSON object of keyword arguments for gymnasium.make",
    )
    budget = probe.add_argument_group("budget and evaluation")
    budget.add_argument(
        "--budget",
        type=int,
        default=100_000,
        metavar="STEPS",
        help="environment steps of experience per seed and method",
    )
    budget.add_argument("--seeds", type=int, default=5, metavar="N", help="seeds 0 to N-1")
    budget.add_argument(
        "--iterations",
        type=int,
        default=10,
        metavar="N",
        help="iterations the budget is split into, each followed by an evaluation; each "
        "explores within budget // iterations environment steps",
    )
    budget.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        metavar="N",
        help="evaluation episodes after each iteration",
    )
    budget.add_argument(
        "--sticky-episodes",
        type=int,
        default=20,
        metavar="N",
        help="episodes of each sticky-action evaluation of the final policies",
    )
    methods = probe.add_argument_group("methods and workers")
    methods.add_argument("--no-ppo", action="store_true", help="leave out the PPO reference")
    methods.add_argument(
        "--nn-options",
        default=None,
        metavar="JSON",
        help="NN config fields for NN-1 and NN-2, as `nnpolicy train` names them with _ for -, "
        'for example \'{"index": "hnsw", "history": 2}\' (the paper\'s defaults otherwise)',
    )
    methods.add_argument(
        "--preset",
        default="paper",
        metavar="NAME",
        help="run this preset's NN-1 and NN-2 (those it is made for) beside the paper's, in "
        "runs/NAME/, each with --nn-options over the preset's values; the card says which "
        "solved the task (paper: the paper's alone; the presets: nnpolicy train --help)",
    )
    methods.add_argument(
        "--workers", type=int, default=2, metavar="N", help="parts at a time (1: in-process)"
    )
    methods.add_argument(
        "--export",
        metavar="DIR",
        help="copy the finished probe's plain results (no checkpoints) here, with its card "
        "(with --suite: every task's, and the table), for committing; running nothing",
    )
    methods.add_argument(
        "--tensorboard",
        default=None,
        metavar="DIR",
        help="when the probe ends, log every NN run's metrics as TensorBoard scalars, one "
        "sub-folder of DIR per run at its path under --out (nnpolicy[tensorboard])",
    )
    probe.set_defaults(func=cmd_probe)


def cmd_probe(args: argparse.Namespace) -> None:
    """Probe a task or a suite (or export one) and print each task's verdict."""
    from nnpolicy.probe.modes import probe_or_export

    out = folder(args.out, "--out")
    logs = None if args.tensorboard is None else folder(args.tensorboard, "--tensorboard")
    if logs is not None:
        from nnpolicy.tensorboard import require

        require()  # the extra, before any work
    with contextlib.ExitStack() as stack:
        bar = LateBar(stack, "parts", f"probe {args.env}" if args.env else "probe")
        done = probe_or_export(
            out,
            env_id=args.env,
            suite=args.suite,
            export=None if args.export is None else folder(args.export, "--export"),
            threshold=args.threshold,
            success=args.success,
            env_kwargs=None if args.env_kwargs is None else env_kwargs(args.env_kwargs),
            budget=args.budget,
            seeds=args.seeds,
            iterations=args.iterations,
            eval_episodes=args.eval_episodes,
            sticky_episodes=args.sticky_episodes,
            ppo=not args.no_ppo,
            workers=args.workers,
            nn_options=json_object(args.nn_options, "--nn-options", '{"index": "hnsw"}'),
            preset=args.preset,
            on_task=lambda task: bar.describe(task.env_id),
            on_plan=lambda jobs: bar.plan(len(jobs)),
            on_done=lambda job: bar.advance(),
        )
    for line in done.verdicts:
        console.print(escape(line), highlight=False)
    console.print(f"{done.page}: {escape(str(done.path))}", highlight=False)
    if logs is not None:
        from nnpolicy.experiments.tensorboard_logs import log_runs

        written = log_runs(out, logs)
        console.print(f"TensorBoard: {len(written)} runs in {escape(str(logs))}", highlight=False)
