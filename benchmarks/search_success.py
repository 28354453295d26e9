"""Does the search backend change what a trained NN-2 achieves? The same saved policies, the same
evaluation episodes, searched with their own index (and guidance, as saved), with each other
backend over the same keys, and exactly, every step searching (guidance 0).

Usage: python benchmarks/search_success.py RUN [RUN ...] [--kinds hnsw,ivf,exact]
       [--guidance K [--guide-tolerance T] [--guide-ef E] [--guide-gap G]] [--episodes N]
       [--without-own] [--exact-from FILE [--remeasure]] [--json] [--save FILE]

Each RUN is a run folder (``nnpolicy train`` or ``nnpolicy reproduce``'s) whose checkpoint holds
a trained policy, one per seed, for example the full reproduction's Half-Cheetah NN-2 runs:
``OUT/runs/fig2/SparseHalfCheetah/nn2/seed*``. For each run and each backend it rebuilds the
index over the buffer's keys, times that, and evaluates the policy on the episodes its config
evaluates (``policy.evaluate``, the same starts whatever the backend; ``--episodes N`` evaluates
N instead, for a tighter paired difference). Prints, per backend, the
success of each run, their mean with a 95% t-interval over runs, the difference from
exact search paired by run, with its interval, and the seconds spent (building and
evaluating). ``--guidance K`` adds one more way, ``guided``: the policy's own index under
successor-guided search (``--guidance K --guide-tolerance T --guide-ef E`` of ``nnpolicy
train``), on the same episodes. ``--without-own`` leaves the policy's own index out (one
evaluation fewer a run, where only the others are compared). ``--save FILE`` writes each run's
numbers there as soon as they are measured (to a temporary file first, renamed over FILE, so
that a run cut off mid-write leaves the previous numbers whole). ``--exact-from FILE`` takes
exact search's numbers from an earlier ``--json`` or ``--save`` of the same runs on as many
episodes, rather than measuring them again (exact search is the slow one: 85 of the 98 minutes
of ten Half-Cheetah policies on 600 episodes, ``docs/results/speed/begun_success_600.json``).
Before anything is evaluated, every run must hold as many keys as the file says and, where the
file records it (``keys_sha256``, written since it was added), the same keys; rows without it
are trusted on their key count. Then the run with the fewest keys is evaluated exactly again,
and a success rate or mean return that differs from the file's refuses the file: exact search
gives the same answers again on the same keys and episodes, but its distances differ in the
last bits between one thread and two (docs/speed.md, "Exact search on one thread"), so a file
made on another thread count may not be reproduced. The summary's exact seconds are then the
earlier run's. With ``--remeasure``, a run that holds other keys than the file says (or was
evaluated there on other episodes) is evaluated exactly again instead of refusing the file, with
a line on stderr; the output's ``exact_measured_again`` names those runs, and the run evaluated
again to check the file is the smallest of the others.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import nnpolicy  # noqa: F401  registers the tasks
from buffers import add_guidance_options, check_guidance, guided, guided_config
from nnpolicy import files, threads
from nnpolicy.analysis.stats import RATE, mean_ci
from nnpolicy.experiments.run_folder import CHECKPOINT
from nnpolicy.index import INDEX_KINDS, make_index
from nnpolicy.policies import NNPolicy


def evaluate_with(
    policy: NNPolicy, kind: str | None, episodes: int | None = None
) -> dict[str, Any]:
    """Evaluate ``policy`` with a fresh ``kind`` index over its keys (None: the one it has), on
    ``episodes`` episodes (None: as many as its config evaluates).
    """
    started = time.perf_counter()
    config = policy.config
    if kind is not None:
        policy.index = make_index(kind, policy.key_size)
        policy.rebuild_index()
        # every step searches the index, whatever the policy's guidance
        policy.config = guided_config(config, 0)
    built = time.perf_counter()
    try:
        result = policy.evaluate(episodes or policy.config.eval_episodes)
    finally:
        policy.config = config
    return {
        "index": policy.index.describe(),
        "success_rate": result.success_rate,
        "return_mean": result.return_mean,
        "episodes": result.episodes,
        "build_s": built - started,
        "evaluate_s": time.perf_counter() - built,
    }


def evaluate_guided(
    policy: NNPolicy,
    guidance: int,
    tolerance: float,
    ef: int = 0,
    episodes: int | None = None,
    gap: float = 0.0,
) -> dict[str, Any]:
    """Evaluate ``policy`` with its own index under successor-guided search, then restore it."""
    with guided(policy, guidance, tolerance, ef, gap):
        return evaluate_with(policy, None, episodes)


def keys_sha256(policy: NNPolicy) -> str:
    """A digest of the keys ``policy``'s index holds, to recognise its buffer by."""
    return hashlib.sha256(np.ascontiguousarray(policy.index_keys(0)).tobytes()).hexdigest()


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def earlier_exact(path: Path, runs: list[Path], episodes: int | None) -> dict[str, dict[str, Any]]:
    """Exact search's row of each of ``runs`` in ``path`` (an earlier ``--json`` or ``--save``),
    by run folder; ValueError names what does not fit.
    """
    try:
        rows = json.loads(path.read_text())["runs"]
        by_run = {str(Path(row["run"]).resolve()): row for row in rows}
        if len(by_run) != len(rows):
            raise ValueError("it holds a run twice")
        exact = {
            run: {"keys": row["keys"], "keys_sha256": row.get("keys_sha256"), **row["exact"]}
            for run, row in by_run.items()
        }
        numbers = ("success_rate", "return_mean", "episodes", "keys")
        if not all(_is_number(row[key]) for row in exact.values() for key in numbers):
            raise ValueError("a row's keys, success_rate, return_mean or episodes is not a number")
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{path} is not an earlier --json or --save of this script with exact search "
            f"({error.__class__.__name__}: {error})"
        ) from None
    missing = [str(run) for run in runs if str(run.resolve()) not in exact]
    if missing:
        raise ValueError(
            f"{path} holds no exact search of {', '.join(missing)} (run folders are matched by "
            "their full path)"
        )
    chosen = {str(run): exact[str(run.resolve())] for run in runs}
    if episodes is not None:
        other = [run for run, row in chosen.items() if row["episodes"] != episodes]
        if other:
            raise ValueError(
                f"{path} evaluated {', '.join(other)} on other than {episodes} episodes"
            )
    return chosen


