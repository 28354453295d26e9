"""Nearest-neighbour search behind one small protocol."""

from __future__ import annotations

from nnpolicy.errors import NNPolicyError
from nnpolicy.index.base import NeighbourIndex
from nnpolicy.index.exact import BruteForceIndex, FlatIndex

INDEX_KINDS = ("exact", "bruteforce")


def make_index(kind: str, dim: int) -> NeighbourIndex:
    """A new, empty index of the named kind."""
    if kind == "exact":
        return FlatIndex(dim)
    if kind == "bruteforce":
        return BruteForceIndex(dim)
    raise NNPolicyError(f"unknown index {kind!r}; choose one of {', '.join(INDEX_KINDS)}")


__all__ = ["INDEX_KINDS", "BruteForceIndex", "FlatIndex", "NeighbourIndex", "make_index"]
