"""The recommended presets' selection: the runs its protocol fixes, and its copied baselines."""

import re
import shutil
import sys
from pathlib import Path

import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import selection
from nnpolicy.experiments.backends import is_done
from nnpolicy.experiments.paper_runs import FULL, QUICK, STICKY_LEVELS, paper_suite
from nnpolicy.policies.presets import CANDIDATES, PAPER, PRESETS

sys.path.insert(0, str(Path(__file__).parents[1] / "analysis"))
from script_files import load  # noqa: E402

PROTOCOL = Path(__file__).resolve().parents[2] / "docs" / "results" / "recommended" / "protocol.md"


def test_the_rows_are_the_protocols_tasks_and_iterations():
    # the protocol's budget table: task, NN-1 iterations, NN-2 iterations; its second row is
    # the first's runs evaluated under sticky actions
    table = re.findall(r"^\| (Sparse [^|]+) \| (\d+) \| (\d+) \|$", PROTOCOL.read_text(), re.M)
    budgets = [(int(nn1), int(nn2)) for _, nn1, nn2 in table]
    assert "sticky" in table[1][0] and budgets[1] == budgets[0]
    del budgets[1]
    assert budgets == [(row.iterations["nn1"], row.iterations["nn2"]) for row in selection.ROWS]
    assert selection.STICKY == STICKY_LEVELS
    assert [row.sticky for row in selection.ROWS] == [STICKY_LEVELS] + [()] * 5


def test_every_row_runs_the_paper_and_each_candidate_of_both_policies():
    requests = paper_suite(FULL, ("selection",))
    per_row = len(CANDIDATES) + 2  # the paper's variant of each policy
    assert len(requests) == len(selection.ROWS) * per_row * len(selection.SEEDS) == 270
    assert len({r.name for r in requests}) == len(requests)
    for request in requests:
        setting = next(s for s in selection.SETTINGS if s.run_name(request.seed) == request.name)
        preset = PRESETS[setting.preset]
        assert preset.policy in (None, request.policy)
        assert request.config.refusal(request.policy) is None
        changed = request.config.changed()
        for flag, value in {**preset.options, **setting.row.protocol}.items():
            assert changed[flag] == value
        if setting.preset == PAPER:  # the paper's method under the row's protocol alone
            expected = {**setting.row.protocol}
            if request.policy == "nn2":
                expected.update(setting.row.nn2_protocol)
            changed.pop("seed", None)
            assert changed == expected


def test_the_quick_scale_caps_the_selections_iterations():
    assert {r.iterations for r in paper_suite(QUICK, ("selection",))} == {QUICK.beyond_iterations}


def test_each_baseline_is_the_committed_run_of_the_same_settings(tmp_path):
    """The committed runs copied in as paper variants have exactly their requests' settings,
    and once copied the sweep counts them as done."""
    script = load("selection_baselines")
    pairs = script.baseline_pairs()
    assert len(pairs) == len(selection.BASELINES) * len(selection.SEEDS) == 50
    assert script.copy_baselines(tmp_path) == [request.name for request, _ in pairs]
    for request, source in pairs:
        copy = tmp_path / "runs" / request.name
        assert (copy / "metrics.jsonl").read_bytes() == (source / "metrics.jsonl").read_bytes()
        assert is_done(request, copy)
    assert script.copy_baselines(tmp_path) == []  # what is there is left as it is


def test_a_baseline_of_other_settings_is_refused(tmp_path, monkeypatch):
    script = load("selection_baselines")
    (row, policy), source = next(iter(selection.BASELINES.items()))
    monkeypatch.setattr(selection, "BASELINES", {(row, policy): source})
    results = tmp_path / "results"
    shutil.copytree(script.RESULTS / source, results / source)
    config = results / source / "seed3" / "config.json"
    config.write_text(config.read_text().replace('"iterations": ', '"iterations": 1'))
    with pytest.raises(NNPolicyError, match=f"seed3 is not the run selection/{row}/"):
        script.baseline_pairs(results)
