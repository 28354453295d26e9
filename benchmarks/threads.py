"""Thread counts: one run alone, and one run per core side by side, measured in one run.

Usage: python benchmarks/threads.py [--json] [--quick]

Each run is ``nnpolicy train`` (NN-2, Sparse Reacher, 3 iterations of 100 training and 50
evaluation episodes) in a process of its own, timed from start to exit. Two settings:
  auto       threads chosen per call (nnpolicy.threads: one thread for small work, a share of
             the cores for large work)
  all-cores  every pool takes every core (NNPOLICY_THREADS set to the core count), which is
             what faiss, OpenBLAS and MuJoCo's batch do when nothing limits them
Prints (or, with --json, one JSON object):
  cores                                the cores this process may use
  alone_auto_s / alone_all_cores_s     one run alone (median of 3 timings)
  side_by_side_auto_s / _all_cores_s   one run per core, started together (the slowest one;
                                       median of 3)
  auto_alone_over_all_cores_alone      at most about 1: choosing per call is no slower alone
  auto_side_by_side_over_alone         about 1: runs side by side take as long as one
  all_cores_side_by_side_over_alone    what oversubscribed thread pools cost
  search_ms_1e6_one_thread / _auto     one exact search of 100 state histories among 1e6
                                       (68 numbers each): where a team of threads does pay
  search_auto_over_one_thread
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from nnpolicy import threads
from nnpolicy.index import FlatIndex

REPEATS = 3
"""Each timing is the median of this many: the machine is shared and one timing is noisy."""
TRAIN = [
    "train",
    "--env",
    "nnpolicy/SparseReacher-v0",
    "--policy",
    "nn2",
    "--train-episodes",
    "100",
    "--eval-episodes",
    "50",
]


def timed_runs(count: int, iterations: int, fixed: int | None, scratch: Path) -> float:
    """Wall time until the slowest of ``count`` runs started together has exited."""
    env = dict(os.environ)
    env.pop(threads.FIXED, None)
    if fixed is not None:
        env[threads.FIXED] = str(fixed)
    command = [sys.executable, "-m", "nnpolicy.cli"]
    started = time.perf_counter()
    processes = [
        subprocess.Popen(
            [
                *command,
                *TRAIN,
                "--iterations",
                str(iterations),
                "--seed",
                str(seed),
                "--out",
                str(scratch / f"{fixed}-{count}-{seed}-{time.monotonic_ns()}"),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for seed in range(count)
    ]
    for process in processes:
        _, errors = process.communicate()
        if process.returncode != 0:
            raise SystemExit(f"a timed run failed:\n{errors.decode()[-2000:]}")
    return time.perf_counter() - started


def search_ms(count: int | None, stored: int, repeats: int) -> float:
    """Milliseconds for one exact search of 100 queries; ``count`` threads, or chosen per call."""
    rng = np.random.default_rng(0)
    index = FlatIndex(68)
    index.add(rng.standard_normal((stored, 68)).astype(np.float32))
    queries = rng.standard_normal((100, 68)).astype(np.float32)
    previous = os.environ.pop(threads.FIXED, None)
    if count is not None:
        os.environ[threads.FIXED] = str(count)
    try:
        index.search(queries)  # warm up
        started = time.perf_counter()
        for _ in range(repeats):
            index.search(queries)
        return 1000 * (time.perf_counter() - started) / repeats
    finally:
        os.environ.pop(threads.FIXED, None)
        if previous is not None:
            os.environ[threads.FIXED] = previous


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="1 iteration, 1e5 keys (a smoke test)")
    args = parser.parse_args()
    iterations = 1 if args.quick else 3
    stored = 100_000 if args.quick else 1_000_000
    cores = threads.cores()
    figures: dict[str, float | int] = {"cores": cores}
    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        timed_runs(1, 1, None, scratch)  # imports and files warmed once, for all settings alike
        for name, fixed in (("auto", None), ("all_cores", cores)):
            for key, count in (("alone", 1), ("side_by_side", cores)):
                times = [timed_runs(count, iterations, fixed, scratch) for _ in range(REPEATS)]
                figures[f"{key}_{name}_s"] = float(np.median(times))
    figures["auto_alone_over_all_cores_alone"] = (
        figures["alone_auto_s"] / figures["alone_all_cores_s"]
    )
    figures["auto_side_by_side_over_alone"] = (
        figures["side_by_side_auto_s"] / figures["alone_auto_s"]
    )
    figures["all_cores_side_by_side_over_alone"] = (
        figures["side_by_side_all_cores_s"] / figures["alone_all_cores_s"]
    )
    figures["search_ms_1e6_one_thread"] = search_ms(1, stored, 5)
    figures["search_ms_1e6_auto"] = search_ms(None, stored, 5)
    figures["search_auto_over_one_thread"] = (
        figures["search_ms_1e6_auto"] / figures["search_ms_1e6_one_thread"]
    )
    if args.json:
        print(json.dumps({k: round(v, 4) for k, v in figures.items()}))
        return
    for key, value in figures.items():
        print(f"{key:40s} {value:10.3f}" if isinstance(value, float) else f"{key:40s} {value:10d}")


if __name__ == "__main__":
    main()
