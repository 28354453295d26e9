"""``benchmarks/guide_rules.py``: each setting is scored on its own episodes."""

import sys
from pathlib import Path

import pytest

from benchmark_script import run_script

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import guide_rules  # noqa: E402
from buffers import ExactTally, cheetah_nn2, fill  # noqa: E402


@pytest.fixture(scope="module")
def filled():
    policy = cheetah_nn2("hnsw")
    fill(policy, 3_000)
    return policy, ExactTally(policy, 1e-6)


def test_a_setting_that_always_takes_a_successor_follows_its_mistakes(filled):
    policy, tally = filled
    default = guide_rules.setting_row(policy, tally, 2.5, 100.0, 24, 1.0)
    # a gap of 1: the nearest successor always stands out, so no step after the first searches
    always = guide_rules.setting_row(policy, tally, 1.0, 100.0, 24, 1.0)
    assert always["searched_share_evaluating"] < 0.01 < default["searched_share_evaluating"]
    assert always["recall_evaluating"] < default["recall_evaluating"]
    assert always["search_us_a_step"] < default["search_us_a_step"]


def test_a_begun_search_is_timed_on_the_histories_met(filled):
    policy, _ = filled
    queries, starts = guide_rules.collecting_queries(policy)
    assert len(queries) == len(starts) > 100 * 190 and starts.shape[1] == guide_rules.CANDIDATES
    assert guide_rules.us_per_search(policy, queries[:200], starts[:200], 16) > 0


def test_an_exploring_episode_stored_is_refused_in_one_line():
    # at 1,000 random tuples one of the 100 exploring episodes succeeds and is stored
    ran = run_script("guide_rules.py", "--tuples", "1000", "--gaps", "2.5", "--tolerances", "100")
    assert ran.returncode == 2 and "stored a successful episode" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


@pytest.mark.parametrize(
    ("option", "value"),
    [("--tuples", v) for v in ("abc", "10", "1000,2000")]
    + [("--gaps", v) for v in ("0.5", "x", "", "101", "nan")]
    + [("--tolerances", "-2"), ("--efs", "4")],
)
def test_bad_options_are_refused_in_one_line(option, value):
    ran = run_script("guide_rules.py", option, value)
    assert ran.returncode == 2 and option in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
