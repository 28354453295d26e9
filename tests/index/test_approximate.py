import numpy as np
import pytest
from manifold import manifold_keys

from nnpolicy.index import AutoIndex, IVFIndex, make_index, measured_recall


def test_ivf_finds_the_exact_neighbour_on_data_near_a_low_dimensional_set():
    keys = manifold_keys(20_000)
    index = IVFIndex.from_keys(keys)
    assert len(index) == 20_000
    assert measured_recall(index, keys) >= 0.95
    _, rows = index.search(keys[[3, 999, 19_999]])
    assert rows.tolist() == [3, 999, 19_999]


def test_auto_index_switches_by_size_and_keeps_row_numbers():
    keys = manifold_keys(12_000, seed=1)
    index = AutoIndex(20, switch_at=5_000, growth=2.0)
    index.add(keys[:4_000])
    assert index.describe()["backend"] == "exact"
    index.add(keys[4_000:6_000])
    described = index.describe()
    assert described["backend"] == "ivf-sqfp16" and described["recall"] >= 0.95
    index.add(keys[6_000:])  # grows past 2x the training size: retrained
    assert index.describe()["trained_on"] == 12_000
    _, rows = index.search(keys[[0, 5_000, 11_999]])
    assert rows.tolist() == [0, 5_000, 11_999]
    index.reset()
    assert len(index) == 0 and index.describe()["backend"] == "exact"


def test_make_index_kinds():
    for kind in ("auto", "auto-ivf", "exact", "ivf", "hnsw", "bruteforce"):
        index = make_index(kind, 4)
        index.add(np.eye(4))
        assert index.search(np.eye(4))[1].tolist() == [0, 1, 2, 3]


def test_removing_the_oldest_keys_renumbers_the_rest_in_every_backend():
    keys = manifold_keys(30_000, seed=2)
    for kind in ("exact", "ivf", "hnsw", "bruteforce", "auto"):
        index = make_index(kind, 20)
        index.add(keys[:20_000])
        index.remove_first(5_000)
        index.add(keys[20_000:])
        index.remove_first(1_000)
        assert len(index) == 24_000, kind
        _, rows = index.search(keys[[6_000, 19_999, 29_999]])
        assert rows.tolist() == [0, 13_999, 23_999], kind


def two_clusters(count=2_000, dim=8, seed=0):
    rng = np.random.default_rng(seed)
    old = rng.standard_normal((count, dim)) * 0.1 - 5.0
    new = rng.standard_normal((count, dim)) * 0.1 + 5.0
    return old, new


def test_after_evicting_a_cluster_a_query_where_it_was_gets_a_real_row():
    old, new = two_clusters()
    index = IVFIndex.from_keys(np.concatenate([old, new]), nprobe=1)
    index.remove_first(len(old))
    distances, rows = index.search(old[:50])  # its only probed cell is now empty
    assert rows.min() >= 0 and rows.max() < len(new)
    exact = ((old[:50, None, :] - new[None, :, :]) ** 2).sum(axis=2).argmin(axis=1)
    np.testing.assert_allclose(distances, ((old[:50] - new[rows]) ** 2).sum(axis=1), rtol=1e-2)
    assert np.array_equal(rows, exact)


def test_the_automatic_index_retrains_once_half_its_training_keys_are_gone():
    old, new = two_clusters()
    index = AutoIndex(8, switch_at=1_000)
    index.add(old)
    assert index.describe()["trained_on"] == len(old)
    index.add(new)
    index.remove_first(999)
    assert index.describe()["trained_on"] == len(old)
    index.remove_first(1)  # now half of the keys it was trained on are gone
    assert index.describe()["trained_on"] == 3_000
    assert index.search(old[1_500:1_510])[1].min() >= 0


