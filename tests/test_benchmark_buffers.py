"""What the benchmark scripts share (``benchmarks/buffers.py``), on a small real buffer."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import buffers  # noqa: E402
from nnpolicy.rollout.episodes import EVALUATE  # noqa: E402


@pytest.fixture(scope="module")
def policy():
    policy = buffers.cheetah_nn2("exact")
    buffers.fill(policy, 2_000)
    return policy


def steps_and_searches(policy, guidance):
    with buffers.guided(policy, guidance, 0.1) as searched:
        assert policy.config.engine.guidance == guidance
        episodes = policy.run_episodes(5, EVALUATE, 3, explore=False)
    return sum(len(e.actions) for e in episodes), searched[0]


def test_guided_counts_the_queries_that_reach_the_index_and_puts_the_policy_back(policy):
    config = policy.config
    steps, searched = steps_and_searches(policy, 8)
    assert 0 < searched < steps
    assert steps_and_searches(policy, 0) == (steps, 0)  # episodes of a fixed length
    assert policy.config is config and "knn" not in vars(policy.index)


def test_guided_puts_the_policy_back_when_the_work_inside_fails(policy):
    config = policy.config
    with pytest.raises(RuntimeError), buffers.guided(policy, 8, 0.1):
        raise RuntimeError("stopped")
    assert policy.config is config and "knn" not in vars(policy.index)
