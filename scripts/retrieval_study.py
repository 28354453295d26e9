"""NN-1's replay-memory options against the paper's NN-1 on Sparse Reacher, seed by seed.

Trains NN-1 with each choice rule (the paper's nearest episode, the most reliable of the 5
nearest, the least effort of the 5 nearest) on the same seeds, then evaluates each final policy
under sticky actions, and writes one JSON file with every per-seed figure and a markdown table
of means with 95% bootstrap intervals (the per-seed differences from the paper's variant too):

    python scripts/retrieval_study.py --out docs/results/beyond --seeds 5 --iterations 60

Final success and action norm are the means of the last 3 iterations (as in the report); the
sticky-action figures are 100 episodes of the final policy at each level (as Table 1).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nnpolicy.analysis.stats import final_value, mean_ci
from nnpolicy.files import write_json_atomic
from nnpolicy.policies import NN1, NNConfig

ENV = "nnpolicy/SparseReacher-v0"
RULES = {
    "paper": {},
    "reliable": {"choose": "reliable"},
    "least-effort": {"choose": "least-effort"},
}
STICKY = (0.05, 0.25, 0.5)
FIGURES = ("final_success", "action_norm", *(f"sticky_{p:g}" for p in STICKY))


def run(rule: str, seed: int, iterations: int) -> dict[str, float]:
    """One seed of one rule: its final figures."""
    rows: list[dict[str, float]] = []
    policy = NN1(ENV, NNConfig(seed=seed, **RULES[rule])).learn(iterations, callback=rows.append)
    figures = {
        "final_success": final_value(rows, "eval_success_rate"),
        "action_norm": final_value(rows, "action_norm_mean"),
    }
    for level in STICKY:
        figures[f"sticky_{level:g}"] = policy.evaluate(100, sticky=level).success_rate
    return figures


def interval(values: list[float], digits: int = 3) -> str:
    """Mean over seeds [95% bootstrap interval]."""
    mean, low, high = mean_ci(values)
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def table(results: dict[str, list[dict[str, float]]]) -> str:
    """Means per rule, and each rule's per-seed difference from the paper's variant."""
    lines = [
        "| rule | " + " | ".join(FIGURES) + " |",
        "|---|" + "---|" * len(FIGURES),
    ]
    paper = results["paper"]
    for rule, seeds in results.items():
        cells = [interval([s[f] for s in seeds]) for f in FIGURES]
        lines.append(f"| {rule} | " + " | ".join(cells) + " |")
        if rule != "paper":
            differences = [
                interval([s[f] - p[f] for s, p in zip(seeds, paper, strict=True)]) for f in FIGURES
            ]
            lines.append(f"| {rule} minus paper | " + " | ".join(differences) + " |")
    return "\n".join(lines)


def main() -> None:
    """Run every rule on every seed, write retrieval.json, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for retrieval.json")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=60)
    args = parser.parse_args()
    results: dict[str, list[dict[str, float]]] = {}
    for rule in RULES:
        results[rule] = []
        for seed in range(args.seeds):
            results[rule].append(run(rule, seed, args.iterations))
            print(rule, seed, results[rule][-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    record = {
        "env_id": ENV,
        "iterations": args.iterations,
        "seeds": args.seeds,
        "rules": RULES,
        "results": results,
    }
    write_json_atomic(args.out / "retrieval.json", record)
    print(table(results))


if __name__ == "__main__":
    main()
