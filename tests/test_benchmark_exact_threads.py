"""``benchmarks/exact_threads.py``: every index is timed on one thread and on every core over
the same queries, and a bad size is refused in one line."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from benchmark_script import BENCHMARKS, run_script
from nnpolicy import threads


def run(*args, on_one_core=False):
    if not on_one_core:
        return run_script("exact_threads.py", *args)
    core = str(min(os.sched_getaffinity(0)))
    command = ["taskset", "-c", core, sys.executable, str(BENCHMARKS / "exact_threads.py"), *args]
    return subprocess.run(command, capture_output=True, text=True)


@pytest.mark.skipif(threads.cores() < 2, reason="one thread and every core are the same here")
def test_each_index_is_timed_on_one_thread_and_on_every_core():
    ran = run("--sizes", "2000", "--json")
    assert ran.returncode == 0, ran.stderr
    rows = json.loads(ran.stdout)["rows"]
    assert [(row["tuples"], row["index"]) for row in rows] == [
        (2000, "exact"),
        (2000, "ivf"),
        (2000, "hnsw"),
    ]
    for row in rows:
        assert row["us_per_query_one"] > 0 and row["us_per_query_all"] > 0
        assert row["one_over_all"] == row["us_per_query_one"] / row["us_per_query_all"]
    # the graph walks each query on its own: its answer does not depend on the threads
    assert rows[2]["distances_equal"] and rows[2]["rows_equal"]


def test_a_bad_size_is_refused_in_one_line():
    ran = run("--sizes", "10")
    assert ran.returncode == 2 and "--sizes" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


@pytest.mark.skipif(shutil.which("taskset") is None, reason="needs taskset to hold it to one core")
def test_one_core_is_refused_in_one_line_as_having_nothing_to_compare():
    ran = run("--sizes", "2000", on_one_core=True)
    assert ran.returncode == 2 and "one core" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
