"""Does the search backend change what a trained NN-2 achieves? The same saved policies, the same
evaluation episodes, searched with their own index, with each other backend over the same keys,
and exactly.

Usage: python benchmarks/search_success.py RUN [RUN ...] [--kinds hnsw,ivf,exact]
       [--guidance K [--guide-tolerance T] [--guide-ef E]] [--episodes N] [--without-own]
       [--json] [--save FILE]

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
that a run cut off mid-write leaves the previous numbers whole).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import nnpolicy  # noqa: F401  registers the tasks
from buffers import add_guidance_options, check_guidance, guided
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
    if kind is not None:
        policy.index = make_index(kind, policy.key_size)
        policy.rebuild_index()
    built = time.perf_counter()
    result = policy.evaluate(episodes or policy.config.eval_episodes)
    return {
        "index": policy.index.describe(),
        "success_rate": result.success_rate,
        "return_mean": result.return_mean,
        "episodes": result.episodes,
        "build_s": built - started,
        "evaluate_s": time.perf_counter() - built,
    }


def evaluate_guided(
    policy: NNPolicy, guidance: int, tolerance: float, ef: int = 0, episodes: int | None = None
) -> dict[str, Any]:
    """Evaluate ``policy`` with its own index under successor-guided search, then restore it."""
    with guided(policy, guidance, tolerance, ef):
        return evaluate_with(policy, None, episodes)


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
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--save", type=Path, help="write each run's numbers here as it ends")
    args = parser.parse_args()
    kinds = args.kinds.split(",")
    unknown = [kind for kind in kinds if kind not in INDEX_KINDS]
    if unknown or "exact" not in kinds:
        parser.error(f"--kinds takes {', '.join(INDEX_KINDS)} and must include exact")
    check_guidance(parser, args)
    if args.episodes is not None and args.episodes < 1:
        parser.error("--episodes takes a number of at least 1 (or leave it out: the config's)")
    missing = [str(run) for run in args.runs if not (run / CHECKPOINT).exists()]
    if missing:
        parser.error(f"no checkpoint ({CHECKPOINT}) in {', '.join(missing)}: give run folders")
    with threads.running():
        per_run: list[dict[str, Any]] = []
        for run in args.runs:
            policy = NNPolicy.load(run / CHECKPOINT)
            row: dict[str, Any] = {"run": str(run), "keys": len(policy.index)}
            if not args.without_own:
                row["own"] = evaluate_with(policy, None, args.episodes)
            if args.guidance:
                row["guided"] = evaluate_guided(
                    policy, args.guidance, args.guide_tolerance, args.guide_ef, args.episodes
                )
            for kind in kinds:
                row[kind] = evaluate_with(policy, kind, args.episodes)
            per_run.append(row)
            if args.save is not None:
                files.write_text_atomic(args.save, json.dumps({"runs": per_run}) + "\n")
    summary = summarise(per_run, kinds + (["guided"] if args.guidance else []))
    out: dict[str, Any] = {"runs": per_run, "summary": summary}
    if args.episodes:
        out["episodes"] = args.episodes
    if args.guidance:
        guidance: dict[str, float] = {"k": args.guidance, "tolerance": args.guide_tolerance}
        if args.guide_ef:
            guidance["ef"] = args.guide_ef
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
