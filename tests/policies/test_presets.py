"""Presets: named compositions of options, on the command line and in the library."""

import json
import re
from pathlib import Path

import pytest

from nnpolicy.cli import main
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NNConfig
from nnpolicy.policies.presets import (
    CANDIDATES,
    PAPER,
    PRESETS,
    RECOMMENDED,
    RECOMMENDED_NAME,
    preset_named,
)

PROTOCOL = Path(__file__).resolve().parents[2] / "docs" / "results" / "recommended" / "protocol.md"
TINY = ["--env", "nnpolicy/PointMass-v0", "--train-episodes", "10", "--eval-episodes", "10"]


def test_the_paper_preset_is_the_default_config():
    assert NNConfig.preset(PAPER) == NNConfig()
    assert NNConfig.preset(PAPER, "nn1") == NNConfig.preset(PAPER, "nn2") == NNConfig()


@pytest.mark.parametrize("preset", CANDIDATES, ids=lambda p: p.name)
def test_every_candidate_builds_a_config_its_policy_runs(preset):
    config = NNConfig.preset(preset.name, preset.policy)
    assert config.changed() == preset.options
    assert config.refusal(preset.policy) is None
    other = "nn1" if preset.policy == "nn2" else "nn2"
    with pytest.raises(NNPolicyError, match=f"use --policy {preset.policy}"):
        NNConfig.preset(preset.name, other)


def test_the_candidates_are_the_protocols_in_its_order():
    # the protocol's table names each candidate in backticks in its first column
    listed = re.findall(r"^\| `([a-z0-9-]+)` \| NN-(\d) \|", PROTOCOL.read_text(), re.M)
    assert [(name, f"nn{kind}") for name, kind in listed] == [
        (p.name, p.policy) for p in CANDIDATES
    ]


def test_an_explicit_option_overrides_the_presets_value():
    config = NNConfig.preset("nn2-std-until", "nn2", key_scale="none", seed=3)
    assert config.keys is None
    assert config.admitting.until_success and config.seed == 3


def test_an_unknown_preset_is_refused_naming_the_known_ones():
    with pytest.raises(NNPolicyError, match="unknown preset 'best'; known presets: paper, "):
        preset_named("best")
    assert set(PRESETS) == {PAPER, RECOMMENDED_NAME, *(p.name for p in CANDIDATES)}


def test_train_records_the_preset_and_lets_a_flag_override_it(tmp_path, capsys):
    run = tmp_path / "run"
    args = ["train", *TINY, "--policy", "nn2", "--iterations", "1", "--out", str(run)]
    assert main([*args, "--preset", "nn2-std-until", "--key-scale", "none"]) == 0
    stored = json.loads((run / "config.json").read_text())
    assert stored["preset"] == "nn2-std-until"
    config = NNConfig.from_dict(stored["config"])
    assert config == NNConfig.preset(
        "nn2-std-until", key_scale="none", train_episodes=10, eval_episodes=10
    )
    # resuming under another preset contradicts the stored one and its options
    assert main([*args, "--preset", "nn2-std", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "preset 'nn2-std-until' (asked: 'nn2-std')" in err and "key_scale" in err
    # resuming without naming one keeps the stored settings
    assert main([*args[:-4], "--iterations", "2", "--out", str(run), "--resume"]) == 0
    assert json.loads((run / "config.json").read_text())["preset"] == "nn2-std-until"


def test_a_run_without_a_preset_records_none(tmp_path):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--iterations", "1", "--out", str(run)]) == 0
    assert "preset" not in json.loads((run / "config.json").read_text())


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (
            ["--preset", "best"],
            "unknown preset 'best'; known presets: paper, recommended, nn1-reliable",
        ),
        (["--preset", "nn2-std"], "preset nn2-std is one of NN-2's; for NN-1 choose one of"),
    ],
)
def test_train_refuses_a_bad_preset_in_one_line(tmp_path, capsys, flags, message):
    assert main(["train", *TINY, "--out", str(tmp_path / "run"), *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()


def test_the_recommended_preset_is_the_selections_choice_per_policy():
    """The paper's, for both: the selection ruled every candidate out (its report says so)."""
    assert RECOMMENDED == {"nn1": PAPER, "nn2": PAPER}
    report = (PROTOCOL.parent / "selection" / "report.md").read_text()
    for name in ("NN-1", "NN-2"):
        assert (
            f"**{name}: no candidate qualifies; the paper's {name} stays the recommendation.**"
            in (report)
        )
    assert NNConfig.preset(RECOMMENDED_NAME, "nn1") == NNConfig.preset(RECOMMENDED_NAME, "nn2")
    assert NNConfig.preset(RECOMMENDED_NAME, "nn2") == NNConfig()
    with pytest.raises(NNPolicyError, match="name the policy"):
        NNConfig.preset(RECOMMENDED_NAME)
    assert preset_named(RECOMMENDED_NAME).summary.endswith("NN-1 the paper's, NN-2 the paper's")
