import faiss
import numpy as np
import pytest
from manifold import manifold_keys

from nnpolicy import threads
from nnpolicy.index import AutoIndex, BruteForceIndex, HNSWIndex, make_index, measured_recall


def test_the_graph_finds_the_exact_neighbour_on_data_near_a_low_dimensional_set():
    keys = manifold_keys(20_000)
    index = HNSWIndex.from_keys(keys)
    assert len(index) == 20_000
    assert measured_recall(index, keys) >= 0.95
    assert index.search(keys[[3, 999, 19_999]])[1].tolist() == [3, 999, 19_999]
    assert index.describe() == {"backend": "hnsw", "links": 32, "ef_search": 32}


def test_evicted_keys_are_never_answered_and_the_graph_is_rebuilt_once_half_is_dead():
    keys = manifold_keys(4_000, seed=1)
    index = HNSWIndex.from_keys(keys[:3_000])
    index.remove_first(1_000)
    assert len(index) == 2_000 and index._index.ntotal == 3_000  # dead, still routing
    distances, rows = index.knn(keys[:1_000], 3)  # queries exactly where the dead keys are
    assert rows.min() >= 0 and rows.max() < 2_000
    reference = BruteForceIndex(20)
    reference.add(keys[1_000:3_000])
    assert np.mean(rows[:, 0] == reference.search(keys[:1_000])[1]) > 0.9
    assert index.search(keys[[1_000, 2_999]])[1].tolist() == [0, 1_999]
    index.add(keys[3_000:])
    index.remove_first(1_000)  # 2,000 of 4,000 dead: rebuilt from the live keys
    assert len(index) == index._index.ntotal == 2_000
    assert index.search(keys[[2_000, 3_999]])[1].tolist() == [0, 1_999]
    np.testing.assert_array_equal(index.all_keys(), keys[2_000:].astype(np.float32))


def test_when_the_graph_search_finds_too_few_live_keys_exact_search_answers():
    keys = manifold_keys(1_000, seed=2)
    index = HNSWIndex.from_keys(keys)
    index.remove_first(490)  # 510 live of 1,000: not yet rebuilt
    _, rows = index.knn(keys[:20], 510)  # every live key: more than the graph search finds
    assert np.all(np.sort(rows, axis=1) == np.arange(510))
    reference = BruteForceIndex(20)
    reference.add(keys[490:])
    np.testing.assert_array_equal(rows[:, :5], reference.knn(keys[:20], 5)[1])


def test_a_graph_saved_between_two_batches_grows_into_the_uninterrupted_one():
    keys = manifold_keys(6_000, seed=3).astype(np.float32)
    whole = HNSWIndex(20)
    whole.add(keys[:2_000])
    whole.add(keys[2_000:])
    part = HNSWIndex(20)
    part.add(keys[:2_000])
    loaded = HNSWIndex.from_bytes(part.to_bytes(), **part.state_numbers())
    loaded.add(keys[2_000:])
    # faiss draws the levels of new nodes from a generator that its files do not keep
    assert loaded.to_bytes() == whole.to_bytes()


def test_keys_are_added_on_one_thread_whatever_the_searches_use(monkeypatch):
    monkeypatch.setenv("NNPOLICY_THREADS", "2")
    index = HNSWIndex(20)
    index.add(manifold_keys(500, seed=4))
    assert faiss.omp_get_max_threads() == 1
    index.search(manifold_keys(50, seed=5))
    threads.apply(1)


def test_the_automatic_switch_to_a_graph_measures_it_and_survives_a_save():
    keys = manifold_keys(12_000, seed=6)
    live = AutoIndex(20, switch_at=2_000, growth=2.0, approximate="hnsw")
    live.add(keys[:1_000])
    assert live.describe()["backend"] == "exact"
    live.add(keys[1_000:3_000])
    described = live.describe()
    assert described["backend"] == "hnsw" and described["recall"] >= 0.95
    assert described["measured_on"] == 3_000
    live.add(keys[3_000:])  # past twice the measured size: measured again, not rebuilt
    assert live.describe()["measured_on"] == 12_000
    live.remove_first(500)
    numbers, data = live.state()
    assert numbers["backend"] == "hnsw" and numbers["removed"] == 500
    restored = AutoIndex(20, approximate="hnsw")
    restored.restore(numbers, data, keys[500:])
    queries = keys[::37] + 0.01
    np.testing.assert_array_equal(live.search(queries)[1], restored.search(queries)[1])
    with pytest.raises(ValueError, match="keys"):
        AutoIndex(20, approximate="hnsw").restore(numbers, data, keys[:11_500] + 1.0)
    with pytest.raises(ValueError, match="kind 'hnsw', not 'ivf'"):
        AutoIndex(20).restore(numbers, data, keys[500:])


def test_make_index_hnsw_is_a_graph_from_the_first_key():
    index = make_index("hnsw", 4)
    index.add(np.eye(4))
    assert index.describe()["backend"] == "hnsw"
    assert index.search(np.eye(4))[1].tolist() == [0, 1, 2, 3]


def walk_keys(count, dim=16, seed=0):
    """A random walk: consecutive keys near each other, as NN-2's stored histories are."""
    rng = np.random.default_rng(seed)
    return np.cumsum(0.1 * rng.standard_normal((count, dim)), axis=0).astype(np.float32)


