"""NNConfig: the paper's protocol, the option groups beyond it, and the flat form."""

import json
from pathlib import Path

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig
from nnpolicy.policies.config import OPTIONS, PAPER
from nnpolicy.policies.options import (
    Admission,
    Archive,
    EmptyBufferNoise,
    Engine,
    Exploration,
    KeyScale,
    NN1Retrieval,
    NN2Retrieval,
)

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
POINT = "nnpolicy/PointMass-v0"


def test_the_default_config_is_the_papers_with_every_group_absent():
    c = NNConfig()
    assert (c.exploration, c.admission, c.nn1, c.nn2, c.keys) == (None,) * 5
    assert c.engine == Engine()
    assert c.changed() == {}
    assert (c.threshold, c.noise_sigma, c.history, c.train_episodes) == (1.0, 0.2, 4, 100)


def test_typed_groups_and_flat_options_build_the_same_config():
    typed = NNConfig(
        seed=3,
        exploration=Exploration(
            noise="gaussian",
            empty_buffer=EmptyBufferNoise(sigma=1.0, ou_dt=None),
            archive=Archive(size=20, share=0.3),
        ),
        admission=Admission(rule="top-k", k=4),
        nn2=NN2Retrieval(neighbours=5, weighting="uniform"),
        keys=KeyScale(),
        engine=Engine(index="hnsw"),
    )
    flat = NNConfig(seed=3).with_options(
        noise="gaussian",
        empty_buffer="noise",
        empty_buffer_sigma=1.0,
        archive_size=20,
        archive_share=0.3,
        threshold_rule="top-k",
        threshold_k=4,
        neighbours=5,
        weighting="uniform",
        key_scale="std",
        index="hnsw",
    )
    assert typed == flat
    assert NNConfig.from_dict(typed.to_dict()) == typed  # the nested form
    assert NNConfig.from_dict(typed.flat()) == typed  # the flat form
    assert json.loads(json.dumps(typed.to_dict())) == typed.to_dict()  # plain data


def test_an_option_set_to_its_default_leaves_its_group_absent():
    assert NNConfig().with_options(neighbours=1, choose="nearest", key_scale="none") == NNConfig()
    assert NNConfig().with_options(candidates=3).nn1 == NN1Retrieval(candidates=3)


def test_every_option_has_a_flag_help_rule_and_section():
    flags = [option.flag for option in OPTIONS]
    assert len(flags) == len(set(flags)) == len(NNConfig().flat()) == 43
    assert all(option.help and option.rule for option in OPTIONS)
    paper = [option.flag for option in OPTIONS if option.section == PAPER]
    assert paper[:3] == ["threshold", "train_episodes", "eval_episodes"] and len(paper) == 12
    assert {option.section for option in OPTIONS} == {
        PAPER,
        "exploration",
        "admission",
        "NN-1 retrieval",
        "NN-2 retrieval",
        "keys",
        "engine",
    }


@pytest.mark.parametrize(
    ("kind", "options", "message"),
    [
        ("nn1", {"neighbours": 3}, "neighbours apply to NN-2 only"),
        ("nn2", {"choose": "reliable"}, "choose apply to NN-1 only"),
        ("nn2", {"replan_drift": 0.1}, "replan_drift applies to NN-1 only"),
    ],
)
def test_a_group_of_the_other_policy_is_refused_in_one_line(kind, options, message):
    config = NNConfig().with_options(**options)
    assert message in (config.refusal(kind) or "")
    with pytest.raises(NNPolicyError, match=message):
        (NN1 if kind == "nn1" else NN2)(POINT, config)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: NNConfig().with_options(empty_buffer_sigma=1.0), "applies only with empty_buffer"),
        (lambda: NNConfig().with_options(replan_drift=0.1, choose="reliable"), "one or the other"),
        (lambda: NNConfig(nn2=NN2Retrieval(neighbours=0)), "neighbours must be >= 1"),
        (lambda: NNConfig(exploration=Exploration(repeat_min=3)), "is above explore_repeat_max"),
        (lambda: NNConfig(admission=Admission(success="info", rule="top-k")), "success info"),
        (lambda: NNConfig(nn1="reliable"), "nn1 must be a NN1Retrieval"),
        (lambda: NNConfig.from_dict({"nn2": {"k": 5}}), "unknown fields of config field nn2"),
        (lambda: NNConfig.from_dict({"nn2": 5}), "config field nn2 must be an object"),
        (lambda: NNConfig.from_dict({"noise": "ou", "engine": {}}), "in one form or the other"),
        (lambda: NNConfig.from_dict({"bogus": 1}), "unknown config fields: bogus"),
    ],
)
def test_a_combination_that_makes_no_sense_is_one_line(build, message):
    with pytest.raises(NNPolicyError, match=message) as caught:
        build()
    assert "\n" not in str(caught.value)


