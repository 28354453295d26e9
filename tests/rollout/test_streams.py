"""A batch run as streams on several threads (``rollout.streams``): the same episodes as one."""

import signal
import threading
import time

import numpy as np
import pytest

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig
from nnpolicy.policies.exploring import paper_plans
from nnpolicy.policies.options import Engine
from nnpolicy.rollout import streams
from nnpolicy.rollout.episodes import EVALUATE

REACHER = "nnpolicy/SparseReacher-v0"
CARTPOLE = "nnpolicy/SparseCartpoleSwingup-v0"  # Box2D, stepped in Python
BEGUN = {"guidance": 4, "guide_tolerance": -1.0, "guide_ef": 8}


def trained(engine: Engine) -> tuple[NN2, list[str]]:
    """NN-2 trained 3 iterations; the names of the threads its batches ran on."""
    names: list[str] = []
    run_batch = streams.run_batch

    def recorded(*args, **kwargs):
        names.append(threading.current_thread().name)
        return run_batch(*args, **kwargs)

    streams.run_batch = recorded
    try:
        policy = NN2(REACHER, NNConfig(seed=1, train_episodes=48, engine=engine)).learn(3)
    finally:
        streams.run_batch = run_batch
    return policy, names


@pytest.mark.parametrize("guidance", [{}, BEGUN], ids=["searched", "begun"])
def test_nn2_on_the_graph_runs_the_same_episodes_in_streams_as_in_one_batch(
    monkeypatch: pytest.MonkeyPatch, guidance: dict[str, float]
) -> None:
    engine = Engine(index="hnsw", **guidance)  # type: ignore[arg-type]
    monkeypatch.setenv(threads.FIXED, "1")
    one, one_threads = trained(engine)
    monkeypatch.setenv(threads.FIXED, "2")
    two, two_threads = trained(engine)
    assert not any(name.startswith("nnpolicy-stream") for name in one_threads)
    assert sum(name.startswith("nnpolicy-stream") for name in two_threads) >= 4
    assert one.buffer.steps == two.buffer.steps > 0
    np.testing.assert_array_equal(one.buffer.observations, two.buffer.observations)
    np.testing.assert_array_equal(one.buffer.actions, two.buffer.actions)
    first, second = (p.run_episodes(20, EVALUATE, 0, explore=False) for p in (one, two))
    assert [e.observations.tobytes() for e in first] == [e.observations.tobytes() for e in second]


def holding_one_episode(policy_class, index: str, env_id: str = REACHER, steps: int | None = None):
    """A policy of ``index`` with one random-action episode stored (an empty one explores)."""
    config = NNConfig(engine=Engine(index=index), max_episode_steps=steps)
    policy = policy_class(env_id, config)
    policy.store(policy.run_episodes(1, EVALUATE, 0, explore=False))
    return policy


def test_streams_apply_only_to_nn2_on_a_search_that_answers_each_query_alone(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(threads.FIXED, "2")
    graph = holding_one_episode(NN2, "hnsw")
    assert len(graph.streams_of(32)) == 2
    assert len(graph.streams_of(8)) == 2
    assert len(graph.streams_of(7)) == 1  # streams of fewer than 4 episodes cost more
    assert len(holding_one_episode(NN2, "exact").streams_of(32)) == 1
    assert len(holding_one_episode(NN2, "ivf").streams_of(32)) == 1
    assert len(holding_one_episode(NN1, "hnsw").streams_of(32)) == 1
    monkeypatch.setenv(threads.FIXED, "1")
    assert len(graph.streams_of(32)) == 1
    assert streams.stream_widths(17, 2) == [9, 8]


def test_a_simulator_stepped_in_python_runs_one_stream(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(threads.FIXED, "2")
    graph = holding_one_episode(NN2, "hnsw", CARTPOLE, steps=20)
    simulators = graph.streams_of(100)
    assert len(simulators) == 1  # it holds Python's lock while it steps
    assert not simulators[0].releases_lock
    assert holding_one_episode(NN2, "hnsw").streams_of(100)[0].releases_lock


class Failing:
    """A retriever whose every step fails, as a policy meeting a bad observation would."""

    open_loop = False

    def begin(self, first: np.ndarray) -> np.ndarray:
        return first

    def act(self, state, observations, step, rows):
        raise NNPolicyError("the retrieval failed at this step")


def test_a_failure_in_a_stream_reaches_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(threads.FIXED, "2")
    policy = holding_one_episode(NN2, "hnsw")
    simulators = policy.streams_of(16)
    assert len(simulators) == 2
    plans = paper_plans(policy, range(16), EVALUATE, 0, explore=False).plans
    with pytest.raises(NNPolicyError, match="the retrieval failed at this step"):
        streams.run_streams(simulators, plans, Failing(), policy.action_space)


class Slow:
    """A retriever that takes a millisecond a step; the first stream to act runs ``first``."""

    open_loop = False

    def __init__(self, first):
        self.first, self.steps, self.lock = first, {}, threading.Lock()

    def begin(self, first: np.ndarray) -> np.ndarray:
        return first

    def act(self, state, observations, step, rows):
        with self.lock:
            name = threading.current_thread().name
            self.steps[name] = self.steps.get(name, 0) + 1
            leading = next(iter(self.steps)) == name
        if leading and step == 2:
            self.first()
        time.sleep(0.001)
        return np.zeros((len(rows), 2))


def fail() -> None:
    raise NNPolicyError("the retrieval failed at this step")


def interrupt() -> None:  # Ctrl-C, which reaches the main thread only
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)


@pytest.mark.parametrize(
    ("first", "raised"), [(fail, NNPolicyError), (interrupt, KeyboardInterrupt)]
)
def test_a_failure_or_a_ctrl_c_ends_every_stream_at_its_next_step(
    monkeypatch: pytest.MonkeyPatch, first, raised
) -> None:
    monkeypatch.setenv(threads.FIXED, "2")
    # Python's Ctrl-C handler, which a process started in the background (SIGINT ignored) lacks
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    policy = holding_one_episode(NN2, "hnsw", steps=500)
    simulators = policy.streams_of(16)
    plans = paper_plans(policy, range(16), EVALUATE, 0, explore=False).plans
    retriever = Slow(first)
    try:
        with pytest.raises(raised):
            streams.run_streams(simulators, plans, retriever, policy.action_space)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert len(retriever.steps) == 2  # both streams ran, and neither ran its 500 steps
    assert max(retriever.steps.values()) < 100
