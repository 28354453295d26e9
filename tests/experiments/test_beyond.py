"""Beyond the paper: the comparisons' plan, and the report's section computed from the runs."""

import dataclasses
import json

import numpy as np
import pytest

from nnpolicy.analysis.stats import final_value, mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import beyond
from nnpolicy.experiments.beyond import (
    COMPARISONS,
    PAPER,
    Comparison,
    check_comparisons,
    comparison_of,
)
from nnpolicy.experiments.paper_runs import FULL, QUICK, Scale, paper_suite
from nnpolicy.experiments.run_folder import read_metrics, read_spec, without_clocks
from nnpolicy.reproduction import reproduce


def test_every_group_has_the_paper_s_variant_and_names_are_unique():
    check_comparisons(COMPARISONS)
    requests = paper_suite(FULL, ("beyond",))
    assert {r.experiment for r in requests} == {"beyond"}
    assert len({r.name for r in requests}) == len(requests) == 5 * len(COMPARISONS)
    for request in requests:
        comparison = comparison_of(request.name)
        assert comparison is not None and comparison.task == request.task
        assert request.iterations == comparison.iterations
        assert request.config.seed == request.seed
        for field, value in comparison.overrides.items():
            assert request.config.flat()[field] == value
    # the paper's variant is the defaults but for the paper's own protocol (Fig. 4's tau, Cart
    # Pole's action repeat, the graph index Fig. 2 searches Half-Cheetah's NN-2 with), which
    # every other variant of its group shares
    papers = {(c.group, c.task): c for c in COMPARISONS if c.variant == PAPER}
    for comparison in COMPARISONS:
        paper = papers[(comparison.group, comparison.task)]
        assert set(paper.overrides) <= {"threshold", "action_repeat", "index"}
        for shared, default in (("action_repeat", 1), ("index", "auto")):
            value = paper.overrides.get(shared, default)
            assert comparison.overrides.get(shared, default) == value


def test_beyond_runs_only_when_asked_and_the_quick_scale_caps_its_iterations():
    assert not [
        r for r in paper_suite(FULL, ("fig2", "fig3", "table1")) if r.experiment == "beyond"
    ]
    quick = paper_suite(QUICK, ("beyond",))
    assert {r.iterations for r in quick} == {2}
    assert {r.seed for r in quick} == {0, 1}


@pytest.mark.parametrize(
    ("comparisons", "message"),
    [
        ((Comparison("g", "SparseReacher", "nn1", "other", "q", 1),), "has no 'paper' variant"),
        (
            (
                Comparison("g", "SparseReacher", "nn1", PAPER, "q", 1),
                Comparison("g", "SparseReacher", "nn2", PAPER, "q", 1),
            ),
            "listed twice",
        ),
    ],
)
def test_a_group_without_its_baseline_or_with_a_name_twice_is_refused(comparisons, message):
    with pytest.raises(NNPolicyError, match=message):
        check_comparisons(comparisons)


def test_an_unknown_measure_is_refused():
    with pytest.raises(NNPolicyError, match="measure must be one of"):
        Comparison("g", "SparseReacher", "nn1", PAPER, "q", 1, measure="speed")


SMALL = (
    *(
        dataclasses.replace(c, sticky=(0.25,))
        for c in beyond._first_success("SparseMountainCar", "nn2", 2)[:2]
    ),
    *beyond._climbing("DenseReacher", -33.5, 5, 2),
)