def test_a_search_begun_next_to_the_answer_finds_it_with_few_candidates():
    keys = walk_keys(20_000)
    index = HNSWIndex.from_keys(keys)
    queries = keys[5_000:5_200] + 0.02 * np.random.default_rng(1).standard_normal((200, 16))
    reference = BruteForceIndex(16)
    reference.add(keys)
    _, exact = reference.knn(queries, 3)
    starts = np.arange(5_000, 5_200)[:, None] + np.array([[1, 1, -1, 20_000]])  # -1, twice, past
    distances, rows = index.knn_from(queries, 3, starts, ef=4)
    assert np.mean(rows[:, 0] == exact[:, 0]) >= 0.99
    assert np.all(rows[:, 0] != rows[:, 1])  # a start given twice is reported once
    np.testing.assert_allclose(
        distances,
        ((keys[rows] - queries[:, None, :].astype(np.float32)) ** 2).sum(axis=2),
        rtol=1e-4,
    )


def test_a_query_without_a_start_is_searched_from_the_top():
    keys = walk_keys(5_000, seed=2)
    index = HNSWIndex.from_keys(keys)
    starts = np.full((3, 4), -1)
    starts[1] = 7
    d_top, r_top = index.knn(keys[[10, 20, 30]], 2)
    d, r = index.knn_from(keys[[10, 20, 30]], 2, starts, ef=32)
    np.testing.assert_array_equal(r[[0, 2]], r_top[[0, 2]])
    np.testing.assert_array_equal(d[[0, 2]], d_top[[0, 2]])
    assert r[1, 0] == 20


def test_a_begun_search_answers_live_rows_after_eviction():
    keys = walk_keys(6_000, seed=3)
    index = HNSWIndex.from_keys(keys)
    index.remove_first(2_000)  # dead, still in the graph
    starts = np.arange(2_000)[:, None]  # live rows 0..1999, the keys 2000..3999
    _, rows = index.knn_from(keys[:2_000], 3, starts, ef=8)  # queries where the dead keys are
    assert rows.min() >= 0 and rows.max() < 4_000
    _, rows = index.knn_from(keys[2_000:4_000], 1, starts, ef=8)
    assert np.mean(rows[:, 0] == np.arange(2_000)) >= 0.99


@pytest.mark.parametrize("kind", ["exact", "auto", "ivf", "bruteforce"])
def test_an_index_that_does_not_walk_its_keys_answers_as_knn(kind):
    keys = walk_keys(3_000, seed=4)
    index = make_index(kind, 16)
    index.add(keys)
    starts = np.tile(np.arange(5), (10, 1))
    expected = index.knn(keys[100:110], 4)
    found = index.knn_from(keys[100:110], 4, starts, ef=2)
    np.testing.assert_array_equal(found[1], expected[1])


def test_auto_begins_its_search_at_the_starts_once_it_is_the_graph():
    keys = walk_keys(20_000, seed=5)
    index = AutoIndex(16, switch_at=1, approximate="hnsw")
    index.add(keys)
    queries = keys[9_000:9_100] + 0.01
    _, rows = index.knn_from(queries, 1, np.arange(9_000, 9_100)[:, None], ef=1)
    reference = BruteForceIndex(16)
    reference.add(keys)
    assert np.mean(rows[:, 0] == reference.search(queries)[1]) >= 0.95


def test_a_short_rows_exact_answer_is_the_same_whatever_its_batch_and_thread_count():
    rng = np.random.default_rng(0)
    index = HNSWIndex.from_keys(rng.standard_normal((20_000, 68)))
    queries = rng.standard_normal((100, 68)).astype(np.float32)

    def answered(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact answers to ``rows`` of the queries, as if the graph had left them short."""
        distances = np.zeros((len(rows), 10), dtype=np.float32)
        ids = np.full((len(rows), 10), -1, dtype=np.int64)
        index._answer_missing_exactly(queries[rows], distances, ids)
        return distances, ids

    threads.apply(2)  # the distances of a batch, and on two threads, round otherwise
    together = answered(np.arange(100))
    threads.apply(1)
    for row in range(100):
        alone = answered(np.array([row]))
        assert together[0][row].tobytes() == alone[0][0].tobytes()
        np.testing.assert_array_equal(together[1][row], alone[1][0])


def test_a_search_may_keep_other_candidates_than_the_graphs_own():
    keys = manifold_keys(20_000, seed=4)
    queries = keys[::40] + 0.05 * np.random.default_rng(4).standard_normal((500, keys.shape[1]))
    index = HNSWIndex.from_keys(keys)
    own = index.knn(queries, 4)
    for got, want in zip(index.knn(queries, 4, ef=32), own, strict=True):
        np.testing.assert_array_equal(got, want)  # the graph's own 32, asked for by name
    exact = BruteForceIndex(keys.shape[1])
    exact.add(keys)
    best = exact.knn(queries, 1)[1][:, 0]
    few, many = (float(np.mean(index.knn(queries, 1, ef=e)[1][:, 0] == best)) for e in (1, 64))
    assert few < many and index.ef_search == 32  # the graph's own setting untouched
