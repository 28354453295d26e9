"""``nnpolicy train``: its flags are generated from ``NNConfig``'s options (``config.OPTIONS``).

Each option is a field of the config or of one of its option groups, with its flag name, help
and rule in the field's metadata; ``--help`` groups the flags as the config groups them.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from nnpolicy.cli.common import Help as _Help
from nnpolicy.cli.common import console, counting_progress
from nnpolicy.cli.common import env_kwargs as _env_kwargs
from nnpolicy.cli.common import folder as _folder
from nnpolicy.errors import NNPolicyError

if TYPE_CHECKING:
    from nnpolicy.policies import NNConfig, NNPolicy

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
    from nnpolicy.policies.presets import preset_named

    folder = _folder(args.out, "--out")
    if args.tensorboard is not None:
        from nnpolicy.tensorboard import require

        require()  # the extra, before any work
    given = {name: getattr(args, name) for name in args.defaults if hasattr(args, name)}
    preset = preset_named({**args.defaults, **given}["preset"])
    preset_options = preset.options_for({**args.defaults, **given}["policy"])
    values = {**args.defaults, **preset_options, **given}  # an explicit flag beats the preset
    config = NNConfig().with_options(**{name: values[name] for name in NNConfig.option_names()})
    env_kwargs = _env_kwargs(values["env_kwargs"])
    prepare = None
    if args.dataset is not None:
        env_id, env_kwargs, config, prepare = _from_dataset(args, config, env_kwargs, given)
    elif args.env is None:
        raise NNPolicyError(
            "nnpolicy train: the following arguments are required: --env (or --dataset, "
            "whose environment it takes)"
        )
    else:
        env_id = args.env
    named = given.get("preset")  # recorded only when named, as the folders before presets
    spec = RunSpec(env_id, values["policy"], config, values["iterations"], env_kwargs, named)
    explicit = {"env_id", *given} - {"iterations"}  # --env (or --dataset) is always given
    if named is not None:  # a preset named on purpose names its options on purpose
        explicit |= set(preset_options)
    with open_run(
        folder, spec, resume=args.resume, force=args.force, explicit=explicit, prepare=prepare
    ) as run:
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
                tensorboard_log=args.tensorboard,
            )
    console.print(
        f"done: {policy.iterations_done} iterations, buffer {policy.buffer_units()} "
        f"({policy.buffer.episodes} episodes); files in {folder}"
    )


def _from_dataset(
    args: argparse.Namespace, config: NNConfig, env_kwargs: dict[str, Any], given: dict[str, Any]
) -> tuple[str, dict[str, Any], NNConfig, Callable[[NNPolicy], None]]:
    """The env, config and buffer of a new run built from the Minari dataset ``--dataset``.

    A dataset nnpolicy exported records its policy's success rule and threshold; they are the
    run's unless --success or --threshold is given.
    """
    from nnpolicy.policies.datasets import (
        dataset_environment,
        fill_from_dataset,
        read_dataset,
        recorded_rule,
    )

    if args.resume:
        raise NNPolicyError(
            "--dataset builds a new run from a dataset; --resume continues a run with its own "
            "buffer: leave one out"
        )
    data = read_dataset(args.dataset, datasets_path=args.datasets)
    recorded = {name: v for name, v in recorded_rule(data).items() if name not in given}
    if recorded:
        config = config.with_options(**recorded)
    env_id, kwargs, config = dataset_environment(data, config)
    if args.env is not None and args.env != env_id:
        raise NNPolicyError(
            f"--env {args.env} is not the environment of Minari dataset {args.dataset!r} "
            f"({env_id}); leave --env out"
        )
    if env_kwargs and env_kwargs != kwargs:
        raise NNPolicyError(
            f"--env-kwargs differ from those of Minari dataset {args.dataset!r} ({kwargs}); "
            "leave --env-kwargs out"
        )
    imported: dict[str, int] = {}

    def prepare(policy: NNPolicy) -> None:
        imported["episodes"] = fill_from_dataset(policy, data, take_all=args.all_episodes)
        console.print(
            f"{imported['episodes']} of {len(data.rewards)} episodes of Minari dataset "
            f"{args.dataset} stored"
            + (" (all of them taken)" if args.all_episodes else " (the admission rule's)")
        )

    return env_id, kwargs, config, prepare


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
    from nnpolicy.policies.presets import PRESETS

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
        default=None,
        help="Gymnasium id of the task (required unless --dataset gives it), e.g. "
        "nnpolicy/SparseReacher-v0 (any id with a Box action space)",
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
        "preset",
        "paper",
        "A named composition of the options below, which any of them given explicitly "
        "overrides: "
        + "; ".join(f"{p.name}: {p.summary}" for p in PRESETS.values())
        + " (nnpolicy.policies.presets)",
        choices=None,
        metavar="NAME",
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
    logs = train.add_argument_group("logs and datasets")
    logs.add_argument(
        "--tensorboard",
        default=None,
        metavar="DIR",
        help="Log each iteration's metrics as TensorBoard scalars in DIR, step = the iteration "
        "(nnpolicy[tensorboard])",
    )
    logs.add_argument(
        "--dataset",
        default=None,
        metavar="ID",
        help="Start a new run from a local Minari dataset: its environment (recovered from its "
        "spec) and its episodes that the admission rule admits; --iterations 0 builds the "
        "policy and trains nothing (nnpolicy[minari])",
    )
    logs.add_argument(
        "--all-episodes",
        action="store_true",
        help="With --dataset, store every episode of the dataset, not only the admitted ones",
    )
    logs.add_argument(
        "--datasets",
        default=None,
        metavar="DIR",
        help="The folder of local Minari datasets (default: $MINARI_DATASETS_PATH, else "
        "~/.minari/datasets)",
    )
    train.set_defaults(func=cmd_train, defaults=defaults)


add_parser = _add_train_parser
