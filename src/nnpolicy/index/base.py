"""The one small interface that every nearest-neighbour backend offers the policies."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class NeighbourIndex(Protocol):
    """Rows of keys, searched by Euclidean distance; rows are numbered in the order added."""

    dim: int

    @property
    def answers_alone(self) -> bool:
        """Whether a query's answer is the same whatever other queries share its batch.

        True for the graph (each query walks it on its own); False for faiss's flat and
        inverted-file indexes, whose distances for a batch may round differently from one
        query's.
        """
        ...

    def __len__(self) -> int:
        """Number of stored keys."""
        ...

    def add(self, keys: np.ndarray) -> None:
        """Append ``keys`` (n, dim)."""
        ...

    def search(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and row numbers (both (b,)) of each query's nearest key."""
        ...

    def knn(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and rows (both (b, k)) of each query's ``k`` nearest keys.

        Nearest first; ``k`` must be between 1 and the number of stored keys, so that every
        row is a stored key. Column 0 need not equal ``search`` on exact ties.
        """
        ...

    def knn_from(
        self, queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """As ``knn``, but a search that walks the keys may begin at the rows ``starts``.

        ``starts`` (b, s): for each query, stored rows believed near it (-1: none), and ``ef``
        the candidates such a search keeps. Only the graph index walks its keys; the others
        answer as ``knn`` does and ignore the hint.
        """
        ...

    def reset(self) -> None:
        """Remove every key."""
        ...

    def remove_first(self, count: int) -> None:
        """Remove the ``count`` oldest keys; the others are renumbered from 0."""
        ...

    def describe(self) -> dict[str, Any]:
        """The backend and what was measured of it (recall), for a run's metadata."""
        ...


def as_keys(array: np.ndarray, dim: int) -> np.ndarray:
    """``array`` as a C-contiguous float32 (n, dim) matrix, the layout faiss needs."""
    keys = np.ascontiguousarray(array, dtype=np.float32)
    if keys.ndim != 2 or keys.shape[1] != dim:
        raise ValueError(f"expected keys of shape (n, {dim}), got {keys.shape}")
    return keys


def check_k(k: int, stored: int) -> int:
    """``k`` as an int, refused unless 1 <= k <= ``stored`` (and the index is not empty)."""
    if stored == 0:
        raise ValueError("search in an empty index")
    if not 1 <= int(k) <= stored:
        raise ValueError(f"k must be between 1 and the {stored} stored keys, got {k}")
    return int(k)
