"""Does approximate search change what NN-2 achieves? Exact faiss search against the inverted
file (used from the first tuple on), same seeds, same protocol.

Usage: python benchmarks/approximate_vs_exact.py [--env nnpolicy/SparseReacher-v0]
       [--seeds 3] [--iterations 30] [--json]

Prints, per index, the final evaluation success (mean of the last 3 iterations) of each seed,
their mean with a 95% bootstrap interval, and the recall the inverted file measured on itself.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy.analysis.stats import final_value, mean_ci
from nnpolicy.policies import NN2, NNConfig


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--env", default="nnpolicy/SparseReacher-v0")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out: dict[str, dict[str, Any]] = {}
    for kind in ("exact", "ivf"):
        finals, described = [], {}
        for seed in range(args.seeds):
            rows: list[dict[str, float]] = []
            policy = NN2(args.env, NNConfig().with_options(seed=seed, index=kind))
            policy.learn(args.iterations, callback=rows.append)
            finals.append(final_value(rows, "eval_success_rate"))
            described = policy.index.describe()
        mean, low, high = mean_ci(finals)
        out[kind] = {
            "finals": finals,
            "mean": mean,
            "ci": [low, high],
            "index": described,
            "tuples": policy.buffer.steps,
        }
    out["difference"] = {"mean": out["ivf"]["mean"] - out["exact"]["mean"]}
    if args.json:
        print(json.dumps(out))
        return
    for kind in ("exact", "ivf"):
        row = out[kind]
        per_seed = ", ".join(f"{v:.2f}" for v in row["finals"])
        print(
            f"{kind:6s} final success {row['mean']:.3f} [{row['ci'][0]:.3f}, "
            f"{row['ci'][1]:.3f}] per seed: {per_seed}; {row['tuples']} tuples; {row['index']}"
        )
    print(f"difference (ivf - exact): {out['difference']['mean']:+.3f}")


if __name__ == "__main__":
    main()
