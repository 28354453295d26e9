"""Exact nearest-neighbour search: faiss's flat L2 index, and a numpy reference to test it by.

faiss's float32 distances round differently with the threads and the batch a search runs on
(docs/speed.md, "Exact search on one thread"), and the threads a run gets follow how many other
runs share the machine (``nnpolicy.threads``). At a near tie faiss's nearest key could therefore
follow the machine's load. ``FlatIndex`` answers as faiss does on one thread, whatever threads
and batch it searches with: a function of the query and the keys alone.
"""

from __future__ import annotations

from typing import Any

import faiss
import numpy as np

from nnpolicy import threads
from nnpolicy.index.base import as_keys, check_k


class FaissIndex:
    """What every faiss-backed index shares: adding, searching, reading keys back."""

    dim: int
    _index: Any  # a faiss index; its Python type depends on the kind

    def __len__(self) -> int:
        return int(self._index.ntotal)

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys``."""
        self._index.add(as_keys(keys, self.dim))

    @property
    def answers_alone(self) -> bool:
        """False: no streams (see ``NeighbourIndex.answers_alone``)."""
        return False

    def scanned_fraction(self) -> float:
        """The share of the stored keys one query compares itself with."""
        return 1.0

    def use_threads_for(self, queries: int) -> int:
        """Give faiss as many threads as a search of ``queries`` queries pays for now; the count."""
        stored = len(self) * self.scanned_fraction()
        count = threads.search_threads(queries, int(stored), self.dim)
        threads.apply(count)
        return count

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest stored key of each query (approximate for an approximate index)."""
        if len(self) == 0:
            raise ValueError("search in an empty index")
        self.use_threads_for(len(queries))
        distances, rows = self._index.search(as_keys(queries, self.dim), 1)
        return distances[:, 0], rows[:, 0].astype(np.int64)

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest stored keys of each query, nearest first ((b, k) each)."""
        k = check_k(k, len(self))
        self.use_threads_for(len(queries))
        distances, rows = self._index.search(as_keys(queries, self.dim), k)
        return distances, rows.astype(np.int64)

    def knn_from(
        self, queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``knn``: this index does not walk its keys, so it has no use for starting rows."""
        return self.knn(queries, k)

    def all_keys(self) -> np.ndarray:
        """Every stored key, in row order."""
        return self._index.reconstruct_n(0, len(self))

    def reset(self) -> None:
        """Remove every key."""
        self._index.reset()

    def remove_first(self, count: int) -> None:
        """Remove the ``count`` oldest keys (a flat index renumbers the rest itself)."""
        self._index.remove_ids(faiss.IDSelectorRange(0, count))


WIDER = 16
"""Candidates faiss finds for each query beyond the ``k`` asked, for the ranking to choose from."""


def rounding_bound(dim: int) -> float:
    """A bound on how far apart two of faiss's float32 squared distances between x and y can
    lie, however each was computed, over |x|^2 + |y|^2.

    A sum of squared differences, or |x|^2 + |y|^2 - 2 x.y in BLAS: either lies within about
    2 (dim + 2) u (|x|^2 + |y|^2) of the exact distance, u = 2^-24 being float32's unit
    rounding; two of them within twice that.
    """
    return 4.0 * (dim + 3) * 2.0**-24


def blas_threshold() -> int:
    """The numbers in a batch (queries x dim) from which faiss computes exact search in BLAS."""
    return int(faiss.cvar.distance_compute_blas_threshold)


