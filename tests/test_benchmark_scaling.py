"""``benchmarks/scaling.py``: a row says how much its timed collections stored, and a guidance
setting it cannot measure is refused in one line."""

import json
import sys

import pytest

from benchmark_script import BENCHMARKS, run_script

sys.path.insert(0, str(BENCHMARKS))
from scaling import guided_label  # noqa: E402


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--guide-ef", "16"], "guidance"),
        (["--guidance", "8", "--guide-ef", "-1"], "guide_ef"),
        (["--guidance", "8", "--guide-tolerance", "-2"], "guide_tolerance"),
        (["--max-tuples", "10"], "--max-tuples"),
        (["--guidance", "1", "--guide-gap", "2"], "guide_gap"),
        (["--guidance", "8", "--guide-gap", "0.5"], "guide_gap"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(args, named):
    ran = run_script("scaling.py", *args)
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


def test_a_row_counts_what_its_timed_collections_stored():
    ran = run_script("scaling.py", "--max-tuples", "1000", "--guidance", "4", "--json")
    assert ran.returncode == 0, ran.stderr
    (row,) = json.loads(ran.stdout)["rows"]
    # the buffer is filled with whole 200-step episodes to 1,000 tuples before the collections
    assert row["tuples"] - row["stored_while_timed"] == 1_000
    assert row["stored_while_timed"] == 200  # one exploring episode succeeds, as in every run


def test_the_plot_names_the_guided_search_it_measured():
    assert guided_label(8, -1.0, 16) == "begun at the successors (K 8, E 16)"
    assert guided_label(8, -0.1, 24) == "successor-guided (K 8, T -0.1, E 24)"
    assert guided_label(8, 0.1, 0) == "successor-guided (K 8, T 0.1)"
    assert guided_label(8, 100.0, 24, 2.5) == "successor-guided (K 8, T 100, G 2.5, E 24)"
