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


def test_a_baseline_saved_before_guidance_is_the_same_run_only_where_guidance_cannot_act(
    tmp_path, monkeypatch
):
    """A run saved without guidance loads with guidance 0; the default-guided request takes it
    on NN-1 or where NN-2's buffer stayed empty, and refuses it where NN-2 searched."""
    script = load("selection_baselines")
    results = tmp_path / "results"
    for (row, policy), source in selection.BASELINES.items():
        if row != "SparseReacher":
            continue
        monkeypatch.setattr(selection, "BASELINES", {(row, policy): source})
        shutil.copytree(script.RESULTS / source, results / source)
        for config in (results / source).glob("seed*/config.json"):
            config.write_text(config.read_text().replace('"guidance": null,', ""))
        if policy == "nn1":
            assert len(script.baseline_pairs(results)) == len(selection.SEEDS)
        else:
            with pytest.raises(NNPolicyError, match="is not the run selection/SparseReacher/"):
                script.baseline_pairs(results)


TWO_ROWS = (
    selection.Row("PointMass", {"nn1": 3, "nn2": 2}, sticky=(0.0, 0.5)),
    selection.Row("PointMass", {"nn1": 2, "nn2": 2}, {"action_repeat": 2}, suffix="repeat2"),
)


def test_the_report_applies_the_criterion_to_the_runs(tmp_path, monkeypatch):
    """A selection of two rows of PointMass and one candidate per policy, run for real: the
    report's paired differences, verdicts and choice follow from the run files."""
    import dataclasses
    import json

    import numpy as np

    from nnpolicy.analysis import selection_records
    from nnpolicy.analysis.stats import final_value, mean_ci
    from nnpolicy.experiments.run_folder import read_metrics
    from nnpolicy.reproduction import reproduce

    settings = tuple(
        selection.Setting(row, policy, preset)
        for row in TWO_ROWS
        for policy, preset in (
            ("nn1", PAPER),
            ("nn1", "nn1-reliable"),
            ("nn2", PAPER),
            ("nn2", "nn2-std"),
        )
    )
    monkeypatch.setattr(selection, "ROWS", TWO_ROWS)
    monkeypatch.setattr(selection, "SETTINGS", settings)
    monkeypatch.setattr(selection, "SEEDS", range(2))
    scale = dataclasses.replace(
        QUICK, seeds=2, train_episodes=6, eval_episodes=6, sticky_episodes=4, beyond_iterations=None
    )
    report = reproduce(tmp_path, scale=scale, only=("selection",), workers=1, frames=False)
    text = report.read_text()
    assert text.startswith("# nnpolicy: the recommended presets' selection")
    assert "## The recommended presets: the selection" in text and "16 of 16 runs" in text
    assert "| setting | PointMass | PointMass, 50% sticky | PointMass-repeat2 |" in text

    def finals(setting, sticky=False):
        values = []
        for seed in range(2):
            folder = tmp_path / "runs" / setting.run_name(seed)
            if sticky:
                rates = json.loads((folder / "sticky.json").read_text())
                values.append(next(r["success_rate"] for r in rates if r["sticky"] == 0.5))
            else:
                values.append(final_value(read_metrics(folder), "eval_success_rate"))
        return np.array(values)

    records = json.loads((tmp_path / "summary.json").read_text())
    gathered = selection_records.gather(
        selection_records.Sweep(tmp_path, paper_suite(scale, ("selection",)))
    )
    for policy in ("nn1", "nn2"):
        paper, candidate = gathered.settings[policy]
        mine = [s for s in settings if s.policy == policy]
        low_ends = []
        for task, (ours, theirs, sticky) in {
            "PointMass": (mine[1], mine[0], False),
            "PointMass, 50% sticky": (mine[1], mine[0], True),
            "PointMass-repeat2": (mine[3], mine[2], False),
        }.items():
            mean, low, high = mean_ci(finals(ours, sticky) - finals(theirs, sticky))
            [record] = [
                r
                for r in records
                if r["task"] == task
                and r["variant"] == candidate.preset
                and r["metric"] == "final success minus the paper's"
            ]
            assert (record["mean"], record["ci_low"], record["ci_high"]) == pytest.approx(
                (mean, low, high), nan_ok=True
            )
            low_ends.append(low)
        qualifies = all(low > -selection_records.MARGIN for low in low_ends)
        assert candidate.qualifies is qualifies
        assert gathered.chosen[policy] == (candidate.preset if qualifies else PAPER)
        assert candidate.iqm is not None and candidate.improvement is not None
        name = "NN-1" if policy == "nn1" else "NN-2"
        if qualifies:
            assert f"**{name}: {candidate.preset} is chosen**" in text
        else:
            assert f"**{name}: no candidate qualifies" in text


def test_nothing_is_chosen_while_a_run_is_missing(tmp_path):
    from nnpolicy.analysis import selection_records

    script = load("selection_baselines")
    script.copy_baselines(tmp_path)  # the paper's variants only: every candidate lacks its runs
    gathered = selection_records.gather(
        selection_records.Sweep(tmp_path, paper_suite(FULL, ("selection",)))
    )
    assert gathered.finished == 50 and gathered.planned == 270
    assert gathered.chosen == {"nn1": None, "nn2": None}
    assert all(c.qualifies is None for s in gathered.settings.values() for c in s)


def test_a_candidate_ruled_out_on_a_complete_task_needs_no_more_runs():
    """Once both it and the paper's have every seed on a task whose paired interval reaches
    below -0.03, a candidate is out whatever its missing tasks give; the choice is then made
    among the others, and not before each of them is complete or out."""
    from nnpolicy.analysis import selection_records as sr

    labels = [t.label for t in sr.tasks()]
    seeds = list(selection.SEEDS)
    noise = [0.0, 0.02, -0.01, 0.01, -0.02]

    def setting(preset, shift, tasks_done):
        finals = {
            task: {seed: 0.5 + shift.get(task, 0.1) + noise[seed] for seed in seeds}
            for task in tasks_done
        }
        return sr.Setting(preset, "nn2", finals)

    def decide(*candidates):
        paper = sr.Setting(PAPER, "nn2", {t: {s: 0.5 + noise[s] for s in seeds} for t in labels})
        found = [paper, *candidates]
        for one in found[1:]:
            sr.compare(one, paper)
        return sr._choice(found)

    worse = setting("a", {labels[0]: -0.2}, labels[:1])  # out on its one complete task
    better = setting("b", {}, labels)  # +0.1 everywhere, every run in
    assert decide(worse, better) == "b"
    assert worse.qualifies is False and worse.missing == labels[1:]
    assert better.qualifies is True
    undecided = setting("c", {}, labels[:3])  # no worse where it ran, runs missing
    assert decide(setting("a", {labels[0]: -0.2}, labels[:1]), undecided) is None
    assert undecided.qualifies is None
    # a task with seeds missing does not rule out, however wide its interval
    partial = sr.Setting("d", "nn2", {labels[0]: {0: 0.0, 1: 1.0}})
    decide(partial)
    assert partial.differences[labels[0]].ci_low < -1 and partial.qualifies is None
    # no candidate left in: the paper's stays
    assert decide(setting("a", {labels[0]: -0.2}, labels[:1])) == PAPER
