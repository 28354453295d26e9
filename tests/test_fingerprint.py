"""The behaviour fingerprint: the code still does what it did when the fingerprint was recorded.

``scripts/fingerprint.py --write`` records it; these tests make it again and compare it
exactly, clocks aside (``tests/fingerprint/``).
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "analysis"))
from script_files import load  # noqa: E402

fingerprint = load("fingerprint")


def test_every_option_run_makes_the_recorded_metrics():
    expected = fingerprint.committed("options")
    assert sorted(expected) == sorted(fingerprint.OPTION_RUNS)
    assert fingerprint.differences(expected, fingerprint.option_runs()) == []


@pytest.mark.slow
def test_reproduce_quick_makes_the_recorded_metrics():
    expected = fingerprint.committed("reproduce-quick")
    assert fingerprint.differences(expected, fingerprint.reproduce_quick()) == []


def test_a_changed_metric_is_named():
    expected = {"a/run": [{"iteration": 1, "eval_success_rate": 0.5}]}
    found = {"a/run": [{"iteration": 1, "eval_success_rate": 0.6}], "b/run": []}
    assert fingerprint.differences(expected, found) == [
        "a/run: iteration 1 differs in eval_success_rate",
        "b/run: not in the fingerprint",
    ]
