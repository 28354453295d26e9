"""The recall that each build of ``--index auto``'s inverted file measures, on a sweep's NN-2 runs.

Usage: python benchmarks/auto_recall.py --out FOLDER [--sweep docs/results/paper]
                                        [--runs PATTERN,...] [--index auto-ivf|auto]
                                        [--workers 2] [--json]

``--index auto`` keeps the inverted file while each (re)build measures its recall (the share of
256 queries near the stored keys whose exact nearest key it finds, ``AutoIndex.recall``) at
``RECALL_FLOOR`` or above, and replaces it by the graph at the first build below. This script
trains a committed sweep's NN-2 runs again (its ``plan.json``; the names matching --runs) into
--out with --index: ``auto-ivf`` (the default), which never replaces the inverted file, so that
every build a run meets is seen, or ``auto`` itself. Every build's size, backend and recall is
recorded in ``index_builds/<run>.jsonl`` under --out.

Printed per run: its builds (keys backend: recall), the lowest recall of the inverted file, the
first build that ``--index auto`` replaces by the graph (none: the run is the same under
``auto`` and ``auto-ivf``), the final success (the mean of the last 3 iterations) of the rerun
and of the committed run, and whether the rerun's metrics equal the committed ones (wall time
aside); per variant, the rerun's final success minus the committed one's, paired by seed, with
a 95% t-interval. Table 1's sticky-action evaluations are left out. Stopped, the same command
again resumes. --json prints one JSON object.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import sys
from pathlib import Path
from typing import Any

from buffers import rerun_parser
from nnpolicy.analysis.stats import final_value, mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import backends
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.run_folder import read_metrics, without_clocks
from nnpolicy.index import RECALL_FLOOR

BUILDS = "index_builds"


def builds_file(out: Path, request: RunRequest) -> Path:
    """Where a run's builds are recorded: beside the run folders, which the library writes."""
    return out / BUILDS / (request.name.replace("/", "--") + ".jsonl")


def train(request: RunRequest, folder: str, log: Path) -> str:
    """Train one run (in a worker), appending each index build's size and recall to ``log``."""
    from nnpolicy.index import approximate

    # a pool's worker process goes on to other runs: wrap the library's own, never a wrapper
    measure = getattr(approximate.AutoIndex, "_unrecorded_measure", approximate.AutoIndex._measure)
    approximate.AutoIndex._unrecorded_measure = measure  # type: ignore[attr-defined]

    def recorded(index: approximate.AutoIndex, keys: Any) -> None:
        measure(index, keys)
        with log.open("a") as handle:
            row = {"keys": len(keys), "backend": index.approximate, "recall": index.recall}
            handle.write(json.dumps(row) + "\n")

    approximate.AutoIndex._measure = recorded  # type: ignore[method-assign,assignment]
    log.parent.mkdir(parents=True, exist_ok=True)
    return backends.execute(request, folder)


def nn2_requests(sweep: Path, patterns: list[str], index: str) -> list[RunRequest]:
    """The sweep's NN-2 runs whose names match ``patterns``, on ``index``."""
    chosen = [
        r
        for r in backends.read_plan(sweep / "plan.json")
        if r.policy == "nn2" and any(fnmatch.fnmatch(r.name, p) for p in patterns)
    ]
    if not chosen:
        raise NNPolicyError(f"no NN-2 run in {sweep}/plan.json matches --runs")
    return [
        dataclasses.replace(
            r,
            config=dataclasses.replace(
                r.config, engine=dataclasses.replace(r.config.engine, index=index)
            ),
            sticky=(),
            search_check=False,
        )
        for r in chosen
    ]


def builds(log: Path) -> list[dict[str, Any]]:
    """The run's builds in order of size; a build redone after a resume counts once."""
    if not log.is_file():
        return []
    by_build = {}
    for line in log.read_text().splitlines():
        row = json.loads(line)
        # at the size where it is replaced, the inverted file is measured before the graph
        by_build[(row["keys"], row["backend"] == "hnsw")] = row
    return [by_build[k] for k in sorted(by_build)]


def summarise(requests: list[RunRequest], sweep: Path, out: Path) -> dict[str, Any]:
    """Per run: its builds, the lowest recall of the inverted file, the first build ``auto``
    replaces, its final success beside the committed run's; per variant, their difference.
    """
    runs: dict[str, Any] = {}
    variants: dict[str, list[dict[str, Any]]] = {}
    for request in requests:
        rows = builds(builds_file(out, request))
        files = [b["recall"] for b in rows if b["backend"] == "ivf"]
        below = [b for b in rows if b["backend"] == "ivf" and b["recall"] < RECALL_FLOOR]
        rerun = read_metrics(out / request.name)
        committed = read_metrics(sweep / "runs" / request.name)
        runs[request.name] = {
            "builds": rows,
            "lowest_ivf_recall": min(files, default=None),
            "auto_replaces_at_keys": below[0]["keys"] if below else None,
            "final_success": final_value(rerun, "eval_success_rate"),
            "committed_final_success": final_value(committed, "eval_success_rate"),
            "matches_committed": without_clocks(rerun) == without_clocks(committed),
        }
        variants.setdefault(f"{request.task}/{request.variant}", []).append(runs[request.name])
    differences = {
        name: mean_ci([r["final_success"] - r["committed_final_success"] for r in group])
        for name, group in variants.items()
    }
    return {"runs": runs, "rerun_minus_committed": differences}


def main() -> None:
    parser = rerun_parser(__doc__, "fig2/*")
    parser.add_argument("--index", default="auto-ivf", choices=("auto-ivf", "auto"))
    args = parser.parse_args()
    try:
        requests = nn2_requests(args.sweep, args.runs.split(","), args.index)
        backends.check_workers(args.workers, "local")
    except NNPolicyError as error:
        parser.error(str(error))
    backends.schedule(
        requests,
        train,
        lambda request: (request, str(args.out / request.name), builds_file(args.out, request)),
        done=lambda request: backends.is_done(request, args.out / request.name),
        workers=args.workers,
        on_done=lambda request: print(f"done {request.name}", file=sys.stderr),
    )
    summary = summarise(requests, args.sweep, args.out)
    if args.json:
        head = {"sweep": str(args.sweep), "index": args.index, "floor": RECALL_FLOOR}
        print(json.dumps({**head, **summary}))
        return
    for name, row in summary["runs"].items():
        listed = ", ".join(
            f"{b['keys']:,} {b['backend']}: {b['recall']:.4f}" for b in row["builds"]
        )
        replaced = row["auto_replaces_at_keys"]
        print(
            f"{name}: builds {listed or 'none'}; auto "
            + (f"switches to the graph at {replaced:,} keys" if replaced else "keeps the file")
            + f"; final success {row['final_success']:.3f} (committed "
            f"{row['committed_final_success']:.3f}, same metrics: {row['matches_committed']})"
        )
    for name, (mean, low, high) in summary["rerun_minus_committed"].items():
        print(f"{name}: rerun minus committed {mean:+.3f} [{low:+.3f}, {high:+.3f}]")


if __name__ == "__main__":
    main()
