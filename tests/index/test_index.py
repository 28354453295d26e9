import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import BruteForceIndex, FlatIndex, make_index


@pytest.mark.parametrize("dim", [2, 17, 68])
def test_faiss_flat_agrees_with_the_numpy_reference(dim):
    rng = np.random.default_rng(dim)
    keys = rng.standard_normal((500, dim))
    queries = rng.standard_normal((64, dim))
    flat, reference = FlatIndex(dim), BruteForceIndex(dim)
    for index in (flat, reference):
        index.add(keys[:300])
        index.add(keys[300:])  # incremental adds keep row numbers in order
    assert len(flat) == len(reference) == 500
    flat_d, flat_rows = flat.search(queries)
    ref_d, ref_rows = reference.search(queries)
    assert np.array_equal(flat_rows, ref_rows)
    assert np.allclose(flat_d, ref_d, rtol=1e-4)


@pytest.mark.parametrize("kind", ["exact", "bruteforce"])
def test_a_stored_key_finds_itself(kind):
    rng = np.random.default_rng(0)
    keys = rng.uniform(-1, 1, size=(200, 10))
    index = make_index(kind, 10)
    index.add(keys)
    distances, rows = index.search(keys[[5, 77, 199]])
    assert rows.tolist() == [5, 77, 199]
    assert np.allclose(distances, 0.0)


def test_empty_index_and_bad_shapes_are_refused():
    index = FlatIndex(3)
    with pytest.raises(ValueError, match="empty"):
        index.search(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="shape"):
        index.add(np.zeros((2, 4)))
    index.add(np.zeros((2, 3)))
    index.reset()
    assert len(index) == 0
    with pytest.raises(NNPolicyError, match="unknown index"):
        make_index("lsh", 3)
