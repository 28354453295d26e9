"""What ``--index auto`` switching to the graph would change in the paper reproduction's NN-2 runs.

Usage: python benchmarks/default_index.py --out FOLDER [--sweep docs/results/paper]
                                          [--runs PATTERN,...] [--workers 2] [--json]

``--index auto`` searches exactly below 10,000 keys and with the inverted file above (which it
replaces by the graph only below its recall floor, a floor these runs' builds never reach:
``benchmarks/auto_recall.py``). Its alternative is the same exact search below 10,000 keys and
faiss's graph above (``AutoIndex`` with ``approximate="hnsw"``). This script takes the Fig. 2
NN-2 runs of a committed sweep that use ``auto`` (its ``plan.json``: Reacher, Cart Pole with and
without repeat, Double Pendulum, Mountain Car; Half-Cheetah already runs the graph) and trains
each one twice into --out, side by side in one process pool: ``auto/`` as the code runs it today
and ``graph/`` with the alternative. Both are timed in the same sweep; ``auto/`` must also
reproduce the committed runs' metrics (wall time aside), which checks that the committed report
matches the code here; where it does not, the largest difference per metric column is printed
with it.

Printed per variant (task/variant, over its seeds): final success (the mean of each run's
last 3 iterations) of each, their difference paired by seed, each with a 95% t-interval (and the
difference at each sticky-action probability where the runs evaluate Table 1's); the
summed wall time of each and their ratio; the buffer at the end. Stopped, the same command
again resumes. --json prints one JSON object.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from buffers import (
    compared,
    fig2_nn2_runs,
    print_compared,
    rerun_parser,
    retrained_by_variant,
    train_ways,
)
from nnpolicy.analysis.stats import mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import backends
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.run_folder import read_metrics

KINDS = ("auto", "graph")


def graph_above_exact(kind: str, dim: int) -> Any:
    """``make_index`` with ``auto`` meaning exact search below 10,000 keys, the graph above."""
    from nnpolicy.index import AutoIndex, make_index

    return AutoIndex(dim, approximate="hnsw") if kind == "auto" else make_index(kind, dim)


def train(request: RunRequest, folder: str, kind: str) -> str:
    """Train one run (in a spawned worker), with today's ``auto`` or the graph above it."""
    from nnpolicy.index import make_index
    from nnpolicy.policies import base

    # set on every call: a pool's worker process goes on to other runs
    base.make_index = graph_above_exact if kind == "graph" else make_index  # type: ignore[assignment]
    return backends.execute(request, folder)


def summarise(requests: list[RunRequest], sweep: Path, out: Path) -> dict[str, Any]:
    """Per variant: success and wall time of both indexes, paired by seed."""
    summary: dict[str, Any] = {}
    for name, group, retrained in retrained_by_variant(requests, out, KINDS):
        committed = [read_metrics(sweep / "runs" / r.name) for r in group]
        summary[name] = {
            "seeds": len(group),
            "tuples_at_end": [int(run[-1]["buffer_size"]) for run in retrained["rows"]["graph"]],
            **compared("auto", "graph", retrained, committed),
        }
        sticky = {kind: [sticky_success(out / kind / r.name) for r in group] for kind in KINDS}
        if all(sticky["auto"]):
            summary[name]["sticky_graph_minus_auto"] = {
                str(level): mean_ci(
                    [g[level] - a[level] for a, g in zip(*sticky.values(), strict=True)]
                )
                for level in sticky["auto"][0]
            }
    return summary


def sticky_success(folder: Path) -> dict[float, float]:
    """The final policy's success at each sticky-action probability (Table 1), if evaluated."""
    path = folder / backends.STICKY_FILE
    if not path.is_file():
        return {}
    return {row["sticky"]: row["success_rate"] for row in json.loads(path.read_text())}


def main() -> None:
    parser = rerun_parser(__doc__, "*")
    args = parser.parse_args()
    try:
        requests = fig2_nn2_runs(args.sweep, args.runs.split(","), "auto")
        backends.check_workers(args.workers, "local")
    except NNPolicyError as error:
        parser.error(str(error))
    # the plan's order: longest first
    train_ways([(r, kind) for r in requests for kind in KINDS], args.out, args.workers, train)
    summary = summarise(requests, args.sweep, args.out)
    print_compared(summary, "auto", "graph", args.sweep, args.json)


if __name__ == "__main__":
    main()
