"""The ``nnpolicy`` command line: parses, calls the library, prints."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from nnpolicy.errors import NNPolicyError

console = Console()
errors = Console(stderr=True)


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


def cmd_envs(args: argparse.Namespace) -> None:
    """Print the registered tasks."""
    from nnpolicy.envs import TASKS

    table = Table(title="nnpolicy tasks")
    table.add_column("id", no_wrap=True)
    for column in ("sim", "obs", "act", "horizon", "success (reward 1)"):
        table.add_column(column)
    for task in TASKS:
        if task.paper_task or args.all:
            table.add_row(
                task.env_id,
                task.simulator,
                str(task.observation_size),
                str(task.action_size),
                str(task.max_episode_steps),
                task.success,
            )
    console.print(table)


def _env_kwargs(text: str | None) -> dict[str, object]:
    return _json_object(text, "--env-kwargs", '{"sparse": false}')


def _json_object(text: str | None, flag: str, example: str) -> dict[str, object]:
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


METRICS_SHOWN = (
    ("iteration", "iter", "{:.0f}"),
    ("eval_success_rate", "eval succ", "{:.2f}"),
    ("eval_return_mean", "eval ret", "{:.2f}"),
    ("train_success_rate", "train succ", "{:.2f}"),
    ("buffer_size", "buffer", "{:.0f}"),
    ("action_norm_mean", "|a|", "{:.3f}"),
    ("env_steps", "env steps", "{:,.0f}"),
    ("wall_time_s", "s", "{:.1f}"),
)


def _folder(text: str, flag: str) -> Path:
    if not text.strip():
        raise NNPolicyError(f"{flag} is empty; name a folder, e.g. {flag} runs/reacher")
    return Path(text)


def cmd_train(args: argparse.Namespace) -> None:
    """Train an NN policy into a run folder."""
    from nnpolicy.experiments.run_folder import RunSpec, continue_training, open_run
    from nnpolicy.policies import NNConfig

    folder = _folder(args.out, "--out")
    given = {name: getattr(args, name) for name in args.defaults if hasattr(args, name)}
    values = {**args.defaults, **given}
    config = NNConfig(**{field.name: values[field.name] for field in dataclasses.fields(NNConfig)})
    spec = RunSpec(
        args.env, values["policy"], config, values["iterations"], _env_kwargs(values["env_kwargs"])
    )
    explicit = {"env_id", *given} - {"iterations"}  # --env is required, so always explicit
    with open_run(folder, spec, resume=args.resume, force=args.force, explicit=explicit) as run:
        spec, policy = run.spec, run.policy
        remaining = max(0, spec.iterations - policy.iterations_done)
        per_iteration = spec.config.train_episodes + spec.config.eval_episodes
        console.print(
            f"[bold]{spec.policy.upper()}[/bold] on {spec.env_id}, seed {spec.config.seed}: "
            f"{policy.iterations_done} of {spec.iterations} iterations done -> {folder}"
        )
        widths = [max(len(label), 7) for _, label, _ in METRICS_SHOWN]
        console.print(
            "  ".join(
                f"{label:>{w}s}" for (_, label, _), w in zip(METRICS_SHOWN, widths, strict=True)
            )
        )
        with counting_progress("episodes", transient=True) as progress:
            bar = progress.add_task("training", total=remaining * per_iteration)

            def on_iteration(metrics: dict[str, float]) -> None:
                progress.console.print(
                    "  ".join(
                        f"{fmt.format(metrics[key]):>{w}s}"
                        for (key, _, fmt), w in zip(METRICS_SHOWN, widths, strict=True)
                    )
                )

            continue_training(
                run,
                on_iteration=on_iteration,
                on_episodes=lambda count: progress.advance(bar, count),
            )
    console.print(
        f"done: {policy.iterations_done} iterations, buffer {policy.buffer_units()} "
        f"({policy.buffer.episodes} episodes); files in {folder}"
    )


def cmd_evaluate(args: argparse.Namespace) -> None:
    """Evaluate a run's saved policy, optionally with sticky actions."""
    from nnpolicy.experiments.run_folder import CHECKPOINT, append_evaluations, locked_run
    from nnpolicy.policies import NNPolicy
    from nnpolicy.validation import POSITIVE, PROBABILITY, check_value

    check_value(args.episodes, POSITIVE, "--episodes")
    for sticky in args.sticky:
        check_value(sticky, PROBABILITY, "--sticky")
    folder = _folder(args.run, "the run folder")
    with locked_run(folder):
        policy = NNPolicy.load(folder / CHECKPOINT)
        table = Table(title=f"{policy.kind.upper()} on {policy.env_id}, {args.episodes} episodes")
        for column in ("sticky p", "success rate", "mean return", "mean |a|"):
            table.add_column(column)
        records = []
        for sticky in args.sticky:
            result = policy.evaluate(args.episodes, sticky=sticky)
            table.add_row(
                f"{sticky:.2f}",
                f"{result.success_rate:.3f}",
                f"{result.return_mean:.3f}",
                f"{result.action_norm_mean:.3f}",
            )
            records.append(
                {
                    "sticky": sticky,
                    "episodes": args.episodes,
                    "success_rate": result.success_rate,
                    "return_mean": result.return_mean,
                    "action_norm_mean": result.action_norm_mean,
                    "iterations_done": policy.iterations_done,
                }
            )
        append_evaluations(folder, records)
    console.print(table)


