"""Exact search and the inverted file answer the same whatever threads and batch they run on, so
that a run's results do not follow how many other runs share the machine."""

import faiss
import numpy as np
import pytest

from nnpolicy import threads
from nnpolicy.index import FlatIndex, IVFIndex
from nnpolicy.policies import NN2, NNConfig
from nnpolicy.policies.options import Engine


def keys_with_duplicates(count, dim, seed=0):
    rng = np.random.default_rng(seed)
    keys = rng.standard_normal((count, dim)).astype(np.float32)
    keys[5_000:5_100] = keys[42]  # a crowd at one distance: more than k + WIDER ties
    keys[7_000:7_003] = keys[40]
    return keys


def on_threads(count, search):
    with threads.pinned(count):
        threads.apply(count)
        return search()


def test_exact_search_answers_as_faiss_on_one_thread_whatever_threads_and_batch():
    keys = keys_with_duplicates(30_000, 68)
    rng = np.random.default_rng(1)
    queries = np.concatenate([rng.standard_normal((97, 68)).astype(np.float32), keys[40:43]])
    alone = faiss.IndexFlatL2(68)
    alone.add(keys)
    expected = on_threads(1, lambda: alone.search(queries, 3))
    flat = FlatIndex(68)
    flat.add(keys)
    for count in (1, 2, 3):
        distances, rows = on_threads(count, lambda: flat.knn(queries, 3))
        assert np.array_equal(rows, expected[1]) and np.array_equal(distances, expected[0])
        one_d, one_rows = on_threads(count, lambda: flat.knn(queries[-2:-1], 3))
        assert np.array_equal(one_rows, expected[1][-2:-1])
        assert np.array_equal(one_d, expected[0][-2:-1])
    # the crowd of 100 copies of key 42: the lower rows first, as on one thread
    assert rows[-1].tolist() == [42, 5_000, 5_001]


def test_the_inverted_file_is_trained_and_filled_the_same_on_any_threads():
    rng = np.random.default_rng(0)
    walk = np.cumsum(rng.standard_normal((40_000, 68)).astype(np.float32) * 0.1, axis=0)
    queries = walk[::97] + 0.05
    built = []
    for count in (1, 2):
        index = on_threads(count, lambda: IVFIndex.from_keys(walk))
        built.append((index._quantizer.reconstruct_n(0, index.nlist), index.knn(queries, 2)))
    (centroids_1, (d_1, rows_1)), (centroids_2, (d_2, rows_2)) = built
    assert np.array_equal(centroids_1, centroids_2)
    assert np.array_equal(rows_1, rows_2) and np.array_equal(d_1, d_2)
    # its cells are picked as on one thread, whatever threads and batch the search has
    many = np.concatenate([queries, walk[::13] + 0.02])
    for count in (1, 2, 3):
        d, rows = on_threads(count, lambda: index.knn(many, 2))
        assert np.array_equal(rows[: len(queries)], rows_2) and np.array_equal(
            d[: len(queries)], d_2
        )


@pytest.mark.slow  # two 6-iteration runs of each index
@pytest.mark.parametrize("index", ["exact", "auto"])
def test_an_nn2_run_is_the_same_on_one_thread_and_on_two(monkeypatch, index):
    # seed 0, exact search: iteration 5's mean action norm came out otherwise on two threads
    config = NNConfig(seed=0, engine=Engine(index=index))
    runs = []
    for count in ("1", "2"):
        monkeypatch.setenv(threads.FIXED, count)
        rows: list[dict] = []
        NN2("nnpolicy/SparseReacher-v0", config).learn(6, callback=rows.append)
        runs.append([{k: v for k, v in row.items() if "time" not in k} for row in rows])
    assert runs[0] == runs[1]
    assert runs[0][-1]["buffer_size"] > 10_000  # past auto's switch to the inverted file
