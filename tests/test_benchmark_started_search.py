"""``benchmarks/started_search.py``: its recall check finds the misses it is there to count."""

import sys
from pathlib import Path

import pytest

from benchmark_script import run_script

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import started_search  # noqa: E402
from buffers import cheetah_nn2, fill, guided  # noqa: E402


def test_exact_search_is_all_hits_and_loose_successors_are_not():
    policy = cheetah_nn2("exact")
    fill(policy, 2_000)
    found, steps = started_search.recall(policy, guidance=0)
    assert found == 1.0 and steps == 100 * 200
    with guided(policy, 8, 100.0) as searched:  # successors taken almost whatever their distance
        loose, steps = started_search.recall(policy, guidance=8)
    assert loose < 1.0 and searched[0] < steps  # some steps skipped the index, some missed


def test_recall_over_sets_pools_independent_sets_and_bounds_their_mean():
    policy = cheetah_nn2("exact")
    fill(policy, 2_000)
    exact = started_search.recall_over_sets(policy, 0, 2)
    assert exact["recall_sets"] == [1.0, 1.0] and exact["steps"] == 2 * 100 * 200
    assert exact["recall_low"] == exact["recall_high"] == 1.0
    with guided(policy, 8, 100.0):
        loose = started_search.recall_over_sets(policy, 8, 3)
        alone = started_search.recall(policy, 8)[0]
    each = loose["recall_sets"]
    assert len(set(each)) > 1  # other episodes, other misses
    assert loose["recall_low"] < loose["recall_mean"] == pytest.approx(sum(each) / 3)
    assert loose["recall_mean"] < loose["recall_high"] <= 1.0
    assert min(each) <= loose["recall"] <= max(each)
    assert each[0] == alone  # the first set is the one set measured without --recall-sets


@pytest.mark.parametrize(
    ("option", "value"),
    [("--sizes", v) for v in ("abc", "", "100,x", "10")]
    + [("--settings", v) for v in ("0", "13", "1,x", "")]
    + [("--recall-sets", v) for v in ("0", "21", "x", "2,3")]
    + [("--repeats", v) for v in ("0", "51", "x", "2,3")],
)
def test_bad_sizes_and_settings_are_refused_in_one_line(option, value):
    ran = run_script("started_search.py", option, value)
    assert ran.returncode == 2 and option in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


def test_the_streams_and_one_stream_are_timed_on_the_same_episodes(monkeypatch):
    monkeypatch.setenv("NNPOLICY_THREADS", "2")  # streams whatever the machine's cores
    policy = cheetah_nn2("hnsw")
    fill(policy, 2_000)
    assert len(policy.streams_of(100)) == 2
    rates = started_search.collection_rates(policy, 3)
    assert rates["collect_steps_s"] > 0 and rates["collect_steps_s_one_stream"] > 0


def test_each_turn_divides_its_collection_by_its_own_gymnasium_rate(monkeypatch):
    gym = iter([10_000.0, 20_000.0, 40_000.0])
    monkeypatch.setattr(started_search, "gym_step_rate", lambda steps: next(gym))
    policy = cheetah_nn2("hnsw")
    fill(policy, 2_000)
    rates = started_search.collection_rates(policy, 3)
    turns = rates["over_gym_step_rate_turns"]
    assert len(turns) == 3 and rates["gym_step_rate_steps_s"] == 20_000.0
    assert rates["over_gym_step_rate"] == rates["collect_steps_s"] / 20_000.0
    assert turns[0] > turns[2]  # a turn's own rate, not the median, divides it
    low, mean, high = (rates[f"over_gym_step_rate_{k}"] for k in ("low", "mean", "high"))
    assert low < mean < high and mean == pytest.approx(sum(turns) / 3)


def test_a_collection_that_stores_an_episode_is_refused_in_one_line():
    # at 1,000 random tuples one of the 100 timed exploring episodes succeeds and is stored
    ran = run_script("started_search.py", "--sizes", "1000", "--settings", "1")
    assert ran.returncode == 2 and "stored a successful episode" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
