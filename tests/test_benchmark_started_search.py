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


@pytest.mark.parametrize(
    ("option", "value"),
    [("--sizes", v) for v in ("abc", "", "100,x", "10")]
    + [("--settings", v) for v in ("0", "13", "1,x", "")],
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
    in_streams, in_one = started_search.collection_rates(policy)
    assert in_streams > 0 and in_one > 0


def test_a_collection_that_stores_an_episode_is_refused_in_one_line():
    # at 1,000 random tuples one of the 100 timed exploring episodes succeeds and is stored
    ran = run_script("started_search.py", "--sizes", "1000", "--settings", "1")
    assert ran.returncode == 2 and "stored a successful episode" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