def cmd_plot(args: argparse.Namespace) -> None:
    """Plot evaluation success against iterations."""
    from nnpolicy.analysis.plots import plot_success

    out = plot_success([Path(run) for run in args.runs], Path(args.out), args.title)
    console.print(f"wrote {out}")


def _comma_list(text: str) -> tuple[str, ...]:
    """The non-empty parts of a comma-separated option, stripped."""
    return tuple(part.strip() for part in text.split(",") if part.strip())


def cmd_reproduce(args: argparse.Namespace) -> None:
    """Run the paper's experiments and write the report."""
    import shlex
    import time

    from nnpolicy.experiments.suite import scale_from_json
    from nnpolicy.reproduction import reproduce

    only = _comma_list(args.only)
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

        command = "nnpolicy " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        scale = scale_from_json(Path(args.scale)) if args.scale else None
        report = reproduce(
            Path(args.out),
            scale=scale,
            quick=args.quick,
            seeds=args.seeds,
            only=only,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            command=command,
            force=args.force,
            runs=_comma_list(args.runs),
            on_plan=on_plan,
            on_start=on_start,
            on_done=on_done,
        )
    console.print(f"report: {report} ({time.perf_counter() - started:.0f} s)")


def cmd_report(args: argparse.Namespace) -> None:
    """Rebuild a sweep's report from its files, or export its plain results."""
    from nnpolicy.reproduction import export, rebuild

    sweep = Path(args.sweep)
    if args.export:
        path = export(sweep, Path(args.export))
    else:
        path = rebuild(sweep, frames=not args.no_frames)
    console.print(f"report: {path}")


def cmd_video(args: argparse.Namespace) -> None:
    """Write a video of a run's final policy."""
    from nnpolicy.analysis.frames import episode_frames, write_video
    from nnpolicy.experiments.run_folder import CHECKPOINT, read_spec
    from nnpolicy.policies import NNPolicy
    from nnpolicy.validation import Field, check_value

    check_value(args.episodes, Field("int", minimum=1, maximum=1000), "--episodes")
    check_value(args.fps, Field("int", minimum=1, maximum=1000), "--fps")
    check_value(args.size, Field("int", minimum=16, maximum=4096), "--size")
    if Path(args.out).suffix.lower() not in (".mp4", ".gif"):
        raise NNPolicyError(f"--out must end in .mp4 or .gif, got {args.out!r}")
    folder = _folder(args.run, "the run folder")
    read_spec(folder)
    policy = NNPolicy.load(folder / CHECKPOINT)
    frames, outcomes = [], []
    for number in range(args.episodes):
        episode, success = episode_frames(policy, number, size=args.size)
        frames.extend(episode)
        outcomes.append("success" if success else "failure")
    path = write_video(frames, Path(args.out), fps=args.fps)
    plural = "s" if args.episodes != 1 else ""
    console.print(
        f"wrote {path}: {args.episodes} evaluation episode{plural} ({', '.join(outcomes)})"
    )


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
  nnpolicy evaluate runs/r1 --sticky 0 0.05 0.25 0.5
  nnpolicy reproduce --out runs/paper --quick

