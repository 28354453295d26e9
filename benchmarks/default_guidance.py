"""What NN-2's default guidance on the graph changes in the paper reproduction's graph runs.

Usage: python benchmarks/default_guidance.py --out FOLDER [--sweep docs/results/paper]
                                             [--runs PATTERN,...] [--iterations N]
                                             [--workers 2] [--json]

With ``--guidance`` left unset, NN-2 searches the graph under successor-guided search (``--guidance
8 --guide-tolerance 100 --guide-gap 2.5 --guide-ef 24``: ``nnpolicy.policies.guided_search.
ON_THE_GRAPH``). This script takes the Fig. 2 NN-2 runs of a committed sweep that search the graph
(its ``plan.json``; default ``--runs``: Half-Cheetah's uncapped NN-2) and trains each one twice
into --out, side by side in one process pool: ``every/`` with ``--guidance 0`` (every step
searches the graph) and ``guided/`` with the default. ``--iterations
N`` trains the first N iterations of each run instead of all of them. The way the committed runs
searched (``committed_way``: their saved ``guidance``, ``every`` for runs saved before the option
existed) is also checked against their first iterations (wall time aside); where it differs, the
largest difference per metric column is printed with it.

Printed per variant (task/variant, over its seeds): final success (the mean of each run's last
3 iterations) of each, their difference paired by seed, each with a 95% t-interval; the same
for the share of exploring episodes that reached tau (each run's mean over its iterations);
the summed wall time of each and their ratio; the buffer at the end. Stopped, the same command again
resumes. --json prints one JSON object.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from buffers import (
    compared,
    fig2_nn2_runs,
    guided_config,
    print_compared,
    rerun_parser,
    retrained_by_variant,
    train_ways,
)
from nnpolicy.analysis.stats import RATE, mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import backends
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.run_folder import read_metrics, read_spec

KINDS = {"every": 0, "guided": None}
"""Each way trained, and its ``guidance``."""


def graph_requests(sweep: Path, patterns: list[str], iterations: int | None) -> list[RunRequest]:
    """The sweep's Fig. 2 NN-2 runs on ``--index hnsw`` whose names match ``patterns``, cut to
    their first ``iterations`` (all when None).
    """
    chosen = fig2_nn2_runs(sweep, patterns, "hnsw")
    if iterations is not None:
        chosen = [dataclasses.replace(r, iterations=min(iterations, r.iterations)) for r in chosen]
    return chosen


def with_guidance(request: RunRequest, kind: str) -> RunRequest:
    """``request`` trained the ``kind`` way, in place of any guidance of its own."""
    return dataclasses.replace(request, config=guided_config(request.config, KINDS[kind]))


def summarise(requests: list[RunRequest], sweep: Path, out: Path) -> dict[str, Any]:
    """Per variant: success and wall time of both ways, paired by seed."""
    summary: dict[str, Any] = {}
    for name, group, retrained in retrained_by_variant(requests, out, KINDS):
        rows = retrained["rows"]
        committed = [
            read_metrics(sweep / "runs" / r.name)[: len(run)]
            for r, run in zip(group, rows["every"], strict=True)
        ]
        ways = {committed_way(sweep / "runs" / r.name) for r in group}
        if len(ways) != 1:
            raise NNPolicyError(f"the committed {name} runs did not all search the same way")
        summary[name] = {
            "seeds": len(group),
            "iterations": [len(run) for run in rows["every"]],
            "tuples_at_end": {
                kind: [int(run[-1]["buffer_size"]) for run in rows[kind]] for kind in KINDS
            },
            **compared("every", "guided", retrained, committed, checked=ways.pop()),
            **exploring_success(rows),
        }
    return summary


def committed_way(folder: Path) -> str:
    """The way a committed run searched, from its saved config: ``every`` when its guidance is 0
    (runs saved before the option existed load with 0), ``guided`` when it is the default.
    """
    guidance = read_spec(folder).config.engine.guidance
    for way, value in KINDS.items():
        if guidance == value:
            return way
    raise NNPolicyError(
        f"{folder} searched with --guidance {guidance}, neither way this script trains"
    )


def exploring_success(rows: dict[str, list[list[dict[str, float]]]]) -> dict[str, Any]:
    """Each way's share of exploring episodes that reached tau (a run's mean over its
    iterations), and their difference paired by seed.
    """
    shares = {
        kind: [float(np.mean([row["train_success_rate"] for row in run])) for run in runs]
        for kind, runs in rows.items()
    }
    return {
        "every_exploring_success": mean_ci(shares["every"], bounds=RATE),
        "guided_exploring_success": mean_ci(shares["guided"], bounds=RATE),
        "guided_minus_every_exploring": mean_ci(np.subtract(shares["guided"], shares["every"])),
    }


def main() -> None:
    parser = rerun_parser(__doc__, "fig2/SparseHalfCheetah/nn2/*")
    parser.add_argument("--iterations", type=int, help="N: only the first N of each run")
    args = parser.parse_args()
    if args.iterations is not None and args.iterations < 1:
        parser.error("--iterations takes a number of at least 1 (or leave it out: every one)")
    try:
        requests = graph_requests(args.sweep, args.runs.split(","), args.iterations)
        backends.check_workers(args.workers, "local")
    except NNPolicyError as error:
        parser.error(str(error))
    train_ways(
        [(with_guidance(r, kind), kind) for r in requests for kind in KINDS], args.out, args.workers
    )
    summary = summarise(requests, args.sweep, args.out)
    print_compared(summary, "every", "guided", args.sweep, args.json)


if __name__ == "__main__":
    main()
