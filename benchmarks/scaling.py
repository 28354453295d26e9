"""How NN-2's cost grows with its buffer: 1e3 to 1e7 stored tuples, measured in one run.

Usage: python benchmarks/scaling.py [--json] [--max-tuples N] [--plot PNG]

One NN-2 buffer on Sparse Half-Cheetah (state histories of 4 observations, 68 numbers) is filled
with real random-action episodes of 200 steps, and at each size (1e3, 1e4, ... up to
--max-tuples, 1e7 by default) it measures:
  collect_steps_s    NN-2 training collection (100 exploring episodes, one batched query a step)
  query_ms_batch100  one batched query of 100 histories that NN-2 met acting on that buffer
  resident_mib       resident memory of the buffer and index (the process's growth since the
                     empty policy, after freed pages are returned)
  bytes_per_tuple    the same, per stored tuple
  index              the index backend at that size (--index auto: exact below 10,000 keys,
                     the inverted file above, retrained as the buffer grows)
With --plot, draws the three against the buffer size (log-log).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from buffers import acting_histories, cheetah_nn2, fill, resident_bytes
from nnpolicy.rollout.episodes import TRAIN


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--max-tuples", type=int, default=10_000_000)
    parser.add_argument("--plot", default=None, help="write the plot to this PNG")
    args = parser.parse_args()
    policy = cheetah_nn2()
    baseline = resident_bytes()
    rows: list[dict[str, Any]] = []
    size, iteration = 1_000, 100
    while size <= args.max_tuples:
        started = time.perf_counter()
        iteration = fill(policy, size, iteration)
        fill_s = time.perf_counter() - started
        memory = resident_bytes() - baseline
        started = time.perf_counter()
        batch = policy.run_episodes(100, TRAIN, 2, explore=True)
        collect = sum(len(e.actions) for e in batch) / (time.perf_counter() - started)
        queries = acting_histories(policy, episodes=1)[:100]
        policy.search(queries)  # warm up
        started = time.perf_counter()
        for _ in range(5):
            policy.search(queries)
        rows.append(
            {
                "tuples": policy.buffer.steps,
                "collect_steps_s": collect,
                "query_ms_batch100": 200 * (time.perf_counter() - started),
                "resident_mib": memory / 2**20,
                "bytes_per_tuple": memory / policy.buffer.steps,
                "index": policy.index.describe(),
                "fill_s": fill_s,
            }
        )
        size *= 10
    if args.plot:
        plot(rows, args.plot)
    if args.json:
        print(json.dumps({"rows": rows}))
        return
    print(f"{'tuples':>10s} {'steps/s':>9s} {'query ms':>9s} {'MiB':>8s} {'B/tuple':>8s}  index")
    for r in rows:
        print(
            f"{r['tuples']:10,d} {r['collect_steps_s']:9,.0f} {r['query_ms_batch100']:9.2f} "
            f"{r['resident_mib']:8.1f} {r['bytes_per_tuple']:8.0f}  {r['index']['backend']}"
        )


def plot(rows: list[dict[str, Any]], path: str) -> None:
    """Collection rate, query time and memory against the buffer size, on log-log axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = [r["tuples"] for r in rows]
    figure, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    panels = (
        ("collect_steps_s", "collection steps/s"),
        ("query_ms_batch100", "ms per query of 100"),
        ("resident_mib", "resident MiB"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        ax.loglog(sizes, [max(r[key], 1e-3) for r in rows], "o-")
        ax.set_xlabel("stored tuples")
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
    figure.suptitle("NN-2 on Sparse Half-Cheetah: cost against buffer size")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
