"""``benchmarks/search_designs.py``: its recall tells exact answers from others, and the
successors' shortcut is counted."""

import sys
from pathlib import Path

import numpy as np
import pytest

from benchmark_script import run_script

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import search_designs  # noqa: E402
from buffers import ExactTally, cheetah_nn2, fill  # noqa: E402
from nnpolicy.index import FlatIndex, HNSWIndex  # noqa: E402


@pytest.fixture(scope="module")
def workload():
    policy = cheetah_nn2("exact")
    fill(policy, 3_000)
    sets = search_designs.acting_sets(policy, 3)
    tally = ExactTally(policy, 0.0)
    best = {name: [tally.nearest_squared(h) for h in hs] for name, hs in sets.items()}
    return policy, tally.keys, sets, best


def test_exact_answers_are_all_hits_and_a_shifted_answer_is_not(workload):
    policy, keys, sets, best = workload
    exact = FlatIndex(keys.shape[1])
    exact.add(keys)

    def exact_step(queries, previous, distances):
        squared, rows = exact.knn(queries, search_designs.CANDIDATES)
        return rows, np.sqrt(squared), len(queries)

    def shifted_step(queries, previous, distances):
        rows, near, count = exact_step(queries, previous, distances)
        return rows[:, ::-1], near[:, ::-1], count  # the 8th nearest first

    for name, histories in sets.items():
        assert search_designs.measure(exact_step, keys, histories, best[name])["recall"] == 1.0
        shifted = search_designs.measure(shifted_step, keys, histories, best[name])
        assert shifted["recall"] < 0.5


def test_successors_taken_skip_the_graph_and_every_design_runs(workload):
    policy, keys, sets, best = workload
    graph = HNSWIndex.from_keys(keys)
    loose = search_designs.begun(policy, graph, keys, 16, 100.0)  # successors nearly always
    measured = search_designs.measure(loose, keys, sets["evaluating"], best["evaluating"])
    assert measured["searched_share"] < 0.1
    for name, make in search_designs.designs(policy, keys):
        row = search_designs.measure(make(), keys, sets["collecting"], best["collecting"])
        assert 0.5 < row["recall"] <= 1.0 and row["us_per_query"] > 0, name


@pytest.mark.parametrize("option", [["--tuples", "5"], ["--episodes", "0"], ["--tuples", "x"]])
def test_bad_options_are_refused_in_one_line(option):
    ran = run_script("search_designs.py", *option)
    assert ran.returncode == 2 and option[0] in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