Every error is one line on stderr, with exit code 2. `nnpolicy COMMAND --help` lists a
command's flags with their defaults.
"""


def _flag(
    parser: argparse.ArgumentParser,
    defaults: dict[str, Any],
    name: str,
    default: Any,
    help: str,
    **kwargs: Any,
) -> None:
    """A flag whose absence stays visible after parsing: its default is applied afterwards.

    ``--resume`` refuses a flag given on purpose that contradicts the stored run, so the parser
    must tell a flag left out from one given with its default value.
    """
    dest = name.replace("-", "_")
    defaults[dest] = default
    shown = "unset" if default is None else default
    text = f"{help.rstrip('.')} (default: {shown})".replace("%", "%%")
    if "metavar" not in kwargs and kwargs.get("choices") is None:
        kwargs["metavar"] = {int: "N", float: "X"}.get(kwargs.get("type", str), "TEXT")
    parser.add_argument(f"--{name}", dest=dest, default=argparse.SUPPRESS, help=text, **kwargs)


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in the help of every optional flag that has one; required flags say so."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or action.default is None:
            return action.help
        return super()._get_help_string(action)


def _add_train_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from nnpolicy.policies.config import CONFIG_FIELDS, POLICY_KINDS, NNConfig, field_docs

    train = sub.add_parser(
        "train",
        help="train NN-1 or NN-2 into a run folder",
        description="Train NN-1 or NN-2 into a run folder: each iteration collects training "
        "episodes (noise on, buffer growing), then evaluates (noise off, buffer frozen), then "
        "appends its metrics and checkpoints the policy.",
        formatter_class=_Help,
    )
    defaults: dict[str, Any] = {}
    train.add_argument(
        "--env",
        required=True,
        help="Gymnasium id of the task (required), e.g. nnpolicy/SparseReacher-v0 (any id with "
        "a Box action space)",
    )
    train.add_argument(
        "--out", required=True, help="Run folder to create, or to continue (required)"
    )
    _flag(
        train,
        defaults,
        "policy",
        "nn1",
        "NN-1 (nn1): replay the stored episode with the nearest initial state; NN-2 (nn2): every "
        "step, the action of the nearest stored state history",
        choices=POLICY_KINDS,
    )
    _flag(
        train,
        defaults,
        "iterations",
        20,
        "Iterations in all (with --resume, the new target when it is higher)",
        type=int,
    )
    docs = field_docs(NNConfig)
    types = {"int": int, "float": float, "str": str}
    for field in dataclasses.fields(NNConfig):
        rule = CONFIG_FIELDS[field.name]
        _flag(
            train,
            defaults,
            field.name.replace("_", "-"),
            field.default,
            docs.get(field.name, field.name.replace("_", " ")),
            type=types[rule.kind],
            choices=rule.choices,
        )
    _flag(
        train,
        defaults,
        "env-kwargs",
        None,
        "A JSON object of keyword arguments for gymnasium.make, e.g. '{\"sparse\": false}'",
    )
    train.add_argument(
        "--resume",
        action="store_true",
        help="Continue the run in --out with its stored settings; a flag given here that "
        "contradicts them is refused",
    )
    train.add_argument(
        "--force", action="store_true", help="Replace the run that --out holds, from scratch"
    )
    train.set_defaults(func=cmd_train, defaults=defaults)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(
        prog="nnpolicy",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    envs = sub.add_parser("envs", help="list the tasks", formatter_class=_Help)
    envs.add_argument("--all", action="store_true", help="also the dense variants and PointMass")
    envs.set_defaults(func=cmd_envs)
    _add_train_parser(sub)
    evaluate = sub.add_parser(
        "evaluate", help="evaluate a run's saved policy", formatter_class=_Help
    )
    evaluate.add_argument("run", help="run folder")
    evaluate.add_argument(
        "--episodes", type=int, default=100, help="evaluation episodes per sticky level"
    )
    evaluate.add_argument(
        "--sticky",
        type=float,
        nargs="+",
        default=[0.0],
        help="chances of repeating the previous action, e.g. 0 0.05 0.25 0.5",
    )
    evaluate.set_defaults(func=cmd_evaluate)
    plot = sub.add_parser(
        "plot", help="plot evaluation success against iterations", formatter_class=_Help
    )
    plot.add_argument("runs", nargs="+", help="run folders")
    plot.add_argument("--out", default="success.png", help="PNG file to write")
    plot.add_argument("--title", default=None, help="figure title")
    plot.set_defaults(func=cmd_plot)
    reproduce = sub.add_parser(
        "reproduce",
        help="run the paper's experiments and write the report",
        formatter_class=_Help,
    )
    reproduce.add_argument("--out", required=True, help="sweep folder (runs/, figures, report)")
    reproduce.add_argument(
        "--quick", action="store_true", help="the same experiments, smaller: a few minutes"
    )
    reproduce.add_argument(
        "--seeds", type=int, default=None, help="seeds per setting (default 5, or 2 with --quick)"
    )
    reproduce.add_argument(
        "--only",
        default="fig2,fig3,fig4,table1",
        help="comma-separated experiments: the paper's fig2, fig3, fig4, table1, and beyond "
        "(options that go past the paper, each beside the paper's variant)",
    )
    reproduce.add_argument(
        "--scale", default=None, help="JSON file with a custom sweep size (fields of Scale)"
    )
    reproduce.add_argument("--workers", type=int, default=2, help="runs at a time")
    reproduce.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="a local process pool, or Ray (nnpolicy[ray])",
    )
    reproduce.add_argument("--ray-address", default=None, help="join this Ray cluster")
    reproduce.add_argument(
        "--force", action="store_true", help="discard runs in --out made with other settings"
    )
    reproduce.add_argument(
        "--runs",
        default="",
        help="comma-separated shell patterns over run names (fig2/SparseHalfCheetah/nn2*): run "
        "only those; the report still covers every run already in --out",
    )
    reproduce.set_defaults(func=cmd_reproduce)
    report = sub.add_parser(
        "report", help="rebuild a sweep's report from its files", formatter_class=_Help
    )
    report.add_argument("sweep", help="folder written by nnpolicy reproduce")
    report.add_argument(
        "--export",
        default=None,
        help="copy the plain results (no checkpoints) here and report there",
    )
    report.add_argument(
        "--no-frames",
        action="store_true",
        help="keep the frame strips as drawn (no checkpoint is loaded)",
    )
    report.set_defaults(func=cmd_report)
    video = sub.add_parser(
        "video", help="write a video of a run's final policy", formatter_class=_Help
    )
    video.add_argument("run", help="run folder")
    video.add_argument("--out", required=True, help=".mp4 or .gif file")
    video.add_argument(
        "--episodes", type=int, default=1, help="evaluation episodes, one after the other"
    )
    video.add_argument("--fps", type=int, default=30, help="frames per second")
    video.add_argument("--size", type=int, default=240, help="frame width and height")
    video.set_defaults(func=cmd_video)
    _add_study_parsers(sub)
    _add_probe_parser(sub)
    _add_explore_parser(sub)
    return parser


def cmd_diagnose(args: argparse.Namespace) -> None:
    """Diagnose a run's saved policy: what retrieval gives each evaluation episode."""
    from nnpolicy.analysis.diagnostics import diagnose, plot_diagnosis
    from nnpolicy.experiments.run_folder import CHECKPOINT, locked_run
    from nnpolicy.files import write_json_atomic
    from nnpolicy.policies import NNPolicy

    folder = _folder(args.run, "the run folder")
    out = Path(args.out) if args.out else folder / "diagnosis"
    with locked_run(folder):
        diagnosis = diagnose(NNPolicy.load(folder / CHECKPOINT), args.episodes)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "diagnosis.json", diagnosis.to_dict())
        plot_diagnosis(diagnosis, out / "diagnosis.png")
    summary = diagnosis.summary()
    table = Table(title=f"{summary['kind'].upper()} on {summary['env_id']}")
    for column in ("key distance", "success rate", "episodes"):
        table.add_column(column)
    for part in summary["success_by_key_distance_quartile"]:
        table.add_row(
            f"{part['from']:.3g} to {part['to']:.3g}",
            f"{part['success_rate']:.2f}",
            str(part["episodes"]),
        )
    console.print(table)
    console.print(f"success {summary['success_rate']:.3f}; files in {out}")


