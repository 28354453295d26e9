"""``benchmarks/exact_threads.py``: every index is timed on one thread and on every core over
the same queries, and a bad size is refused in one line."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "exact_threads.py"


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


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
