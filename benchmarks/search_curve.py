"""Queries per second against recall for nearest-neighbour backends at 1e6 NN-2 tuples.

Usage: python benchmarks/search_curve.py [--json] [--tuples N] [--plot PNG]

Stored keys are real: the state histories (4 observations, 68 numbers) of random-action
Sparse Half-Cheetah episodes of 200 steps, as NN-2 stores them. Queries are the histories NN-2
meets while acting on that buffer (1,000 of them), searched in batches of 100 as collection
searches. For each backend and setting it prints the recall (the share of queries whose exact
nearest key is found, a tie in distance counting as found), the queries per second, and the
milliseconds for a batch of 100, on the threads ``nnpolicy.threads`` would give that call.
Backends:
  exact          faiss IndexFlatL2 (recall 1 by definition)
  ivf-sqfp16     nnpolicy's inverted file (about 4 sqrt(n) cells, 16-bit keys), nprobe swept
  ivf-flat       the same cells, float32 keys, nprobe swept
  hnsw32         faiss IndexHNSWFlat, 32 links, efSearch swept
  pca32-exact    a fixed 32-number projection (PCA of the keys), then exact search
With --plot, draws the curve (log queries per second against recall), the form faiss's own
benchmarks use.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from typing import Any

import faiss
import numpy as np

from buffers import acting_histories, cheetah_nn2, fill
from nnpolicy import threads

BATCH = 100


def buffer_and_queries(tuples: int) -> tuple[np.ndarray, np.ndarray]:
    """The keys of an NN-2 buffer of random episodes, and the histories NN-2 meets acting."""
    policy = cheetah_nn2()
    fill(policy, tuples)
    return policy.keys(0).astype(np.float32), acting_histories(policy)


def timed(search: Callable[[np.ndarray], np.ndarray], queries: np.ndarray) -> tuple[float, Any]:
    """Seconds to search every query in batches of ``BATCH``, and the rows found."""
    search(queries[:BATCH])  # warm up
    started = time.perf_counter()
    rows = [search(queries[at : at + BATCH]) for at in range(0, len(queries), BATCH)]
    return time.perf_counter() - started, np.concatenate(rows)


def faiss_search(index: Any, dim: int) -> Callable[[np.ndarray], np.ndarray]:
    """Nearest row of each query in a faiss index, on the threads the call would get."""

    def search(batch: np.ndarray) -> np.ndarray:
        threads.apply(threads.search_threads(len(batch), index.ntotal, dim))
        return index.search(np.ascontiguousarray(batch), 1)[1][:, 0]

    return search


def recall(rows: np.ndarray, keys: np.ndarray, queries: np.ndarray, best: np.ndarray) -> float:
    """Share of queries whose returned row is as near as the exact nearest (float32 rounding)."""
    found = ((keys[rows] - queries) ** 2).sum(axis=1)
    return float(np.mean(found <= best * (1 + 1e-3) + 1e-9))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--tuples", type=int, default=1_000_000)
    parser.add_argument("--plot", default=None, help="write the curve to this PNG")
    args = parser.parse_args()
    built = time.perf_counter()
    keys, queries = buffer_and_queries(args.tuples)
    dim = keys.shape[1]
    points: list[dict[str, Any]] = []
    out: dict[str, Any] = {"tuples": len(keys), "dim": dim, "queries": len(queries)}
    out["buffer_build_s"] = time.perf_counter() - built

    exact = faiss.IndexFlatL2(dim)
    exact.add(keys)
    seconds, truth = timed(faiss_search(exact, dim), queries)
    best = ((keys[truth] - queries) ** 2).sum(axis=1)

    def measure(name: str, setting: str, search: Callable[[np.ndarray], np.ndarray]) -> None:
        seconds, rows = timed(search, queries)
        points.append(
            {
                "backend": name,
                "setting": setting,
                "recall": recall(rows, keys, queries, best),
                "queries_per_s": len(queries) / seconds,
                "ms_per_batch100": 1000 * seconds * BATCH / len(queries),
            }
        )

    measure("exact", "", faiss_search(exact, dim))
    nlist = max(1, min(int(4 * math.sqrt(len(keys))), len(keys) // 39))
    sample = keys[np.random.default_rng(0).choice(len(keys), min(len(keys), 40 * nlist), False)]
    for name, quantised in (("ivf-sqfp16", True), ("ivf-flat", False)):
        coarse = faiss.IndexFlatL2(dim)
        if quantised:
            ivf: Any = faiss.IndexIVFScalarQuantizer(
                coarse, dim, nlist, faiss.ScalarQuantizer.QT_fp16
            )
        else:
            ivf = faiss.IndexIVFFlat(coarse, dim, nlist)
        ivf.cp.seed, ivf.cp.niter = 0, 10
        threads.apply(threads.share())
        started = time.perf_counter()
        ivf.train(sample)
        ivf.add(keys)
        out[f"{name}_build_s"] = time.perf_counter() - started
        for nprobe in (8, 16, 32, 64, 128):
            ivf.nprobe = nprobe
            measure(name, f"nprobe={nprobe}", faiss_search(ivf, dim))
    hnsw = faiss.IndexHNSWFlat(dim, 32)
    threads.apply(threads.share())
    started = time.perf_counter()
    hnsw.add(keys)
    out["hnsw32_build_s"] = time.perf_counter() - started
    for ef in (16, 32, 64, 128, 256):
        hnsw.hnsw.efSearch = ef
        measure("hnsw32", f"efSearch={ef}", faiss_search(hnsw, dim))
    pca = faiss.PCAMatrix(dim, 32)
    pca.train(sample)
    projected = faiss.IndexPreTransform(pca, faiss.IndexFlatL2(32))
    projected.add(keys)
    measure("pca32-exact", "", faiss_search(projected, 32))
    out["exact_batch100_ms"] = 1000 * seconds * BATCH / len(queries)
    out["curve"] = points
    if args.plot:
        plot(points, args.plot, len(keys))
    if args.json:
        print(json.dumps(out))
        return
    for key, value in out.items():
        if key != "curve":
            print(f"{key:24s} {value}")
    print(f"{'backend':14s} {'setting':14s} {'recall':>7s} {'queries/s':>10s} {'ms/100':>8s}")
    for p in points:
        print(
            f"{p['backend']:14s} {p['setting']:14s} {p['recall']:7.3f} "
            f"{p['queries_per_s']:10.0f} {p['ms_per_batch100']:8.2f}"
        )


def plot(points: list[dict[str, Any]], path: str, tuples: int) -> None:
    """The curve, one line per backend: recall across, queries per second up (log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7, 4.2))
    for backend in dict.fromkeys(p["backend"] for p in points):
        mine = [p for p in points if p["backend"] == backend]
        axes.plot(
            [p["recall"] for p in mine], [p["queries_per_s"] for p in mine], "o-", label=backend
        )
    axes.set_yscale("log")
    axes.set_xlabel("recall on the histories NN-2 meets acting")
    axes.set_ylabel("queries per second (batches of 100)")
    axes.set_title(f"Nearest-neighbour search among {tuples:,} Half-Cheetah histories")
    axes.axvline(0.95, color="grey", linestyle=":", linewidth=1)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
