"""Copy the committed runs that are the selection's paper variants into a selection sweep.

Usage: python scripts/selection_baselines.py OUT [--results DIR]

The recommended presets' selection sets each candidate beside the paper's variant on the same
seeds. Where a committed run (``docs/results/...``, ``selection.BASELINES``) has exactly the
settings, seeds and iterations of a paper variant, running it again would give the same files
(the same seed gives the same run), so it is copied into ``OUT/runs/selection/...`` instead,
after its ``config.json`` is checked against the selection's request. A run saved before NN-2's
guided search existed loads with guidance 0 where the request leaves it to the default; it is
the same run where guidance cannot have acted (``same_run``). Then
``nnpolicy reproduce --only selection --out OUT`` runs the rest. A run already in OUT is left
as it is.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import replace
from pathlib import Path

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import selection
from nnpolicy.experiments.paper_runs import FULL, RunRequest, paper_suite
from nnpolicy.experiments.run_folder import RunSpec, read_metrics

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
COPIED = ("config.json", "metrics.jsonl", "metrics.csv", "sticky.json")
"""A committed run's plain files (a committed run holds no checkpoint)."""


def same_run(stored: RunSpec, wanted: RunSpec, folder: Path) -> bool:
    """Whether the run saved in ``folder`` as ``stored`` is the run ``wanted`` asks for.

    Equal specs are; so are specs that differ only in guidance where guidance cannot have
    acted: on NN-1, which does not search as it acts, and on an NN-2 run whose buffer never
    held a tuple, which never searched.
    """
    if stored == wanted:
        return True
    engine = replace(stored.config.engine, guidance=wanted.config.engine.guidance)
    if replace(stored, config=replace(stored.config, engine=engine)) != wanted:
        return False
    return stored.policy == "nn1" or all(
        row.get("buffer_size") == 0 for row in read_metrics(folder)
    )


def baseline_pairs(results: Path = RESULTS) -> list[tuple[RunRequest, Path]]:
    """Each selection paper variant's request with its committed run, both checked equal."""
    requests = {r.name: r for r in paper_suite(FULL, ("selection",))}
    pairs = []
    for (row, policy), source in selection.BASELINES.items():
        for seed in selection.SEEDS:
            request = requests[f"selection/{row}/{policy}-{selection.PAPER}/seed{seed}"]
            folder = results / source / f"seed{seed}"
            # read, not compared as text: the older runs hold their options in the flat form
            stored = RunSpec.from_dict(
                json.loads((folder / "config.json").read_text()), folder / "config.json"
            )
            if not same_run(stored, request.spec(), folder):
                raise NNPolicyError(f"{folder} is not the run {request.name} asks for")
            pairs.append((request, folder))
    return pairs


def copy_baselines(out: Path, results: Path = RESULTS) -> list[str]:
    """Copy every baseline run not yet in ``out``; the names of those copied."""
    copied = []
    for request, folder in baseline_pairs(results):
        target = out / "runs" / request.name
        if target.exists():
            continue
        target.mkdir(parents=True)
        for name in COPIED:
            if (folder / name).is_file():
                shutil.copy2(folder / name, target / name)
        copied.append(request.name)
    return copied


def main(argv: list[str] | None = None) -> int:
    """Copy the baselines into the folder named on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the selection sweep's folder")
    parser.add_argument("--results", type=Path, default=RESULTS, help="the committed results")
    args = parser.parse_args(argv)
    try:
        copied = copy_baselines(args.out, args.results)
    except (NNPolicyError, OSError, json.JSONDecodeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"{len(copied)} baseline runs copied into {args.out / 'runs'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
