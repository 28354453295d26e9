"""Successor-guided search (``Engine.guidance``): NN-2 searches the index only when needed."""

import dataclasses
import threading

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.index import AutoIndex
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy, guided_search
from nnpolicy.policies.options import Engine, NN2Retrieval
from nnpolicy.rollout.episodes import EVALUATE

REACHER = "nnpolicy/SparseReacher-v0"


@pytest.fixture(scope="module")
def trained():
    return NN2(REACHER, NNConfig(seed=0, train_episodes=60, engine=Engine(index="exact"))).learn(4)


def guided(policy, guidance=8, tolerance=0.1, index="exact", ef=0, gap=0.0):
    engine = Engine(
        index=index, guidance=guidance, guide_tolerance=tolerance, guide_ef=ef, guide_gap=gap
    )
    copy = NN2(REACHER, dataclasses.replace(policy.config, engine=engine))
    copy.buffer = policy.buffer
    copy.rebuild_index()
    return copy


def test_the_successors_are_the_next_tuples_of_the_same_episode(trained):
    b = trained.buffer
    ends = np.cumsum(b.lengths)
    tuples = np.array([0, ends[0] - 1, ends[0], ends[-1] - 1])
    assert guided_search.successors(trained, tuples).tolist() == [
        1,
        ends[0] - 1,
        ends[0] + 1,
        ends[-1] - 1,
    ]
    np.testing.assert_array_equal(
        guided_search.tuple_keys(trained, np.arange(b.steps)), trained.index_keys(0)
    )


def evaluated(policy, method):
    """10 evaluation episodes: the share of steps answered at the exact nearest distance, the
    queries that reached ``policy.index.<method>``, the steps and the episodes."""
    keys, counts = policy.index_keys(0), {"steps": 0, "exact": 0, "searched": 0}
    original, search = guided_search.nearest, getattr(policy.index, method)
    counting = threading.Lock()  # the batch's streams call both side by side

    def checked(p, queries, guide, setting):
        answer = original(p, queries, guide, setting)
        distances = ((keys[None] - p.weighted(queries)[:, None]) ** 2).sum(axis=2)
        found = distances[np.arange(len(queries)), answer]
        with counting:
            counts["steps"] += len(queries)
            counts["exact"] += int((found <= distances.min(axis=1) * (1 + 1e-6)).sum())
        return answer

    def counted(queries, *args):
        with counting:
            counts["searched"] += len(queries)
        return search(queries, *args)

    setattr(policy.index, method, counted)
    try:
        guided_search.nearest = checked
        episodes = policy.run_episodes(10, EVALUATE, 7, explore=False)
    finally:
        guided_search.nearest = original
        delattr(policy.index, method)
    return counts["exact"] / counts["steps"], counts["searched"], counts["steps"], episodes


def test_guided_answers_are_the_exact_nearest_on_most_steps_and_skip_most_searches(trained):
    exact, searched, steps, _ = evaluated(guided(trained), "knn")
    assert exact >= 0.95 and searched / steps <= 0.5


def last_rows_uninterrupted_and_resumed(engine, folder):
    """The third iteration's metrics, trained in one go and resumed from a save after two."""
    config = NNConfig(seed=1, train_episodes=30, eval_episodes=10, engine=engine)
    rows = [[], []]
    NN2(REACHER, config).learn(3, callback=rows[0].append)
    NN2(REACHER, config).learn(2).save(folder)
    NNPolicy.load(folder).learn(1, callback=rows[1].append)
    return [{k: v for k, v in r[-1].items() if k != "wall_time_s"} for r in rows]


def test_guided_runs_are_deterministic_and_resume_as_uninterrupted(tmp_path):
    whole, resumed = last_rows_uninterrupted_and_resumed(Engine(guidance=4), tmp_path / "p")
    assert whole == resumed


def test_predict_carries_the_guidance_in_its_state(trained):
    policy = guided(trained)
    observation = np.zeros(policy.observation_size)
    _, state = policy.predict(observation)
    assert state.retrieval.shape == (1, policy.key_size + 9)
    once, _ = policy.predict(observation, state)
    again, _ = policy.predict(observation, state)  # the state passed in is unchanged
    np.testing.assert_array_equal(once, again)


def test_guidance_is_refused_where_it_means_nothing():
    with pytest.raises(NNPolicyError, match="guidance applies to NN-2 only"):
        NN1(REACHER, NNConfig(engine=Engine(guidance=4)))
    with pytest.raises(NNPolicyError, match="with neighbours above 1 leave it 0 or unset"):
        NNConfig(engine=Engine(guidance=4), nn2=NN2Retrieval(neighbours=3))


def test_steps_begun_at_the_successors_of_the_graph_find_the_exact_nearest(trained):
    policy = guided(trained, tolerance=-1.0, index="hnsw", ef=8)
    exact, begun, steps, episodes = evaluated(policy, "knn_from")
    first_steps = len(episodes)  # no successors yet: searched from the graph's top
    assert begun == steps - first_steps  # tolerance -1: no step is answered without a search
    assert exact >= 0.99


def test_begun_guided_runs_on_the_graph_resume_as_uninterrupted(tmp_path):
    engine = Engine(index="hnsw", guidance=4, guide_tolerance=-1.0, guide_ef=8)
    whole, resumed = last_rows_uninterrupted_and_resumed(engine, tmp_path / "p")
    assert whole == resumed


def test_guide_ef_without_guidance_is_refused():
    with pytest.raises(NNPolicyError, match="set guidance above 0 too"):
        NNConfig(engine=Engine(guide_ef=16))


