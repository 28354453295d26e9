"""Approximate search on a graph: faiss's HNSW index, grown key by key, with the oldest evicted.

A navigable small-world graph needs no training, so a growing buffer only adds to it; its search
visits ``ef_search`` candidates, about as many distances as a probed cell holds, and finds the
exact neighbour of NN-2's Half-Cheetah histories far more often than an inverted file of equal
speed (``benchmarks/search_curve.py``).

faiss cannot take a node out of the graph. Evicting the oldest keys therefore marks them dead:
searches skip them through an id range, they still route searches across the graph, and once
they are half of it the graph is built again from the live keys.

A graph built on several threads depends on their timing, and faiss draws each new node's level
from a generator that a saved graph does not keep. Keys are therefore added on one thread, from a
generator seeded by the number of keys already in the graph: the same keys, added in the same
batches, give the same graph, whether or not it was saved and loaded between two batches.
"""

from __future__ import annotations

from typing import Any

import faiss
import numpy as np

from nnpolicy import threads
from nnpolicy.index.base import as_keys, check_k
from nnpolicy.index.exact import FaissIndex

LINKS = 32
EF_SEARCH = 32
EF_CONSTRUCTION = 40
LEVEL_SEED = 12345  # faiss's own seed for a new graph


class HNSWIndex(FaissIndex):
    """faiss's ``IndexHNSWFlat``: float32 keys, ``links`` links a node, ``ef_search`` candidates.

    Rows are numbered from the oldest live key; ids ``< removed`` are dead (evicted).
    """

    def __init__(
        self,
        dim: int,
        links: int = LINKS,
        ef_search: int = EF_SEARCH,
        ef_construction: int = EF_CONSTRUCTION,
    ):
        self.dim = dim
        self._index = faiss.IndexHNSWFlat(dim, links)
        self._index.hnsw.efSearch = ef_search
        self._index.hnsw.efConstruction = ef_construction
        self._removed = 0

    @classmethod
    def from_keys(cls, keys: np.ndarray, **settings: int) -> HNSWIndex:
        """A graph of ``keys``."""
        index = cls(keys.shape[1], **settings)
        index.add(keys)
        return index

    def __len__(self) -> int:
        return int(self._index.ntotal) - self._removed

    @property
    def answers_alone(self) -> bool:
        """True: each query walks the graph on its own."""
        return True

    @property
    def links(self) -> int:
        """Links a node has on the graph's base level (faiss's M)."""
        return int(self._index.hnsw.nb_neighbors(1))

    @property
    def ef_search(self) -> int:
        """Candidates a search keeps (faiss's efSearch)."""
        return int(self._index.hnsw.efSearch)

    def scanned_fraction(self) -> float:
        """About the share of the keys one query compares itself with: its candidates' links."""
        return min(1.0, 4 * self.ef_search * self.links / max(len(self), 1))

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys``, on one thread (see the module's note on determinism)."""
        keys = as_keys(keys, self.dim)
        threads.apply(1)
        level_seed = LEVEL_SEED + int(self._index.ntotal)
        self._index.hnsw.rng = faiss.RandomGenerator(level_seed)  # type: ignore[attr-defined]
        self._index.add(keys)

    def knn(
        self, queries: np.ndarray, k: int, ef: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Approximate ``k`` nearest live keys of each query, nearest first, never missing.

        ``ef``: the candidates this search keeps, instead of the graph's ``ef_search``. A query
        for which the graph search found fewer than ``k`` live keys (possible only among many
        dead ones) is answered by exact search over the live keys.
        """
        k = check_k(k, len(self))
        keys = as_keys(queries, self.dim)
        self.use_threads_for(len(keys))
        if self._removed or ef is not None:
            # live: the selector params points to
            params, live = self._live_only(self.ef_search if ef is None else int(ef))
            distances, ids = self._index.search(keys, k, params=params)
        else:
            distances, ids = self._index.search(keys, k)
        self._answer_missing_exactly(keys, distances, ids)
        return distances, ids.astype(np.int64) - self._removed

    def _live_only(self, ef: int) -> tuple[Any, Any]:
        """Search parameters that keep ``ef`` candidates and skip the dead keys, and their
        selector, which the caller must hold until the search returns (faiss only points to it).
        """
        live = faiss.IDSelectorRange(self._removed, int(self._index.ntotal))
        params = faiss.SearchParametersHNSW(efSearch=ef)  # type: ignore[call-arg]
        if self._removed:
            params.sel = live
        return params, live

    def _answer_missing_exactly(
        self, keys: np.ndarray, distances: np.ndarray, ids: np.ndarray
    ) -> None:
        """Rows where the graph found fewer than k live keys: exact search over the live keys.

        One row at a time on one thread, so that a row's answer is the same whatever rows share
        its batch and however many threads the run has: faiss's exact distances for a batch on
        several threads, or for a batch large enough for BLAS, round differently from one
        query's on one thread. Nor is BLAS safe here: the streams of a batch
        (``rollout.streams``) search the graph side by side, and faiss's BLAS (an OpenMP build
        of OpenBLAS) returns wrong neighbours when two threads call it at once.
        """
        if ids.size == 0 or ids.min() >= 0:
            return  # the usual case, told at the cost of one pass
        live = self.all_keys()
        with threads.pinned(1):
            threads.apply(1)
            for row in np.flatnonzero((ids < 0).any(axis=1)):
                distances[row], found = faiss.knn(keys[row : row + 1], live, ids.shape[1])
                ids[row] = found[0] + self._removed

    def knn_from(
        self, queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Approximate ``k`` nearest live keys, each query's search begun at its ``starts``.

        The search skips the graph's upper layers and walks its bottom layer from the given
        rows (faiss's ``search_level_0``, every start a candidate at once), keeping ``ef``
        candidates. Begun next to the answer, it needs fewer candidates than a search from the
        graph's top for the same recall (``benchmarks/started_search.py``). A query without a
        valid start is searched from the top, as ``knn`` does.
        """
        k = check_k(k, len(self))
        keys = as_keys(queries, self.dim)
        starts = np.asarray(starts, dtype=np.int64).reshape(len(keys), -1)
        # a start given twice would be reported twice: keep one of each
        starts = np.sort(np.where((starts >= 0) & (starts < len(self)), starts, -1), axis=1)
        valid = starts >= 0
        valid[:, 1:] &= starts[:, 1:] != starts[:, :-1]
        has_start = valid.any(axis=1)
        begun, top = np.flatnonzero(has_start), np.flatnonzero(~has_start)
        distances = np.empty((len(keys), k), dtype=np.float32)
        ids = np.full((len(keys), k), -1, dtype=np.int64)
        if len(top):
            distances[top], rows = self.knn(keys[top], k)
            ids[top] = rows + self._removed
        if len(begun):
            distances[begun], ids[begun] = self._walk_from(
                keys[begun], starts[begun], valid[begun], ef, k
            )
        self._answer_missing_exactly(keys, distances, ids)
        return distances, ids - self._removed

    def _walk_from(
        self, keys: np.ndarray, starts: np.ndarray, valid: np.ndarray, ef: int, k: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """The bottom-layer search of ``knn_from``: squared distances and faiss ids, (b, k)."""
        keys = np.ascontiguousarray(keys)
        # faiss stops at the first -1: valid starts first, nearest first
        entry = np.where(valid, starts + self._removed, -1)
        stored = self._index.reconstruct_batch(np.where(valid, entry, self._removed).ravel())
        near = ((stored.reshape(*entry.shape, -1) - keys[:, None, :]) ** 2).sum(axis=2)
        near = np.where(valid, near, np.inf)
        order = np.argsort(near, axis=1, kind="stable")
        entry = np.ascontiguousarray(np.take_along_axis(entry, order, axis=1), dtype=np.int32)
        near = np.ascontiguousarray(np.take_along_axis(near, order, axis=1), dtype=np.float32)
        params, live = self._live_only(max(int(ef), k))  # live: the selector params points to
        found_d = np.empty((len(keys), k), dtype=np.float32)
        found = np.empty((len(keys), k), dtype=np.int64)
        self.use_threads_for(len(keys))
        self._index.search_level_0(
            len(keys),
            faiss.swig_ptr(keys),
            k,
            faiss.swig_ptr(entry),
            faiss.swig_ptr(near),
            faiss.swig_ptr(found_d),
            faiss.swig_ptr(found),
            entry.shape[1],
            2,  # every start a candidate of one search (1: one search per start)
            params,
        )
        return found_d, found

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Approximate nearest live key of each query, never a missing one."""
        if len(self) == 0:
            raise ValueError("search in an empty index")
        distances, rows = self.knn(queries, 1)
        return distances[:, 0], rows[:, 0]

    def all_keys(self) -> np.ndarray:
        """Every live key, in row order (exactly as added: the graph keeps float32 keys)."""
        return self._index.reconstruct_n(self._removed, len(self))

    def remove_first(self, count: int) -> None:
        """Evict the ``count`` oldest keys; rebuild the graph once half of it is dead."""
        if not 0 <= count <= len(self):
            raise ValueError(f"cannot remove {count} of {len(self)} keys")
        self._removed += count
        if 2 * self._removed >= int(self._index.ntotal):
            live = self.all_keys()
            self.reset()
            self.add(live)

    def reset(self) -> None:
        """Remove every key (the settings stay)."""
        self._index.reset()
        self._removed = 0

    def matches(self, rows: np.ndarray, expected: np.ndarray) -> bool:
        """Whether the live keys at ``rows`` are ``expected`` (float32, so exactly)."""
        stored = self._index.reconstruct_batch(np.asarray(rows, dtype=np.int64) + self._removed)
        return bool(np.array_equal(stored, as_keys(expected, self.dim)))

    def state_numbers(self) -> dict[str, int]:
        """What ``from_bytes`` needs beside the graph."""
        return {"removed": self._removed, "next_id": int(self._index.ntotal)}

    def to_bytes(self) -> bytes:
        """The graph with its keys, in faiss's own serialisation."""
        return bytes(faiss.serialize_index(self._index))

    @classmethod
    def from_bytes(cls, data: bytes, removed: int, next_id: int) -> HNSWIndex:
        """The graph ``to_bytes`` wrote; ``removed`` and ``next_id`` as they were then."""
        index = cls.__new__(cls)
        loaded = faiss.deserialize_index(np.frombuffer(data, dtype=np.uint8))
        if not isinstance(loaded, faiss.IndexHNSWFlat):
            raise ValueError(f"expected an HNSW index, got {type(loaded).__name__}")
        index._index, index.dim, index._removed = loaded, int(loaded.d), int(removed)
        if int(loaded.ntotal) != next_id or not 0 <= removed <= next_id:
            raise ValueError(
                f"the index holds {int(loaded.ntotal)} keys, its record says {next_id}"
            )
        return index

    def describe(self) -> dict[str, Any]:
        """Backend and settings, for a run's metadata."""
        return {"backend": "hnsw", "links": self.links, "ef_search": self.ef_search}