def test_the_section_sets_each_setting_beside_the_paper_s_from_the_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(beyond, "COMPARISONS", SMALL)
    scale = dataclasses.replace(
        QUICK, train_episodes=6, eval_episodes=4, sticky_episodes=4, beyond_iterations=None
    )
    assert isinstance(scale, Scale)
    report = reproduce(tmp_path, scale=scale, only=("beyond",), workers=1, frames=False)
    text = report.read_text()
    assert "## Beyond the paper" in text
    assert "### The first success: SparseMountainCar" in text
    assert "### A threshold that climbs: DenseReacher" in text
    assert (tmp_path / "figures" / "beyond.png").is_file()
    records = json.loads((tmp_path / "summary.json").read_text())
    assert {r["experiment"] for r in records} == {"beyond"}
    runs = tmp_path / "runs"

    def finals(comparison, column):
        return [
            final_value(read_metrics(runs / beyond.run_name(comparison, seed)), column)
            for seed in range(scale.seeds)
        ]

    paper, top_k, _ = SMALL[2:]
    paired = np.subtract(finals(top_k, "eval_return_mean"), finals(paper, "eval_return_mean"))
    mean, low, high = mean_ci(paired)
    [record] = [
        r
        for r in records
        if r["task"] == "DenseReacher"
        and r["variant"] == "top-k"
        and r["metric"] == "final return minus the paper's"
    ]
    assert (record["mean"], record["ci_low"], record["ci_high"]) == pytest.approx((mean, low, high))
    assert record["seeds"] == scale.seeds
    # top-k keeps at most k episodes; the paper's fixed tau never prunes
    for seed in range(scale.seeds):
        rows = read_metrics(runs / beyond.run_name(top_k, seed))
        assert all(row["buffer_episodes"] <= 5 for row in rows)
    # Mountain Car: the paper's NN-2 never stores an episode in these few episodes
    car = text.split("### The first success: SparseMountainCar")[1].split("###")[0]
    assert "| paper (NN-2) |" in car and "never (0/2)" in car
    # sticky actions: a column where the setting asked for them, from each run's sticky.json
    assert "sticky 25% |" in car and "sticky" not in text.split("climbs: DenseReacher")[1]
    ou_first = SMALL[1]
    rates = [
        json.loads((runs / beyond.run_name(ou_first, seed) / "sticky.json").read_text())[0]
        for seed in range(scale.seeds)
    ]
    assert [rate["sticky"] for rate in rates] == [0.25, 0.25]
    [record] = [
        r for r in records if r["variant"] == "ou-first" and r["metric"] == "success at sticky 0.25"
    ]
    assert record["mean"] == pytest.approx(np.mean([rate["success_rate"] for rate in rates]))


PARTED = {
    ("SparseHalfCheetah", "nn2"): "searches the graph guided by default since the copies",
    ("SparseDoublePendulum", "nn2"): "parts between hosts in return and action norm",
}
"""Fig. 2 runs of the committed paper report that the beyond folder's copies no longer equal."""


def test_the_storing_groups_baselines_are_fig2_s_runs_with_the_same_settings():
    """Storing up to the success is measured against the Fig. 2 runs: the paper's variant of
    each storing group has their settings and iterations, and the committed beyond folder holds
    copies of the runs of the paper report committed when it was made (saved before guidance,
    so read with guidance 0), which the committed paper report's runs equal but where
    ``PARTED`` says why not."""
    from pathlib import Path

    fig2 = {r.name: r for r in paper_suite(FULL, ("fig2",))}
    storing = {r.name: r for r in paper_suite(FULL, ("beyond",)) if "/storing-" in r.name}
    root = Path(__file__).resolve().parents[2] / "docs" / "results"
    for (task, policy), variant in beyond.FIG2_BASELINES.items():
        group = beyond.slug(f"{beyond.STORING}, {policy.upper().replace('NN', 'NN-')}")
        for seed in range(FULL.seeds):
            ours = storing[f"beyond/{group}/{task}/{PAPER}/seed{seed}"]
            theirs = fig2[f"fig2/{task}/{variant}/seed{seed}"]
            assert ours.config.to_dict() == theirs.config.to_dict()
            assert (ours.iterations, ours.env_id, ours.env_kwargs) == (
                theirs.iterations,
                theirs.env_id,
                theirs.env_kwargs,
            )
            copy = root / "beyond" / "runs" / ours.name
            if copy.is_dir():
                original = root / "paper" / "runs" / theirs.name
                made_with, now_with = read_spec(copy).config, read_spec(original).config
                # the copies were saved before guidance existed, when every step searched
                assert (made_with.engine.guidance, now_with.engine.guidance) == (0, None)
                engine = dataclasses.replace(made_with.engine, guidance=None)
                assert dataclasses.replace(made_with, engine=engine) == now_with
                made = without_clocks(read_metrics(copy))
                now = without_clocks(read_metrics(original))
                if (task, policy) not in PARTED:
                    assert made == now
                elif task == "SparseDoublePendulum":  # success and buffers stay the same
                    kept = ("eval_success_rate", "train_success_rate", "buffer_size")
                    assert [[r[k] for k in kept] for r in made] == [
                        [r[k] for k in kept] for r in now
                    ]
                else:
                    assert len(made) == len(now) and made != now
    until = [r for name, r in storing.items() if "/until-success/" in name]
    assert until and all(r.config.admission.until_success for r in until)