ADDED_SINCE = {"engine": {"guide_gap": 0.0, "guide_ef": 0}}
"""Options added after the committed run folders were written, with the default they load with."""


def test_every_committed_config_still_loads_and_keeps_its_values():
    configs = []
    for path in sorted(RESULTS.rglob("*.json")):
        data = json.loads(path.read_text())
        if path.name == "plan.json":
            configs += [(r["config"], r["policy"]) for r in data]
        elif path.name == "config.json" and "config" in data:
            configs.append((data["config"], data["policy"]))
    assert len(configs) > 500
    nested = 0
    for data, kind in configs:
        config = NNConfig.from_dict(data)
        if any(isinstance(value, dict) for value in data.values()):  # the nested form
            nested += 1
            written = config.to_dict()
            for group, added in ADDED_SINCE.items():  # options newer than the file: defaults
                if isinstance(data.get(group), dict):
                    newer = {k: v for k, v in added.items() if k not in data[group]}
                    assert {k: written[group].pop(k) for k in newer} == newer
            assert written == data
        else:  # the flat form of older files
            assert config.flat() == {**NNConfig().flat(), "guidance": 0, **data}
        assert kind == "ppo" or config.refusal(kind) is None
    assert nested  # the beyond plan is written in the nested form


def test_a_config_saved_before_guidance_goes_on_searching_every_step():
    assert NNConfig().engine.guidance is None  # today's default: on the graph
    assert NNConfig.from_dict(NNConfig().to_dict()).engine.guidance is None
    flat = {k: v for k, v in NNConfig().flat().items() if k != "guidance"}
    assert NNConfig.from_dict(flat).engine.guidance == 0
    nested = NNConfig().with_options(index="hnsw").to_dict()
    del nested["engine"]["guidance"]
    loaded = NNConfig.from_dict(nested)
    assert loaded.engine.guidance == 0 and loaded.engine.index == "hnsw"
    del nested["engine"]
    assert NNConfig.from_dict(nested).engine.guidance == 0
    assert NNConfig.from_dict({**nested, "engine": {"guidance": 8}}).engine.guidance == 8


def test_nn2_refuses_a_buffer_smaller_than_one_episode():
    # a full-length success holds more tuples than the cap, so nothing could ever be stored
    with pytest.raises(NNPolicyError, match="buffer_size 40 holds fewer tuples than one episode"):
        NN2("nnpolicy/SparseReacher-v0", NNConfig(buffer_size=40))
    assert NN2("nnpolicy/SparseReacher-v0", NNConfig(buffer_size=50)).buffer_units() == 0
    assert NN1("nnpolicy/SparseReacher-v0", NNConfig(buffer_size=1)).buffer_units() == 0


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_until_success_stores_each_episode_up_to_the_step_its_return_reaches_tau(cls):
    options = {"until_success": True, "train_episodes": 30, "eval_episodes": 5, "seed": 2}
    policy = cls("nnpolicy/SparseReacher-v0", NNConfig().with_options(**options)).learn(2)
    whole = cls(
        "nnpolicy/SparseReacher-v0", NNConfig().with_options(**{**options, "until_success": False})
    )
    whole.learn(1)
    b = policy.buffer
    assert b.episodes > 0
    for start, length in zip(b.starts, b.lengths, strict=True):
        returns = np.cumsum(b.rewards[start : start + length])
        assert returns[-1] >= 1.0 and (length == 1 or returns[-2] < 1.0)
    assert policy.buffer.steps < whole.buffer.steps * 2  # cut short: fewer tuples per episode


def test_until_success_needs_the_papers_success_rule():
    with pytest.raises(NNPolicyError, match="until_success cuts an episode"):
        NNConfig().with_options(until_success=True, success="info")
    with pytest.raises(NNPolicyError, match="until_success cuts an episode"):
        NNConfig().with_options(until_success=True, threshold_rule="top-k")