def reused_exact(
    policy: NNPolicy, run: Path, earlier: dict[str, Any], episodes: int | None
) -> dict[str, Any]:
    """``earlier`` (exact search's row of ``run`` from ``--exact-from``) after checking that it
    was made on this policy's buffer and as many episodes; ValueError says what differs.
    """
    asked = episodes or policy.config.eval_episodes
    if earlier["keys"] != len(policy.index) or earlier["episodes"] != asked:
        raise ValueError(
            f"--exact-from measured {run} on {earlier['keys']} keys and {earlier['episodes']} "
            f"episodes; it now holds {len(policy.index)} keys, evaluated on {asked}"
        )
    if earlier["keys_sha256"] is not None and earlier["keys_sha256"] != keys_sha256(policy):
        raise ValueError(
            f"--exact-from measured {run} on other keys than it holds now (keys_sha256 differs)"
        )
    return {key: value for key, value in earlier.items() if key not in ("keys", "keys_sha256")}


def summarise(per_run: list[dict[str, Any]], kinds: list[str]) -> dict[str, Any]:
    """Per backend: mean success over runs, its differences from exact and from the run's own
    index (where measured), paired by run (each with a 95% t-interval over runs), and the
    seconds spent.
    """
    own = "own" in per_run[0]
    summary: dict[str, Any] = {}
    for kind in ["own", *kinds] if own else kinds:
        values = [row[kind]["success_rate"] for row in per_run]
        differences = [row[kind]["success_rate"] - row["exact"]["success_rate"] for row in per_run]
        summary[kind] = {
            "success_rate": mean_ci(values, bounds=RATE),
            "minus_exact": mean_ci(differences),
            "seconds": sum(row[kind]["build_s"] + row[kind]["evaluate_s"] for row in per_run),
        }
        if own:
            from_own = [row[kind]["success_rate"] - row["own"]["success_rate"] for row in per_run]
            summary[kind]["minus_own"] = mean_ci(from_own)
    return summary


def load_policy(parser: argparse.ArgumentParser, run: Path) -> NNPolicy:
    """The run's saved policy, or a one-line refusal naming what is wrong with its checkpoint."""
    try:
        return NNPolicy.load(run / CHECKPOINT)
    except ValueError as error:
        parser.error(str(error))


