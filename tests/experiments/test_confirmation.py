"""The recommended presets' confirmation: its runs on seeds the selection never saw, and its
report's numbers recomputed from the run files."""

import dataclasses
import json

import numpy as np
import pytest

from nnpolicy.experiments import confirmation, selection
from nnpolicy.experiments.paper_runs import FULL, QUICK, paper_suite
from nnpolicy.policies.presets import PAPER, PRESETS, RECOMMENDED


def test_the_confirmation_runs_each_chosen_preset_and_the_papers_on_seeds_5_to_9():
    requests = paper_suite(FULL, ("confirmation",))
    assert {r.seed for r in requests} == set(range(5, 10))
    assert not {r.seed for r in requests} & set(selection.SEEDS)
    settings = {r.name.rsplit("/", 1)[0] for r in requests}
    expected = {
        f"confirmation/{row.name}/{policy}-{PAPER}"
        if preset == PAPER
        else f"confirmation/{row.name}/{preset}"
        for row in selection.ROWS
        for policy, preset in RECOMMENDED.items()
        for preset in (PAPER, preset)
    }
    assert settings == expected
    assert len(requests) == len(expected) * 5
    # the same rows, iterations and protocol as the selection's
    picked = {r.name: r for r in paper_suite(FULL, ("selection",))}
    for r in requests:
        twin = picked[
            r.name.replace("confirmation/", "selection/").replace(f"seed{r.seed}", "seed0")
        ]
        assert (r.iterations, r.sticky, r.env_id) == (twin.iterations, twin.sticky, twin.env_id)
        assert r.config == dataclasses.replace(twin.config, seed=r.seed)


def test_a_chosen_candidate_runs_beside_the_papers(monkeypatch):
    monkeypatch.setattr(confirmation, "RECOMMENDED", {"nn1": PAPER, "nn2": "nn2-std"})
    variants = {(s.policy, s.variant) for s in confirmation.settings()}
    assert variants == {("nn1", "nn1-paper"), ("nn2", "nn2-paper"), ("nn2", "nn2-std")}
    [setting] = [s for s in confirmation.settings() if s.preset == "nn2-std"][:1]
    assert PRESETS["nn2-std"].options.items() <= setting.overrides.items()


ROWS = (selection.Row("PointMass", {"nn1": 3, "nn2": 3}, sticky=(0.0, 0.5)),)


def test_the_report_sets_each_preset_beside_the_papers_and_its_target(tmp_path, monkeypatch):
    from nnpolicy.analysis import confirmation_report
    from nnpolicy.analysis.stats import final_value, mean_ci
    from nnpolicy.experiments.run_folder import read_metrics
    from nnpolicy.reproduction import reproduce

    monkeypatch.setattr(selection, "ROWS", ROWS)
    monkeypatch.setattr(confirmation, "ROWS", ROWS)
    monkeypatch.setattr(confirmation, "RECOMMENDED", {"nn1": PAPER, "nn2": "nn2-std"})
    monkeypatch.setattr(confirmation, "SEEDS", range(5, 7))
    monkeypatch.setattr(
        confirmation_report, "TARGETS", {("PointMass", "nn1"): 0.0, ("PointMass", "nn2"): 1.01}
    )
    scale = dataclasses.replace(
        QUICK, seeds=2, train_episodes=6, eval_episodes=6, sticky_episodes=4, beyond_iterations=None
    )
    report = reproduce(tmp_path, scale=scale, only=("confirmation",), workers=1, frames=False)
    text = report.read_text()
    assert text.startswith("# nnpolicy: the recommended presets' confirmation")
    assert "seeds 5 to 6" in text and "6 of 6 runs finished" in text
    assert "### NN-1: the paper's NN-1" in text and "### NN-2: nn2-std" in text

    def finals(variant):
        return np.array(
            [
                final_value(
                    read_metrics(tmp_path / f"runs/confirmation/PointMass/{variant}/seed{seed}"),
                    "eval_success_rate",
                )
                for seed in (5, 6)
            ]
        )

    records = json.loads((tmp_path / "summary.json").read_text())

    def record(setting, metric):
        [found] = [
            r
            for r in records
            if r["task"] == "PointMass" and r["setting"] == setting and r["metric"] == metric
        ]
        return found

    for setting, variant in (("nn1: paper", "nn1-paper"), ("nn2: nn2-std", "nn2-std")):
        final = record(setting, "final success")
        assert final["mean"] == pytest.approx(finals(variant).mean()) and final["seeds"] == 2
    mean, low, high = mean_ci(finals("nn2-std") - finals("nn2-paper"))
    difference = record("nn2: nn2-std", "final success minus the paper's")
    assert (difference["mean"], difference["ci_low"], difference["ci_high"]) == pytest.approx(
        (mean, low, high), nan_ok=True
    )
    # NN-1's target (0) is met; NN-2's (1.01) cannot be, and says by how much it falls short
    nn1_row = next(line for line in text.splitlines() if line.startswith("| PointMass |"))
    assert nn1_row.endswith("| >= 0 | yes |")
    assert f"| >= 1.01 | no ({finals('nn2-std').mean():.2f}) |" in text
