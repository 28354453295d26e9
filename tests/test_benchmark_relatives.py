"""``benchmarks/relatives.py``: every design answers the same workload, ours are set against the
cheaper relative, and bad input is refused in one line."""

import json

import pytest

from benchmark_script import run_script


def run(*args):
    return run_script("relatives.py", *args)


def test_each_design_is_measured_on_a_small_buffer():
    ran = run("--sizes", "2000", "--seconds", "0.05", "--json")
    assert ran.returncode == 0, ran.stderr
    (row,) = json.loads(ran.stdout)["rows"]
    designs = row["designs"]
    assert set(designs) == {
        "kd-tree-per-episode",
        "brute-force",
        "ours-default",
        "ours-hnsw",
        "ours-hnsw-guided",
        "ours-hnsw-begun",
        "ours-hnsw-taken-or-begun",
        "ours-hnsw-gap",
    }
    assert designs["brute-force"]["recall"] == 1.0
    begun = designs["ours-hnsw-begun"]
    assert begun["searched_share"] == pytest.approx(1.0, abs=0.02)  # tolerance -1: all search
    assert begun["recall"] >= 0.95 and begun["ratio_over_best_relative"] > 0
    taken = designs["ours-hnsw-taken-or-begun"]
    assert 0 < taken["searched_share"] < 1  # some steps are the successors' alone
    assert 0 < designs["ours-hnsw-gap"]["searched_share"] < 1


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--sizes", "ten"], "--sizes"),
        (["--sizes", "500"], "--sizes"),
        (["--seconds", "0"], "--seconds"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(args, named):
    ran = run(*args)
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
