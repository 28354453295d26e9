"""``nnpolicy train``: its flags are generated from ``NNConfig``'s options (``config.OPTIONS``).

Each option is a field of the config or of one of its option groups, with its flag name, help
and rule in the field's metadata; ``--help`` groups the flags as the config groups them.
"""

from __future__ import annotations

import argparse
from typing import Any

from nnpolicy.cli.common import Help as _Help
from nnpolicy.cli.common import console, counting_progress
from nnpolicy.cli.common import env_kwargs as _env_kwargs
from nnpolicy.cli.common import folder as _folder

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


def cmd_train(args: argparse.Namespace) -> None:
    """Train an NN policy into a run folder."""
    from nnpolicy.experiments.run_folder import RunSpec, continue_training, open_run
    from nnpolicy.policies import NNConfig

    folder = _folder(args.out, "--out")
    given = {name: getattr(args, name) for name in args.defaults if hasattr(args, name)}
    values = {**args.defaults, **given}
    config = NNConfig().with_options(**{name: values[name] for name in NNConfig.option_names()})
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


def _flag(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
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
    if "metavar" not in kwargs and kwargs.get("choices") is None and "action" not in kwargs:
        kwargs["metavar"] = {int: "N", float: "X"}.get(kwargs.get("type", str), "TEXT")
    parser.add_argument(f"--{name}", dest=dest, default=argparse.SUPPRESS, help=text, **kwargs)


def _add_train_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from nnpolicy.policies.config import OPTIONS, PAPER, POLICY_KINDS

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
    types = {"int": int, "float": float, "str": str}
    sections: dict[str, argparse._ArgumentGroup] = {}
    for option in OPTIONS:  # the paper's protocol, then each option group beyond it
        if option.section not in sections:
            title = (
                option.section if option.section == PAPER else f"beyond the paper: {option.section}"
            )
            sections[option.section] = train.add_argument_group(title)
        parse: dict[str, Any] = (
            {"action": argparse.BooleanOptionalAction}
            if option.rule.kind == "bool"
            else {"type": types[option.rule.kind], "choices": option.rule.choices}
        )
        _flag(
            sections[option.section],
            defaults,
            option.flag.replace("_", "-"),
            option.default,
            option.help,
            **parse,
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


add_parser = _add_train_parser
