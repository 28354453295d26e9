"""Nearest-neighbour search behind one small protocol."""

from __future__ import annotations

from nnpolicy.errors import NNPolicyError
from nnpolicy.index.approximate import (
    RECALL_FLOOR,
    AutoIndex,
    IVFIndex,
    measured_recall,
    recall_against_exact,
)
from nnpolicy.index.base import NeighbourIndex
from nnpolicy.index.exact import BruteForceIndex, FlatIndex
from nnpolicy.index.graph import HNSWIndex
from nnpolicy.index.simd import hold_level

hold_level()  # before any search: the same answers with or without AVX-512

INDEX_KINDS = ("auto", "auto-ivf", "exact", "ivf", "hnsw", "bruteforce")


def make_index(kind: str, dim: int) -> NeighbourIndex:
    """A new, empty index of the named kind.

    ``auto`` searches exactly below 10,000 keys and with an inverted file above, until a build of
    the inverted file measures its recall below ``RECALL_FLOOR``: from then on with the graph.
    ``auto-ivf`` keeps the inverted file whatever its recall (what ``auto`` did before it had
    the floor). ``ivf`` is the inverted file from the first key on (trained on the first keys
    added, retrained as it grows);
    ``hnsw`` is a graph from the first key on (no training; slower to add to than the inverted
    file, faster and closer to exact at a million keys).
    """
    if kind == "auto":
        return AutoIndex(dim, recall_floor=RECALL_FLOOR)
    if kind == "auto-ivf":
        return AutoIndex(dim)
    if kind == "ivf":
        return AutoIndex(dim, switch_at=1)
    if kind == "hnsw":
        return AutoIndex(dim, switch_at=1, approximate="hnsw")
    if kind == "exact":
        return FlatIndex(dim)
    if kind == "bruteforce":
        return BruteForceIndex(dim)
    raise NNPolicyError(f"unknown index {kind!r}; choose one of {', '.join(INDEX_KINDS)}")


__all__ = [
    "INDEX_KINDS",
    "RECALL_FLOOR",
    "AutoIndex",
    "BruteForceIndex",
    "FlatIndex",
    "HNSWIndex",
    "IVFIndex",
    "NeighbourIndex",
    "make_index",
    "measured_recall",
    "recall_against_exact",
]