def test_a_saved_inverted_file_answers_as_the_live_one():
    old, new = two_clusters()
    live = AutoIndex(8, switch_at=1_000)
    live.add(np.concatenate([old, new]))
    live.remove_first(500)
    numbers, data = live.state()
    restored = AutoIndex(8, switch_at=1_000)
    restored.restore(numbers, data, np.concatenate([old, new])[500:])
    queries = np.random.default_rng(1).uniform(-6, 6, (300, 8))
    assert np.array_equal(live.search(queries)[1], restored.search(queries)[1])
    live.remove_first(700)
    restored.remove_first(700)
    assert np.array_equal(live.search(queries)[1], restored.search(queries)[1])
    try:
        AutoIndex(8).restore(numbers, data, new)  # other keys than it holds
    except ValueError as error:
        assert "keys" in str(error)
    else:
        raise AssertionError("restoring onto other keys was accepted")


def test_a_saved_index_of_keys_with_large_and_small_numbers_restores():
    # like NN-2's histories: joint velocities near 100 beside angles near 0.2
    keys = manifold_keys(12_000, dim=20, seed=5) * np.array([100.0] * 4 + [0.2] * 16)
    live = AutoIndex(20, switch_at=1_000)
    live.add(keys)
    numbers, data = live.state()
    restored = AutoIndex(20, switch_at=1_000)
    restored.restore(numbers, data, keys)
    queries = keys[::97] + 0.01
    assert np.array_equal(live.search(queries)[1], restored.search(queries)[1])


def test_a_saved_index_with_small_keys_in_a_cell_centred_far_off_restores():
    # like NN-2's Half-Cheetah histories: a history of the still start (norm about 0.4) added
    # after the cells were trained on running ones lands in a cell centred far off, so its
    # 16-bit residual is rounded on the scale of that centroid
    rng = np.random.default_rng(3)
    running = rng.normal(0.0, 1.0, (12_000, 16)) + 30.0
    still = rng.normal(0.0, 0.1, (40, 16))
    live = AutoIndex(16, switch_at=1_000)
    live.add(running)
    live.add(still)
    keys = np.concatenate([running, still])
    numbers, data = live.state()
    restored = AutoIndex(16, switch_at=1_000)
    restored.restore(numbers, data, keys)
    queries = keys[::53] + 0.01
    assert np.array_equal(live.search(queries)[1], restored.search(queries)[1])
    with pytest.raises(ValueError, match="keys"):
        AutoIndex(16, switch_at=1_000).restore(numbers, data, keys + 1.0)


def test_auto_gives_way_to_the_graph_when_the_inverted_file_misses_its_recall_floor():
    # isotropic 48-dimensional keys: no low-dimensional set for the cells to follow
    keys = np.random.default_rng(7).standard_normal((3_000, 48))
    live = AutoIndex(48, switch_at=2_000, recall_floor=0.99)
    live.add(keys[:2_500])
    described = live.describe()
    assert described["backend"] == "hnsw" and described["replaced_ivf_recall"] < 0.99
    assert described["recall"] > described["replaced_ivf_recall"]
    live.add(keys[2_500:])  # stays the graph as it grows
    numbers, data = live.state()
    restored = AutoIndex(48, switch_at=2_000, recall_floor=0.99)
    restored.restore(numbers, data, keys)
    assert restored.describe() == live.describe()
    queries = keys[::31] + 0.05
    assert np.array_equal(live.search(queries)[1], restored.search(queries)[1])
    with pytest.raises(ValueError, match="kind 'hnsw', not 'ivf'"):
        AutoIndex(48, switch_at=2_000).restore(numbers, data, keys)  # auto-ivf never holds it
    live.reset()
    live.add(keys[:100])
    assert live.describe()["backend"] == "exact" and live.approximate == "ivf"


def test_auto_keeps_the_inverted_file_while_it_meets_its_recall_floor_and_auto_ivf_always():
    keys = manifold_keys(12_000, seed=1)
    floored = AutoIndex(20, switch_at=5_000, recall_floor=0.99)
    floored.add(keys)
    assert floored.describe()["backend"] == "ivf-sqfp16"
    assert "replaced_ivf_recall" not in floored.describe()
    isotropic = np.random.default_rng(7).standard_normal((2_500, 48))
    kept = make_index("auto-ivf", 48)
    kept.add(isotropic)
    assert kept.describe()["backend"] == "exact"  # below 10,000 keys
    kept = AutoIndex(48, switch_at=2_000)
    kept.add(isotropic)
    assert kept.describe()["backend"] == "ivf-sqfp16" and kept.describe()["recall"] < 0.99