def test_a_gap_sends_successors_that_do_not_stand_out_to_the_index(trained):
    policy = guided(trained, tolerance=100.0, gap=2.0)
    tuple_ = 5
    successor = guided_search.successors(policy, np.array([tuple_]))
    history = policy.config.history
    rows = np.maximum(successor[0] + np.arange(1 - history, 1), 0)  # tuple 5 of episode 0
    query = policy.buffer.observations[rows].reshape(1, -1) + 1e-3
    searched = []
    knn = policy.index.knn

    def counted(queries, k):
        searched.append(len(queries))
        return knn(queries, k)

    policy.index.knn = counted
    for candidates, taken in (([tuple_] * 8, False), ([tuple_] + [0] * 7, True)):
        guide = guided_search.fresh_state(1, 8)
        guide[0, :8], guide[0, 8] = candidates, 1.0
        searched.clear()
        answer = guided_search.nearest(policy, query, guide, guided_search.guide_of(policy.config))
        # eight copies of one successor: the next nearest is as near, so the index decides
        assert (not searched) == taken
        if taken:
            assert answer[0] == successor[0]


def test_a_gap_makes_the_successors_answer_fewer_steps_and_none_less_exactly(trained):
    loose, loose_searched, steps, _ = evaluated(guided(trained, tolerance=100.0), "knn")
    strict, strict_searched, _, _ = evaluated(guided(trained, tolerance=100.0, gap=2.0), "knn")
    assert loose_searched < strict_searched < steps
    assert loose <= strict and strict >= 0.95


@pytest.mark.parametrize(
    ("engine", "message"),
    [
        (Engine(guidance=1, guide_gap=2.0), "needs guidance of 2 or more"),
        (Engine(guide_gap=2.0), "needs guidance of 2 or more"),
        (Engine(guidance=8, guide_gap=0.5), "is below 1, which every nearest successor passes"),
    ],
)
def test_a_gap_that_cannot_work_is_refused(engine, message):
    with pytest.raises(NNPolicyError, match=message):
        NNConfig(engine=engine)


def test_unset_guidance_means_the_measured_setting_on_the_graph():
    on_the_graph = guided_search.ON_THE_GRAPH
    assert on_the_graph.graph_only
    for engine in (Engine(), Engine(index="hnsw")):
        assert guided_search.guide_of(NNConfig(engine=engine)) == on_the_graph
    for engine in (Engine(guidance=0), Engine(index="exact"), Engine(index="auto-ivf")):
        assert guided_search.guide_of(NNConfig(engine=engine)) is None
    assert guided_search.guide_of(NNConfig(nn2=NN2Retrieval(neighbours=3))) is None
    explicit = guided_search.guide_of(NNConfig(engine=Engine(index="hnsw", guidance=4)))
    assert explicit == guided_search.Guide(4, 0.0, 0.0, 0)


def on_index(policy, index="auto", recall_floor=None, **engine):
    """A copy of ``policy`` searching ``index`` with ``engine``'s guidance; with ``recall_floor``
    above 1, its automatic index switches at 100 keys and chooses the graph."""
    copy = NN2(REACHER, dataclasses.replace(policy.config, engine=Engine(index=index, **engine)))
    copy.buffer = policy.buffer
    if recall_floor is not None:
        copy.index = AutoIndex(copy.key_size, switch_at=100, recall_floor=recall_floor)
    copy.rebuild_index()
    return copy


def test_unset_guidance_searches_every_step_until_the_index_holds_the_graph(trained):
    unset = on_index(trained)
    assert not unset.index.holds_graph  # a few thousand keys: exact search
    searched, search = [], unset.index.search
    unset.index.search = lambda queries: (searched.append(len(queries)), search(queries))[1]
    episodes = unset.run_episodes(10, EVALUATE, 7, explore=False)
    assert sum(searched) == sum(len(e.actions) for e in episodes)
    again = on_index(trained, guidance=0).run_episodes(10, EVALUATE, 7, explore=False)
    assert [e.actions.tolist() for e in episodes] == [e.actions.tolist() for e in again]
    _, state = unset.predict(np.zeros(unset.observation_size))
    assert state.retrieval.shape == (1, unset.key_size + 9)


@pytest.mark.parametrize(("index", "recall_floor"), [("auto", 1.01), ("hnsw", None)])
def test_unset_guidance_on_the_graph_is_the_measured_setting(trained, index, recall_floor):
    unset = on_index(trained, index, recall_floor)
    assert unset.index.holds_graph
    exact, begun, steps, episodes = evaluated(unset, "knn_from")
    assert 0 < begun < steps - len(episodes) and exact >= 0.95
    g = guided_search.ON_THE_GRAPH
    explicit = on_index(
        trained,
        index,
        recall_floor,
        guidance=g.k,
        guide_tolerance=g.tolerance,
        guide_gap=g.gap,
        guide_ef=g.ef,
    )
    again = explicit.run_episodes(10, EVALUATE, 7, explore=False)
    assert [e.actions.tolist() for e in episodes] == [e.actions.tolist() for e in again]
    plain = on_index(trained, index, recall_floor, guidance=0)
    _, searched, steps, _ = evaluated_unguided(plain)
    assert searched == steps


def evaluated_unguided(policy):
    counts = {"searched": 0}
    search = policy.index.search

    def counted(queries):
        counts["searched"] += len(queries)
        return search(queries)

    policy.index.search = counted
    episodes = policy.run_episodes(10, EVALUATE, 7, explore=False)
    return None, counts["searched"], sum(len(e.actions) for e in episodes), episodes
