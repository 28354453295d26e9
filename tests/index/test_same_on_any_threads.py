"""The inverted file's cells are the same whatever threads they are made on, so that a run's
results do not follow how many other runs share the machine."""

import numpy as np
import pytest

from nnpolicy import threads
from nnpolicy.index import IVFIndex
from nnpolicy.policies import NN2, NNConfig


def on_threads(count, work):
    with threads.pinned(count):
        threads.apply(count)
        return work()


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


@pytest.mark.slow  # two 6-iteration runs
def test_an_nn2_run_past_the_switch_to_the_inverted_file_is_the_same_on_one_thread_and_two(
    monkeypatch,
):
    config = NNConfig(seed=0)
    runs = []
    for count in ("1", "2"):
        monkeypatch.setenv(threads.FIXED, count)
        rows: list[dict] = []
        NN2("nnpolicy/SparseReacher-v0", config).learn(6, callback=rows.append)
        runs.append([{k: v for k, v in row.items() if "time" not in k} for row in rows])
    assert runs[0] == runs[1]
    assert runs[0][-1]["buffer_size"] > 10_000  # past auto's switch to the inverted file
