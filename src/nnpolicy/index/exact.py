"""Exact nearest-neighbour search: faiss's flat L2 index, and a numpy reference to test it by."""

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
        """False: faiss's exact distances round differently with the threads a search runs on
        (docs/speed.md, "Exact search on one thread"), and those follow the batch's size.
        """
        return False

    def scanned_fraction(self) -> float:
        """The share of the stored keys one query compares itself with."""
        return 1.0

    def use_threads_for(self, queries: int) -> None:
        """Give faiss as many threads as a search of ``queries`` queries pays for now."""
        stored = len(self) * self.scanned_fraction()
        threads.apply(threads.search_threads(queries, int(stored), self.dim))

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


class FlatIndex(FaissIndex):
    """Exact search with ``faiss.IndexFlatL2`` (brute force; in BLAS for large batches)."""

    def __init__(self, dim: int):
        self.dim = dim
        self._index = faiss.IndexFlatL2(dim)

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
