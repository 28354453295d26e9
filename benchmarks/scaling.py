"""How NN-2's cost grows with its buffer: 1e3 to 1e7 stored tuples, measured in one run.

Usage: python benchmarks/scaling.py [--json] [--max-tuples N] [--plot PNG] [--index KIND]
                                    [--guidance K --guide-tolerance T [--guide-ef E]]

One NN-2 buffer on Sparse Half-Cheetah (state histories of 4 observations, 68 numbers) is filled
with real random-action episodes of 200 steps, and at each size (1e3, 1e4, ... up to
--max-tuples, 1e7 by default) it measures:
  collect_steps_s    NN-2 training collection, every step searching the index (--guidance 0;
                     100 exploring episodes, one batched query a step; the median of 3
                     collections of the same episodes)
  query_ms_batch100  one batched query of 100 histories that NN-2 met acting on that buffer
  resident_mib       resident memory of the buffer and index (the process's growth since the
                     empty policy, after freed pages are returned)
  bytes_per_tuple    the same, per stored tuple
  stored_while_timed tuples that the row's timed collections stored (exploring episodes that
                     succeeded; 0 unless the buffer is small, where the first collection can
                     store one and those after it run on the larger buffer, which ``tuples``,
                     counted after them, gives)
  index              the index backend at that size (--index auto: exact below 10,000 keys,
                     the inverted file above, retrained as the buffer grows, the graph once
                     a build's recall is below 0.99; auto-ivf: never the graph)
With --guidance K, each size also measures the same collection under successor-guided search
(``--guidance K --guide-tolerance T --guide-ef E`` of ``nnpolicy train``, on the same buffer
and index; E, on the graph, begins the search of a step that searches at the successors):
  guided_collect_steps_s   its collection rate
  guided_searched_share    the share of its steps that searched the index
The top level's step_time_ratio (and guided_step_time_ratio) is NN-2's time a collection step
at the largest size over that at 10,000 tuples. Each row also goes to stderr, as one JSON
line, as soon as it is measured. With --plot, draws collection rate, query time
and memory against the buffer size (log-log).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from buffers import (
    acting_histories,
    add_guidance_options,
    check_guidance,
    cheetah_nn2,
    fill,
    guided,
    resident_bytes,
)
from nnpolicy.index import INDEX_KINDS
from nnpolicy.policies import NN2
from nnpolicy.rollout.episodes import TRAIN

RATIO_BASE = 10_000
"""The buffer size that the step-time ratios divide by."""
REPEATS = 3


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--max-tuples", type=int, default=10_000_000)
    parser.add_argument("--plot", default=None, help="write the plot to this PNG")
    parser.add_argument("--index", default="auto", choices=INDEX_KINDS)
    add_guidance_options(parser, "K: also measure guided collection")
    args = parser.parse_args()
    check_guidance(parser, args)
    if args.max_tuples < 1_000:
        parser.error("--max-tuples must be at least 1000, the first size measured")
    policy = cheetah_nn2(args.index, guidance=0)
    baseline = resident_bytes()
    rows: list[dict[str, Any]] = []
    size, iteration = 1_000, 100
    while size <= args.max_tuples:
        started = time.perf_counter()
        iteration = fill(policy, size, iteration)
        fill_s = time.perf_counter() - started
        memory = resident_bytes() - baseline
        before = policy.buffer.steps
        collect, _ = collection_rate(policy, 0, 0.0, 0)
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
                "bytes_per_tuple": memory / before,
                "index": policy.index.describe(),
                "fill_s": fill_s,
            }
        )
        if args.guidance:
            rate, share = collection_rate(
                policy, args.guidance, args.guide_tolerance, args.guide_ef, args.guide_gap
            )
            rows[-1].update(guided_collect_steps_s=rate, guided_searched_share=share)
        rows[-1].update(tuples=policy.buffer.steps, stored_while_timed=policy.buffer.steps - before)
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)  # a long run's partial result
        size *= 10
    result: dict[str, Any] = {"index": args.index, "rows": rows}
    result["step_time_ratio"] = step_time_ratio(rows, "collect_steps_s")
    if args.guidance:
        result.update(guidance=args.guidance, guide_tolerance=args.guide_tolerance)
        if args.guide_ef:
            result["guide_ef"] = args.guide_ef
        if args.guide_gap:
            result["guide_gap"] = args.guide_gap
        result["guided_step_time_ratio"] = step_time_ratio(rows, "guided_collect_steps_s")
    if args.plot:
        label = guided_label(args.guidance, args.guide_tolerance, args.guide_ef, args.guide_gap)
        plot(rows, args.plot, label)
    if args.json:
        print(json.dumps(result))
        return
    print(f"{'tuples':>10s} {'steps/s':>9s} {'query ms':>9s} {'MiB':>8s} {'B/tuple':>8s}  index")
    for r in rows:
        print(
            f"{r['tuples']:10,d} {r['collect_steps_s']:9,.0f} {r['query_ms_batch100']:9.2f} "
            f"{r['resident_mib']:8.1f} {r['bytes_per_tuple']:8.0f}  {r['index']['backend']}"
            + (
                f"  guided {r['guided_collect_steps_s']:,.0f} steps/s, "
                f"{r['guided_searched_share']:.0%} searched"
                if args.guidance
                else ""
            )
            + (
                f"  ({r['stored_while_timed']:,} stored while timed)"
                if r["stored_while_timed"]
                else ""
            )
        )
    for key in ("step_time_ratio", "guided_step_time_ratio"):
        if key in result:
            print(f"{key}: {result[key]}")


def collection_rate(
    policy: NN2, guidance: int, tolerance: float, ef: int, gap: float = 0.0
) -> tuple[float, float]:
    """NN-2's training collection, steps/s, under a guidance setting; and its searched share.

    The same 100 exploring episodes whatever the setting, collected ``REPEATS`` times (the
    median rate: one collection at a small buffer lasts about a second, within the machine's
    noise); the share is the steps whose query reached the index (1 without guidance).
    """
    with guided(policy, guidance, tolerance, ef, gap) as searched:
        rates = []
        for _ in range(REPEATS):
            searched[0] = 0
            started = time.perf_counter()
            batch = policy.run_episodes(100, TRAIN, 2, explore=True)
            rates.append(sum(len(e.actions) for e in batch) / (time.perf_counter() - started))
    steps = sum(len(e.actions) for e in batch)
    return float(np.median(rates)), (searched[0] / steps if guidance else 1.0)


def step_time_ratio(rows: list[dict[str, Any]], rate: str) -> float | None:
    """Time a step at the largest size over that at ``RATIO_BASE`` tuples (None below it)."""
    base = [r for r in rows if r["tuples"] >= RATIO_BASE]
    if len(base) < 2:
        return None
    return float(base[0][rate] / base[-1][rate])


def guided_label(guidance: int, tolerance: float, ef: int, gap: float = 0.0) -> str:
    """The plot's name for the guided curve: the search begun at the successors at every step
    (T -1), or successor-guided search at T (and gap G; its searches begun there with E).
    """
    if ef and tolerance <= -1:
        return f"begun at the successors (K {guidance}, E {ef})"
    settings = [f"K {guidance}", f"T {tolerance:g}"]
    if gap:
        settings.append(f"G {gap:g}")
    if ef:
        settings.append(f"E {ef}")
    return f"successor-guided ({', '.join(settings)})"


def plot(rows: list[dict[str, Any]], path: str, guided_name: str = "") -> None:
    """Collection rate, query time and memory against the buffer size, on log-log axes;
    the guided collection, where measured, drawn as ``guided_name``.
    """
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
        ax.loglog(sizes, [max(r[key], 1e-3) for r in rows], "o-", label="unguided")
        if key == "collect_steps_s" and "guided_collect_steps_s" in rows[0]:
            guided = [r["guided_collect_steps_s"] for r in rows]
            ax.loglog(sizes, guided, "s--", label=guided_name)
            ax.legend(fontsize=8)
        ax.set_xlabel("stored tuples")
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
    figure.suptitle("NN-2 on Sparse Half-Cheetah: cost against buffer size")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