class FlatIndex(FaissIndex):
    """Exact search: the answer faiss's flat index gives on one thread, found on several.

    faiss's exact search on one thread takes each distance as one sum of squared differences,
    and keeps the lower row on a tie; it was measured 5 to 10 times slower than on two threads,
    whose distances round otherwise, and otherwise again with the batch. So faiss searches on
    the run's share of the cores for each query's ``k + WIDER`` nearest candidates; their
    distances are then taken again as one thread takes them (``compute_distance_subset``, the
    same arithmetic), and ranked by distance, then row. The ranking stands where the rounding
    (``rounding_bound``) cannot have left out a key as near as the ``k``-th: faiss put every
    other key at least as far as its widest candidate, and that lies beyond the ``k``-th by more
    than the rounding. Any other query (among a crowd of keys at about one distance) is searched
    again, alone, on one thread. A search that gets one thread (a small one, or a run's share
    of one core) and a batch below faiss's BLAS threshold is that answer already.
    """

    def __init__(self, dim: int):
        self.dim = dim
        self._index = faiss.IndexFlatL2(dim)
        self._largest_norm = 0.0
        """The largest squared norm a key has had (a bound, so not lowered by removals)."""

    @classmethod
    def from_keys(cls, keys: np.ndarray) -> FlatIndex:
        """An index of ``keys``."""
        index = cls(keys.shape[1])
        index.add(keys)
        return index

    @classmethod
    def over(cls, flat: Any) -> FlatIndex:
        """Exact search over the keys of faiss's flat index ``flat``, shared, not copied: only to
        search (an inverted file's centroids).
        """
        index = cls.__new__(cls)
        index.dim, index._index = int(flat.d), faiss.downcast_index(flat)
        keys = flat.reconstruct_n(0, flat.ntotal).astype(np.float64)
        index._largest_norm = float((keys**2).sum(axis=1).max()) if len(keys) else 0.0
        return index

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys``."""
        keys = as_keys(keys, self.dim)
        if len(keys):
            norms = (keys.astype(np.float64) ** 2).sum(axis=1)
            self._largest_norm = max(self._largest_norm, float(norms.max()))
        self._index.add(keys)

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest stored key of each query (the lower row on a tie)."""
        if len(self) == 0:
            raise ValueError("search in an empty index")
        distances, rows = self._knn(queries, 1)
        return distances[:, 0], rows[:, 0]

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest stored keys of each query ((b, k) each), nearest first, the lower
        row first on a tie: the answer of faiss's exact search on one thread.
        """
        return self._knn(queries, k)

    def _knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        k = check_k(k, len(self))
        queries = as_keys(queries, self.dim)
        if self.use_threads_for(len(queries)) == 1 and len(queries) * self.dim < blas_threshold():
            distances, rows = self._index.search(queries, k)  # one thread: the answer itself
            return distances, rows.astype(np.int64)
        wide = min(len(self), k + WIDER)
        rough, rows = self._index.search(queries, wide)
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        again = np.empty(rows.shape, dtype=np.float32)
        self._index.compute_distance_subset(
            len(queries), faiss.swig_ptr(queries), wide, faiss.swig_ptr(again), faiss.swig_ptr(rows)
        )
        order = np.lexsort((rows, again))[:, :k]  # by distance, then by row
        found = np.take_along_axis(rows, order, axis=1)
        distances = np.take_along_axis(again, order, axis=1)
        if wide < len(self):
            norms = (queries.astype(np.float64) ** 2).sum(axis=1)
            rounding = rounding_bound(self.dim) * (norms + self._largest_norm)
            unsure = rough[:, -1].astype(np.float64) - rounding <= distances[:, -1]
            if unsure.any():
                with threads.pinned(1):
                    threads.apply(1)
                    for row in np.flatnonzero(unsure):
                        distances[row], found[row] = self._index.search(queries[row : row + 1], k)
        return distances, found

    def reset(self) -> None:
        """Remove every key."""
        self._index.reset()
        self._largest_norm = 0.0

    def describe(self) -> dict[str, str]:
        """Backend name, for a run's metadata."""
        return {"backend": "exact"}


class BruteForceIndex:
    """Exact search in plain numpy, in float64: the reference the other backends are tested by."""

    answers_alone = False
    """A batch's distances come from one broadcast numpy expression."""

    def __init__(self, dim: int):
        self.dim = dim
        self._keys = np.zeros((0, dim))

    def __len__(self) -> int:
        return len(self._keys)

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys``."""
        keys = np.asarray(keys, dtype=np.float64)
        if keys.ndim != 2 or keys.shape[1] != self.dim:
            raise ValueError(f"expected keys of shape (n, {self.dim}), got {keys.shape}")
        self._keys = np.concatenate([self._keys, keys])

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest stored key of each query (the first one on a tie)."""
        if len(self) == 0:
            raise ValueError("search in an empty index")
        queries = np.asarray(queries, dtype=np.float64)
        distances = ((queries[:, None, :] - self._keys[None, :, :]) ** 2).sum(axis=2)
        rows = distances.argmin(axis=1)
        return distances[np.arange(len(queries)), rows], rows

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest stored keys of each query, nearest first (ties: the first row)."""
        k = check_k(k, len(self))
        queries = np.asarray(queries, dtype=np.float64)
        distances = ((queries[:, None, :] - self._keys[None, :, :]) ** 2).sum(axis=2)
        rows = np.argsort(distances, axis=1, kind="stable")[:, :k]
        return np.take_along_axis(distances, rows, axis=1), rows.astype(np.int64)

    def knn_from(
        self, queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``knn`` (exact: starting rows change nothing)."""
        return self.knn(queries, k)

    def reset(self) -> None:
        """Remove every key."""
        self._keys = np.zeros((0, self.dim))

    def remove_first(self, count: int) -> None:
        """Remove the ``count`` oldest keys."""
        self._keys = self._keys[count:]

    def describe(self) -> dict[str, str]:
        """Backend name, for a run's metadata."""
        return {"backend": "bruteforce"}