def check_earlier(
    parser: argparse.ArgumentParser, args: argparse.Namespace, earlier: dict[str, dict[str, Any]]
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Check every run against ``earlier`` (``reused_exact``), then evaluate the run with the
    fewest keys exactly again; refuse the file, in one line, where anything differs (with
    ``--remeasure``, a run that differs is left out of the returned rows, to be measured again).
    Returns each run's exact row to reuse, and what that evaluation measured.
    """
    reused = {}
    smallest: tuple[int, Path, NNPolicy] | None = None
    for run in args.runs:
        policy = load_policy(parser, run)
        try:
            reused[str(run)] = reused_exact(policy, run, earlier[str(run)], args.episodes)
        except ValueError as error:
            if not args.remeasure:
                parser.error(f"{error}: measure exact search again, or give --remeasure")
            print(f"{error}: measuring it exactly again (--remeasure)", file=sys.stderr)
            continue
        if smallest is None or earlier[str(run)]["keys"] < smallest[0]:
            smallest = (earlier[str(run)]["keys"], run, policy)
    if smallest is None:
        return reused, {}
    _, run, evaluated_again = smallest
    before = earlier[str(run)]
    now = evaluate_with(evaluated_again, "exact", args.episodes)
    if (now["success_rate"], now["return_mean"]) != (before["success_rate"], before["return_mean"]):
        parser.error(
            f"--exact-from: {run} evaluated exactly again gives success "
            f"{now['success_rate']} and mean return {now['return_mean']}, the file "
            f"{before['success_rate']} and {before['return_mean']}: measure exact search again"
        )
    return reused, {"run": str(run), **now}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("runs", nargs="+", type=Path, help="run folders holding a checkpoint")
    parser.add_argument("--kinds", default="hnsw,ivf,exact", help="backends beside the own one")
    add_guidance_options(parser, "K: also evaluate guided")
    parser.add_argument(
        "--episodes", type=int, default=None, help="N evaluation episodes (default: the config's)"
    )
    parser.add_argument(
        "--without-own", action="store_true", help="leave out the policy's own index"
    )
    parser.add_argument(
        "--exact-from", type=Path, help="exact search's numbers from an earlier --json or --save"
    )
    parser.add_argument(
        "--remeasure",
        action="store_true",
        help="with --exact-from: measure exact search again on a run the file does not fit",
    )
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--save", type=Path, help="write each run's numbers here as it ends")
    args = parser.parse_args()
    kinds = args.kinds.split(",")
    unknown = [kind for kind in kinds if kind not in INDEX_KINDS]
    if unknown or "exact" not in kinds:
        parser.error(f"--kinds takes {', '.join(INDEX_KINDS)} and must include exact")
    measured = [kind for kind in kinds if kind != "exact" or args.exact_from is None]
    check_guidance(parser, args)
    if args.remeasure and args.exact_from is None:
        parser.error(
            "--remeasure measures again the runs an --exact-from file does not fit: "
            "give --exact-from"
        )
    if args.episodes is not None and args.episodes < 1:
        parser.error("--episodes takes a number of at least 1 (or leave it out: the config's)")
    missing = [str(run) for run in args.runs if not (run / CHECKPOINT).exists()]
    if missing:
        parser.error(f"no checkpoint ({CHECKPOINT}) in {', '.join(missing)}: give run folders")
    earlier: dict[str, dict[str, Any]] = {}
    reused: dict[str, dict[str, Any]] = {}
    checked: dict[str, Any] = {}
    if args.exact_from is not None:
        if args.save is not None and args.save.resolve() == args.exact_from.resolve():
            parser.error("--save would write over the file --exact-from reads: name another")
        try:
            earlier = earlier_exact(args.exact_from, args.runs, args.episodes)
        except ValueError as error:
            parser.error(str(error))
    with threads.running():
        if earlier:
            reused, checked = check_earlier(parser, args, earlier)
        per_run: list[dict[str, Any]] = []
        for run in args.runs:
            policy = load_policy(parser, run)
            row: dict[str, Any] = {
                "run": str(run),
                "keys": len(policy.index),
                "keys_sha256": keys_sha256(policy),
            }
            again = bool(earlier) and str(run) not in reused
            if earlier and not again:
                row["exact"] = reused[str(run)]
            if not args.without_own:
                row["own"] = evaluate_with(policy, None, args.episodes)
            if args.guidance:
                row["guided"] = evaluate_guided(
                    policy,
                    args.guidance,
                    args.guide_tolerance,
                    args.guide_ef,
                    args.episodes,
                    args.guide_gap,
                )
            for kind in kinds if again else measured:
                row[kind] = evaluate_with(policy, kind, args.episodes)
            per_run.append(row)
            if args.save is not None:
                files.write_text_atomic(args.save, json.dumps({"runs": per_run}) + "\n")
    summary = summarise(per_run, kinds + (["guided"] if args.guidance else []))
    out: dict[str, Any] = {"runs": per_run, "summary": summary}
    if args.episodes:
        out["episodes"] = args.episodes
    if args.exact_from is not None:
        out.update(
            exact_from=str(args.exact_from),
            exact_checked=checked,
            exact_measured_again=[str(run) for run in args.runs if str(run) not in reused],
        )
    if args.guidance:
        guidance: dict[str, float] = {"k": args.guidance, "tolerance": args.guide_tolerance}
        if args.guide_ef:
            guidance["ef"] = args.guide_ef
        if args.guide_gap:
            guidance["gap"] = args.guide_gap
        out["guidance"] = guidance
    if args.json:
        print(json.dumps(out))
        return
    for kind, numbers in summary.items():
        mean, low, high = numbers["success_rate"]
        diff, dlow, dhigh = numbers["minus_exact"]
        own = ""
        if "minus_own" in numbers:
            own_mean, olow, ohigh = numbers["minus_own"]
            own = f"  minus own {own_mean:+.3f} [{olow:+.3f}, {ohigh:+.3f}]"
        print(
            f"{kind:6s} success {mean:.3f} [{low:.3f}, {high:.3f}]  minus exact {diff:+.3f} "
            f"[{dlow:+.3f}, {dhigh:+.3f}]{own}  {numbers['seconds']:.0f} s"
        )


if __name__ == "__main__":
    main()