def cmd_ablate(args: argparse.Namespace) -> None:
    """Run the ablation study and write its report (or rebuild the report from its files)."""
    from nnpolicy.analysis.ablation_report import (
        export_study,
        rebuild_study,
        write_diagnoses,
        write_study_report,
    )
    from nnpolicy.experiments.ablations import FULL_STUDY, QUICK_STUDY, run_study

    study = QUICK_STUDY if args.quick else FULL_STUDY
    out = _folder(args.out, "--out")
    command = "nnpolicy ablate" + (" --quick" if args.quick else "") + f" --out {args.out}"
    if args.rebuild:
        console.print(f"report: {rebuild_study(out, study, command + ' --rebuild')}")
        return
    with counting_progress("runs") as progress:
        bar = progress.add_task("ablations", total=None)
        run_study(
            out,
            study,
            workers=args.workers,
            on_plan=lambda requests: progress.update(bar, total=len(requests)),
            on_done=lambda request: progress.advance(bar),
        )
    write_diagnoses(out, study)
    if args.export:
        command += f" --export {args.export}"
        console.print(f"report: {export_study(out, Path(args.export), study, command)}")
    else:
        console.print(f"report: {write_study_report(out, study, command)}")


def _add_study_parsers(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    diagnose = sub.add_parser(
        "diagnose",
        help="what retrieval gives each evaluation episode of a run's policy",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    diagnose.add_argument("run", help="run folder")
    diagnose.add_argument("--episodes", type=int, default=200, help="evaluation episodes")
    diagnose.add_argument(
        "--out", default=None, help="folder for diagnosis.json and diagnosis.png (RUN/diagnosis)"
    )
    diagnose.set_defaults(func=cmd_diagnose)
    ablate = sub.add_parser(
        "ablate",
        help="run the ablation study of the protocol's choices and write ablations.md",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ablate.add_argument("--out", required=True, help="study folder (runs/, figures, report)")
    ablate.add_argument("--quick", action="store_true", help="2 seeds, 3 short iterations")
    ablate.add_argument("--workers", type=int, default=2, help="runs at a time")
    ablate.add_argument(
        "--export",
        default=None,
        help="then copy the plain results (no checkpoints) here and write the report there",
    )
    ablate.add_argument(
        "--rebuild",
        action="store_true",
        help="only write the report of --out again from its files (an exported copy too)",
    )
    ablate.set_defaults(func=cmd_ablate)


def cmd_explore(args: argparse.Namespace) -> None:
    """Print (and write) the chance that one pure-exploration episode reaches the goal."""
    from nnpolicy.analysis.exploration import KINDS, exploration_table, write_table
    from nnpolicy.envs import TASKS
    from nnpolicy.validation import POSITIVE, check_value

    env_ids = args.env or [task.env_id for task in TASKS if task.paper_task]
    check_value(args.episodes, POSITIVE, "--episodes")
    if args.out and Path(args.out).suffix != ".md":
        raise NNPolicyError(f"--out {args.out} must name a .md file (the JSON goes beside it)")
    counts = dict.fromkeys(env_ids, args.episodes)
    for item in args.task_episodes or []:
        env_id, _, number = item.rpartition("=")
        if env_id not in counts or not number.isdigit() or int(number) < 1:
            raise NNPolicyError(
                f"--task-episodes {item!r} must be ID=N for a task measured here and N >= 1, "
                f"e.g. {env_ids[0]}=50"
            )
        counts[env_id] = int(number)
    command = " ".join(
        [
            "nnpolicy explore",
            *(f"--env {env_id}" for env_id in args.env or []),
            f"--episodes {args.episodes}",
            *(f"--task-episodes {item}" for item in args.task_episodes or []),
            *([f"--seed {args.seed}"] if args.seed else []),
            *([f"--threshold {args.threshold:g}"] if args.threshold != 1.0 else []),
            *([f"--out {args.out}"] if args.out else []),
        ]
    )
    with counting_progress("cells", transient=True) as progress:
        bar = progress.add_task("exploring", total=len(env_ids) * len(KINDS))
        table = exploration_table(
            env_ids,
            counts,
            seed=args.seed,
            threshold=args.threshold,
            on_cell=lambda env_id, kind, cell: progress.advance(bar),
        )
    shown = Table(title=f"P(one exploring episode reaches return >= {args.threshold:g}), 95% CI")
    shown.add_column("exploration")
    for env_id, task in table["tasks"].items():
        shown.add_column(f"{env_id.removeprefix('nnpolicy/')} ({task['episodes']})")
    for kind in KINDS:
        shown.add_row(
            kind.label,
            *(
                f"{c['rate']:.3f} [{c['low']:.2f}, {c['high']:.2f}]"
                for c in (task["cells"][kind.name] for task in table["tasks"].values())
            ),
        )
    console.print(shown)
    if args.out:
        written = write_table(table, Path(args.out), command)
        console.print(f"wrote {written[0]} and {written[1]}")


def _add_explore_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    explore = sub.add_parser(
        "explore",
        help="the chance that one exploring episode reaches the goal, per kind of exploration",
        description="Before any learning: the chance that one pure-exploration episode reaches "
        "the goal, for uniform random actions (the paper's empty buffer), the same held, and "
        "each noise process alone around the centre action (sigma 0.2 and 1), with 95% Wilson "
        "intervals. Episode k is drawn as training episode k % 100 of iteration k // 100.",
        formatter_class=_Help,
    )
    explore.add_argument(
        "--env",
        action="append",
        default=None,
        help="task id, repeatable (default: the five paper tasks)",
    )
    explore.add_argument("--episodes", type=int, default=200, help="episodes per cell")
    explore.add_argument(
        "--task-episodes",
        action="append",
        default=None,
        metavar="ID=N",
        help="episodes per cell for one task instead, repeatable",
    )
    explore.add_argument("--seed", type=int, default=0, help="the runs' seed")
    explore.add_argument(
        "--threshold", type=float, default=1.0, help="success: return >= this (tau)"
    )
    explore.add_argument(
        "--out", default=None, help="also write this .md file and the .json beside it"
    )
    explore.set_defaults(func=cmd_explore)


def _probe_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The settings a probe of one task and a probe of a suite both take from the flags."""
    return {
        "budget": args.budget,
        "seeds": args.seeds,
        "iterations": args.iterations,
        "eval_episodes": args.eval_episodes,
        "sticky_episodes": args.sticky_episodes,
        "ppo": not args.no_ppo,
        "workers": args.workers,
        "nn_options": _json_object(args.nn_options, "--nn-options", '{"index": "hnsw"}'),
    }


def cmd_probe(args: argparse.Namespace) -> None:
    """Probe a task: random exploration, NN-1, NN-2 (and PPO) at one budget; write its card."""
    from nnpolicy.probe import write_card
    from nnpolicy.probe.card import verdict_line
    from nnpolicy.probe.run import probe

    out = _folder(args.out, "--out")
    if args.suite is not None:
        cmd_probe_suite(args, out)
        return
    if args.export is not None:
        from nnpolicy.probe.run import export_probe

        path = export_probe(out, _folder(args.export, "--export"))
    elif args.rebuild:
        path = write_card(out)
    elif not args.env:
        raise NNPolicyError(
            "nnpolicy probe needs --env ID, or --suite NAME (or --rebuild to redraw a card)"
        )
    else:
        with counting_progress("parts") as progress:
            bar = progress.add_task(f"probe {args.env}", total=None)
            path = probe(
                args.env,
                out,
                threshold=args.threshold,
                success=args.success,
                **_probe_settings(args),
                env_kwargs=_env_kwargs(args.env_kwargs),
                on_plan=lambda jobs: progress.update(bar, total=len(jobs)),
                on_done=lambda job: progress.advance(bar),
            )
    card = json.loads((path.parent / "card.json").read_text())
    console.print(f"{escape(verdict_line(card))}\ncard: {path}", highlight=False)


def cmd_probe_suite(args: argparse.Namespace, out: Path) -> None:
    """Probe every task of a suite into ``out``; write its table beside published returns."""
    from nnpolicy.probe import write_card
    from nnpolicy.probe.suite import probe_suite, suite_tasks, write_suite

    tasks = suite_tasks(args.suite)
    given = [
        flag
        for flag, value in (
            ("--env", args.env),
            ("--threshold", args.threshold),
            ("--success", args.success if args.success != "return" else None),
            ("--env-kwargs", args.env_kwargs),
        )
        if value is not None
    ]
    if given:
        raise NNPolicyError(
            f"--suite sets each task and its success itself; leave out {', '.join(given)}"
        )
    if args.export is not None:
        from nnpolicy.probe.suite import export_suite

        target = _folder(args.export, "--export")
        path = export_suite(tasks, out, target)
        out = target  # the table below is the exported one
    elif args.rebuild:
        for task in tasks:
            write_card(out / task.folder)
        path = write_suite(tasks, out)
    else:
        with counting_progress("parts") as progress:
            bar = progress.add_task(f"suite {args.suite}", total=None)

            def starting(task: Any) -> None:
                progress.update(bar, description=f"{task.env_id}", completed=0, total=None)

            path = probe_suite(
                tasks,
                out,
                on_task=starting,
                **_probe_settings(args),
                on_plan=lambda jobs: progress.update(bar, total=len(jobs)),
                on_done=lambda job: progress.advance(bar),
            )
    data = json.loads((out / "suite.json").read_text())
    for row in data["tasks"]:
        console.print(f"{escape(row['env_id'])}: {escape(row['verdict'])}", highlight=False)
    console.print(f"table: {path}", highlight=False)


def _add_probe_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    probe = sub.add_parser(
        "probe",
        help="how hard a task is without optimisation: its difficulty card",
        description="Run uniform random exploration, NN-1, NN-2 and (with nnpolicy[baselines]) "
        "PPO on one task, each within --budget environment steps of experience per seed, "
        "evaluate the final NN policies under sticky actions (p = 0, 0.05, 0.25, 0.5), and "
        "write the task's difficulty card (card.md, card.json, card.png) in --out. Run again "
        "with the same settings, it keeps what is done and resumes the rest.",
        formatter_class=_Help,
    )
    probe.add_argument(
        "--env",
        metavar="ID",
        help="Gymnasium id of the task (required unless --suite or --rebuild)",
    )
    probe.add_argument(
        "--suite",
        default=None,
        metavar="NAME",
        help="probe every task of this suite, each into a folder of its own under --out, with "
        "its own success threshold, and write suite.md beside published returns "
        "(dmc-sparse: five DeepMind Control sparse tasks, needs nnpolicy[dmc]; gymnasium: "
        "four Gymnasium tasks; benchmarks: both)",
    )
    probe.add_argument(
        "--out", required=True, metavar="DIR", help="probe folder: runs/ and card.* (required)"
    )
    probe.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="X",
        help="an episode succeeds when its return is >= this (--success return)",
    )
    probe.add_argument(
        "--success",
        choices=("return", "info"),
        default="return",
        help="return: judged by --threshold; info: the task's info['is_success'] on a step",
    )
    probe.add_argument(
        "--budget",
        type=int,
        default=100_000,
        metavar="STEPS",
        help="environment steps of experience per seed and method",
    )
    probe.add_argument("--seeds", type=int, default=5, metavar="N", help="seeds 0 to N-1")
    probe.add_argument(
        "--iterations",
        type=int,
        default=10,
        metavar="N",
        help="iterations the budget is split into, each followed by an evaluation; each "
        "explores within budget // iterations environment steps",
    )
    probe.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        metavar="N",
        help="evaluation episodes after each iteration",
    )
    probe.add_argument(
        "--sticky-episodes",
        type=int,
        default=20,
        metavar="N",
        help="episodes of each sticky-action evaluation of the final policies",
    )
    probe.add_argument(
        "--workers", type=int, default=2, metavar="N", help="parts at a time (1: in-process)"
    )
    probe.add_argument("--no-ppo", action="store_true", help="leave out the PPO reference")
    probe.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="a JSON object of keyword arguments for gymnasium.make",
    )
    probe.add_argument(
        "--nn-options",
        default=None,
        metavar="JSON",
        help="NN config fields for NN-1 and NN-2, as `nnpolicy train` names them with _ for -, "
        'for example \'{"index": "hnsw", "history": 2}\' (the paper\'s defaults otherwise)',
    )
    probe.add_argument(
        "--rebuild",
        action="store_true",
        help="only write the card of --out again (with --suite: every card and the table), "
        "from its files",
    )
    probe.add_argument(
        "--export",
        metavar="DIR",
        help="copy the finished probe's plain results (no checkpoints) here, with its card "
        "(with --suite: every task's, and the table), for committing; --rebuild redraws it",
    )
    probe.set_defaults(func=cmd_probe)


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("nnpolicy")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        from nnpolicy import __version__

        return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nnpolicy`` command: 0 on success, 2 on bad input, 130 if stopped."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as stop:  # --help, or a usage error already reported in one line
        return int(stop.code or 0)
    try:
        args.func(args)
    except NNPolicyError as error:
        _error(str(error))
        return 2
    except OSError as error:  # the file system refused (permissions, a full disk, ...)
        where = f": {error.filename}" if error.filename else ""
        _error(f"{error.strerror or error}{where}")
        return 2
    except KeyboardInterrupt:
        going_on = RESUME_HINTS.get(args.func)
        saved = f": finished iterations are saved; {going_on}" if going_on else ""
        errors.print(f"[yellow]interrupted{saved}[/yellow]")
        return 130
    return 0


RESUME_HINTS: dict[Callable[[argparse.Namespace], None], str] = {
    cmd_train: "the same command with --resume continues",
    cmd_reproduce: "the same command again continues the sweep",
    cmd_ablate: "the same command again continues the study",
    cmd_probe: "the same command again continues the probe",
}
"""How to go on from what a stopped command saved (the commands that save as they go)."""


def _error(message: str) -> None:
    # escaped: messages name pip extras, 'nnpolicy[baselines]', that rich would read as markup
    errors.print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors in one line on stderr (exit 2), like every other error."""

    def error(self, message: str) -> NoReturn:
        _error(f"{self.prog}: {message} (see {self.prog} --help)")
        raise SystemExit(2)


if __name__ == "__main__":
    sys.exit(main())
