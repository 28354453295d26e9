import numpy as np
import pytest

from nnpolicy.index import BruteForceIndex, FlatIndex, make_index


@pytest.mark.parametrize("kind", ["exact", "ivf", "hnsw", "auto", "bruteforce"])
def test_knn_returns_the_k_nearest_in_order_as_the_reference_does(kind):
    rng = np.random.default_rng(1)
    keys = rng.standard_normal((400, 6))
    queries = rng.standard_normal((20, 6))
    index, reference = make_index(kind, 6), BruteForceIndex(6)
    index.add(keys)
    reference.add(keys)
    distances, rows = index.knn(queries, 5)
    ref_distances, ref_rows = reference.knn(queries, 5)
    assert rows.shape == distances.shape == (20, 5) and rows.dtype == np.int64
    assert np.all(np.diff(distances, axis=1) >= 0)
    if kind in ("ivf", "hnsw"):  # approximate: most neighbours found, never a missing row
        assert np.mean(rows == ref_rows) > 0.8 and rows.min() >= 0
    else:
        np.testing.assert_array_equal(rows, ref_rows)
        np.testing.assert_allclose(distances, ref_distances, rtol=1e-4)
    # the first column is the nearest key, as search finds it
    np.testing.assert_array_equal(reference.knn(queries, 1)[1][:, 0], reference.search(queries)[1])


def test_ivf_knn_after_eviction_finds_k_stored_keys():
    keys = np.random.default_rng(2).standard_normal((300, 4))
    index = make_index("ivf", 4)
    index.add(keys)
    index.remove_first(290)
    _, rows = index.knn(keys[:3], 10)  # probed cells emptied: searched again everywhere
    assert np.all(np.sort(rows, axis=1) == np.arange(10))


def test_knn_refuses_k_outside_the_stored_keys():
    index = FlatIndex(3)
    with pytest.raises(ValueError, match="empty"):
        index.knn(np.zeros((1, 3)), 1)
    index.add(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="between 1 and the 2 stored keys"):
        index.knn(np.zeros((1, 3)), 3)
