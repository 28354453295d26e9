"""Approximate search for large buffers: faiss's inverted-file index, and the automatic switch.

State histories lie on a low-dimensional set, so an inverted file (k-means cells, a few probed
per query) finds the exact nearest neighbour almost always; the automatic index measures how
often on the keys it holds, and records it, each time it (re)builds.
"""

from __future__ import annotations

import math
from typing import Any

import faiss
import numpy as np

from nnpolicy import threads
from nnpolicy.index.base import as_keys, check_k
from nnpolicy.index.exact import FaissIndex, FlatIndex
from nnpolicy.index.graph import HNSWIndex

RECALL_QUERIES = 256
APPROXIMATE = ("ivf", "hnsw")
"""The approximate indexes ``AutoIndex`` switches to."""
RECALL_FLOOR = 0.99
"""``--index auto``'s inverted file gives way to the graph once a build measures its recall
below this: 3 or more of ``RECALL_QUERIES`` missed. Measured by ``benchmarks/auto_recall.py``:
the builds of Sparse Reacher, Cart Pole and Double Pendulum's NN-2 runs stay above it,
Half-Cheetah's fall below it at 160,000 keys on some seeds, where the graph was measured closer
to exact and faster (``docs/speed.md``)."""


class IVFIndex(FaissIndex):
    """An inverted file: keys in k-means cells, ``nprobe`` cells searched per query.

    Keys are stored as 16-bit floats (faiss's ``IVF{nlist},SQfp16``): a search scans the probed
    cells from memory, so half the bytes is half the time, and half the memory; the rounding
    (about 1e-3 relative) only reorders near ties. It needs training on a sample of keys before
    the first ``add``; ``from_keys`` does both.

    Training and adding run on one thread: faiss's k-means and its assignment of keys to cells
    round with the threads they run on (centroids trained on one thread and on two differ), so
    cells made on a run's share of the cores would follow the other runs on the machine.
    """

    def __init__(self, dim: int, nlist: int, nprobe: int = 8):
        self.dim = dim
        self.nlist = nlist
        self._quantizer = faiss.IndexFlatL2(dim)  # kept here: the index does not own it
        self._index = faiss.IndexIVFScalarQuantizer(
            self._quantizer, dim, nlist, faiss.ScalarQuantizer.QT_fp16
        )
        self._index.nprobe = min(nprobe, nlist)
        # Keys keep the ids they were added with; rows are ids minus those removed before,
        # so that dropping the oldest keys needs neither retraining nor renumbering.
        self._index.set_direct_map_type(faiss.DirectMap.Hashtable)  # type: ignore[attr-defined]
        self._removed = 0
        self._next_id = 0

    @classmethod
    def from_keys(cls, keys: np.ndarray, nprobe: int = 8, seed: int = 0) -> IVFIndex:
        """Train on (a sample of) ``keys`` and add them all; about 4 sqrt(n) cells."""
        keys = as_keys(keys, keys.shape[1])
        nlist = max(1, min(int(4 * math.sqrt(len(keys))), len(keys) // 39))
        index = cls(keys.shape[1], nlist, nprobe)
        sample_size = min(len(keys), 40 * nlist)
        sample = np.random.default_rng(seed).choice(len(keys), sample_size, replace=False)
        index._index.cp.seed = seed
        index._index.cp.niter = 10
        index._index.cp.min_points_per_centroid = 1  # small buffers: one cell, no warning
        threads.apply(1)
        index._index.train(keys[np.sort(sample)])
        index.add(keys)
        return index

    def scanned_fraction(self) -> float:
        """The share of the keys in the probed cells, when the cells are about equal."""
        return min(1.0, int(self._index.nprobe) / self.nlist)

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys`` (the cells stay as trained), on one thread (see the class's note)."""
        keys = as_keys(keys, self.dim)
        ids = np.arange(self._next_id, self._next_id + len(keys), dtype=np.int64)
        threads.apply(1)
        self._index.add_with_ids(keys, ids)
        self._next_id += len(keys)

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Approximate nearest stored key of each query, never a missing one.

        A query whose probed cells are all empty (eviction empties cells) gets faiss's -1;
        those queries are searched again over every cell, which is exact up to the rounding.
        """
        distances, ids = super().search(queries)
        missing = np.flatnonzero(ids < 0)
        if len(missing):
            everywhere = faiss.SearchParametersIVF(nprobe=self.nlist)  # type: ignore[call-arg]
            again, again_ids = self._index.search(
                as_keys(queries[missing], self.dim), 1, params=everywhere
            )
            distances[missing], ids[missing] = again[:, 0], again_ids[:, 0]
        return distances, ids - self._removed

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Approximate ``k`` nearest stored keys of each query, nearest first, never missing.

        A query whose probed cells hold fewer than ``k`` keys is searched again over every
        cell, as ``search`` does for one.
        """
        k = check_k(k, len(self))
        keys = as_keys(queries, self.dim)
        self.use_threads_for(len(keys))
        distances, ids = self._index.search(keys, k)
        missing = np.flatnonzero((ids < 0).any(axis=1))
        if len(missing):
            everywhere = faiss.SearchParametersIVF(nprobe=self.nlist)  # type: ignore[call-arg]
            distances[missing], ids[missing] = self._index.search(
                keys[missing], k, params=everywhere
            )
        return distances, ids.astype(np.int64) - self._removed

    def all_keys(self) -> np.ndarray:
        """Every stored key, in row order (16-bit rounded)."""
        ids = np.arange(self._removed, self._next_id, dtype=np.int64)
        return self._index.reconstruct_batch(ids)

    def remove_first(self, count: int) -> None:
        """Remove the ``count`` oldest keys."""
        ids = np.arange(self._removed, self._removed + count, dtype=np.int64)
        # the hashtable direct map takes only an explicit id list (ids must outlive the call)
        self._index.remove_ids(faiss.IDSelectorArray(len(ids), faiss.swig_ptr(ids)))
        self._removed += count

    def reset(self) -> None:
        """Remove every key (the cells stay as trained)."""
        self._index.reset()
        self._removed = self._next_id = 0

    def to_bytes(self) -> bytes:
        """The trained index with its keys, in faiss's own serialisation."""
        return bytes(faiss.serialize_index(self._index))

    @classmethod
    def from_bytes(cls, data: bytes, removed: int, next_id: int) -> IVFIndex:
        """The index ``to_bytes`` wrote; ``removed`` and ``next_id`` as they were then."""
        index = cls.__new__(cls)
        loaded = faiss.deserialize_index(np.frombuffer(data, dtype=np.uint8))
        if not isinstance(loaded, faiss.IndexIVFScalarQuantizer):
            raise ValueError(f"expected an IVF scalar-quantizer index, got {type(loaded).__name__}")
        index._index = loaded
        index._quantizer = loaded.quantizer  # type: ignore[assignment]
        index.dim, index.nlist = int(loaded.d), int(loaded.nlist)
        index._removed, index._next_id = int(removed), int(next_id)
        if len(index) != next_id - removed:
            raise ValueError(
                f"the index holds {len(index)} keys, its record says {next_id - removed}"
            )
        return index

    def matches(self, rows: np.ndarray, expected: np.ndarray) -> bool:
        """Whether the keys at ``rows`` are ``expected``, to the 16-bit rounding."""
        stored = self._index.reconstruct_batch(np.asarray(rows, dtype=np.int64) + self._removed)
        expected = as_keys(expected, self.dim)
        # Cells store each key's residual from its centroid in 16 bits: the rounding scales with
        # the whole residual (a velocity of 100 beside an angle of 0.2; a small key in a cell
        # whose centroid lies far off), so compare whole keys, to the size of their residuals.
        _, cells = self._quantizer.search(expected, 1)
        residual = expected - self._quantizer.reconstruct_batch(cells[:, 0])
        scale = np.maximum(np.linalg.norm(expected, axis=1), np.linalg.norm(residual, axis=1))
        error = np.linalg.norm(stored - expected, axis=1)
        return bool(np.all(error <= 2e-3 * scale + 1e-3))

    def state_numbers(self) -> dict[str, int]:
        """What ``from_bytes`` needs beside the index."""
        return {"removed": self._removed, "next_id": self._next_id}

    def describe(self) -> dict[str, Any]:
        """Backend and settings, for a run's metadata."""
        return {"backend": "ivf-sqfp16", "nlist": self.nlist, "nprobe": int(self._index.nprobe)}


def measured_recall(index: Any, keys: np.ndarray, seed: int = 0) -> float:
    """Fraction of queries near the stored keys for which ``index`` finds the exact nearest.

    Each query is a stored key moved, in a random direction, by that key's distance to its
    nearest other key: as far from the data as the data are from each other, which is where the
    states met while acting lie. A tie in distance counts as found.
    """
    rng = np.random.default_rng(seed)
    keys = as_keys(keys, keys.shape[1])
    picks = keys[np.sort(rng.choice(len(keys), min(RECALL_QUERIES, len(keys)), replace=False))]
    gaps, _ = faiss.knn(picks, keys, 2)  # the first neighbour is the key itself
    direction = rng.standard_normal(picks.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return recall_against_exact(index, picks + np.sqrt(gaps[:, 1:2]) * direction, keys)


def recall_against_exact(index: Any, queries: np.ndarray, keys: np.ndarray) -> float:
    """Fraction of ``queries`` whose nearest key ``index`` finds, judged by exact search."""
    queries, keys = as_keys(queries, keys.shape[1]), as_keys(keys, keys.shape[1])
    true_distances, true_rows = faiss.knn(queries, keys, 1)
    distances, rows = index.search(queries)
    # Distances are float32 sums computed in different orders: allow for their rounding (in
    # float64, where faiss's largest float32 for an empty result cannot overflow).
    tie = (
        distances.astype(np.float64) <= true_distances[:, 0].astype(np.float64) * (1 + 1e-3) + 1e-9
    )
    return float(np.mean((rows == true_rows[:, 0]) | tie))


class AutoIndex:
    """Exact search while small; an approximate index once it holds ``switch_at`` keys.

    Exact search costs about a millisecond a step for ten queries against 10,000 keys on one
    core, twenty times what the inverted file costs, and collection makes one query a step.

    ``approximate`` names the index it switches to: ``ivf``, the inverted file, is retrained
    whenever the number of keys has grown ``growth`` times since its last training, or when half
    of the keys it was trained on have been evicted (its cells then describe data that is gone),
    so its cells keep fitting the data; ``hnsw``, the graph, needs no training, only grows, and
    rebuilds itself after evictions. Each (re)build, and for the graph each ``growth``-fold
    growth, measures recall. ``state`` and ``restore`` carry the approximate index across a
    save, so that a loaded policy searches exactly as the live one did.
    """

    def __init__(
        self,
        dim: int,
        switch_at: int = 10_000,
        nprobe: int = 8,
        growth: float = 4.0,
        approximate: str = "ivf",
        recall_floor: float | None = None,
    ):
        if approximate not in APPROXIMATE:
            raise ValueError(f"approximate must be one of {', '.join(APPROXIMATE)}")
        self.dim = dim
        self.switch_at = switch_at
        self.nprobe = nprobe
        self.growth = growth
        self.approximate = approximate
        self.recall_floor = recall_floor
        self._first_kind = approximate
        self.replaced_recall: float | None = None
        """The inverted file's recall at the build where the graph replaced it, if it did."""
        self._exact: FlatIndex | None = FlatIndex(dim)
        self._approx: IVFIndex | HNSWIndex | None = None
        self._trained_at = 0
        self._removed_since_training = 0
        self.recall: float | None = None

    def __len__(self) -> int:
        return len(self._approx) if self._approx is not None else len(self._exact or [])

    @property
    def holds_graph(self) -> bool:
        """Whether the active backend is the graph (``hnsw`` once it holds a key, ``auto`` once
        it has chosen it).
        """
        return isinstance(self._approx, HNSWIndex)

    @property
    def answers_alone(self) -> bool:
        """True once the graph is active (see ``NeighbourIndex.answers_alone``)."""
        return self.holds_graph

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys``, switching to (or retraining) the approximate index when due."""
        if self._approx is None:
            assert self._exact is not None
            self._exact.add(keys)
            if len(self._exact) >= self.switch_at:
                self._build(self._exact.all_keys())
            return
        self._approx.add(keys)
        if len(self._approx) >= self.growth * self._trained_at:
            if isinstance(self._approx, IVFIndex):
                self._build(self._approx.all_keys())
            else:  # a graph fits whatever it holds: only measure it again
                self._measure(self._approx.all_keys())

    def _build(self, keys: np.ndarray) -> None:
        threads.apply(threads.share())  # k-means and the recall check are large work
        if self.approximate == "ivf":
            self._approx = IVFIndex.from_keys(keys, self.nprobe)
        else:
            self._approx = HNSWIndex.from_keys(keys)
        self._exact = None
        self._removed_since_training = 0
        self._measure(keys)
        assert self.recall is not None
        floor = self.recall_floor
        if self.approximate == "ivf" and floor is not None and self.recall < floor:
            self.replaced_recall = self.recall
            self.approximate = "hnsw"
            self._build(keys)

    def _measure(self, keys: np.ndarray) -> None:
        threads.apply(threads.share())
        self._trained_at = len(keys)
        self.recall = measured_recall(self._approx, keys)

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest stored key of each query (approximate once switched)."""
        active = self._approx if self._approx is not None else self._exact
        assert active is not None
        return active.search(queries)

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest stored keys of each query (approximate once switched)."""
        active = self._approx if self._approx is not None else self._exact
        assert active is not None
        return active.knn(queries, k)

    def knn_from(
        self, queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``knn``, begun at ``starts`` once the active backend is the graph."""
        active = self._approx if self._approx is not None else self._exact
        assert active is not None
        return active.knn_from(queries, k, starts, ef)

    def remove_first(self, count: int) -> None:
        """Remove the ``count`` oldest keys, from whichever backend is active."""
        if self._approx is None:
            assert self._exact is not None
            self._exact.remove_first(count)
            return
        self._approx.remove_first(count)
        if not isinstance(self._approx, IVFIndex):
            return  # the graph rebuilds itself
        self._removed_since_training += count
        if 2 * self._removed_since_training >= self._trained_at and len(self._approx) > 0:
            self._build(self._approx.all_keys())

    def reset(self) -> None:
        """Remove every key and go back to exact search."""
        self._exact, self._approx, self._trained_at = FlatIndex(self.dim), None, 0
        self.recall, self._removed_since_training = None, 0
        self.approximate, self.replaced_recall = self._first_kind, None

    def describe(self) -> dict[str, Any]:
        """Which backend is active, and its measured recall once approximate."""
        if self._approx is None:
            return {"backend": "exact", "switch_at": self.switch_at}
        measured = "trained_on" if isinstance(self._approx, IVFIndex) else "measured_on"
        described = {**self._approx.describe(), "recall": self.recall, measured: self._trained_at}
        if self.replaced_recall is not None:
            described["replaced_ivf_recall"] = self.replaced_recall
        return described

    def state(self) -> tuple[dict[str, Any], bytes | None]:
        """What ``restore`` needs: plain numbers, and the approximate index if one is active.

        While exact, the keys are all there is: None, rebuilt from the buffer on loading.
        """
        if self._approx is None:
            return {"backend": "exact"}, None
        numbers = {
            "backend": self.approximate,
            "trained_at": self._trained_at,
            "removed_since_training": self._removed_since_training,
            "recall": self.recall,
            **self._approx.state_numbers(),
        }
        if self.replaced_recall is not None:
            numbers["replaced_ivf_recall"] = self.replaced_recall
        return numbers, self._approx.to_bytes()

    def restore(self, numbers: dict[str, Any], data: bytes, keys: np.ndarray) -> None:
        """Take up the approximate index that ``state`` described, checked against ``keys``.

        ``keys`` are the buffer's keys in row order: the restored index must be of this kind,
        hold as many keys, of this dimension, and a sample of them read back must match.
        """
        backend = numbers["backend"]
        # an automatic index whose inverted file fell below its recall floor holds the graph
        may_hold = (
            {self._first_kind, "hnsw"} if self.recall_floor is not None else {self._first_kind}
        )
        if backend not in may_hold:
            raise ValueError(f"it holds an index of kind {backend!r}, not {self._first_kind!r}")
        kind = IVFIndex if backend == "ivf" else HNSWIndex
        approx = kind.from_bytes(data, int(numbers["removed"]), int(numbers["next_id"]))
        if approx.dim != self.dim or len(approx) != len(keys):
            raise ValueError(
                f"the saved index holds {len(approx)} keys of size {approx.dim}; the buffer has "
                f"{len(keys)} of size {self.dim}"
            )
        sample = np.unique(np.linspace(0, len(keys) - 1, min(len(keys), 64)).astype(np.int64))
        if not approx.matches(sample, keys[sample]):
            raise ValueError("the saved index does not hold the buffer's keys")
        self._approx, self._exact, self.approximate = approx, None, backend
        replaced = numbers.get("replaced_ivf_recall")
        self.replaced_recall = None if replaced is None else float(replaced)
        self._trained_at = int(numbers["trained_at"])
        self._removed_since_training = int(numbers["removed_since_training"])
        recall = numbers.get("recall")
        self.recall = None if recall is None else float(recall)
