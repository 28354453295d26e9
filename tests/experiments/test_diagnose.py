import numpy as np
import pytest

from nnpolicy.analysis.diagnostics import plot_diagnosis
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.diagnose import diagnose
from nnpolicy.policies import NN1, NN2, NNConfig

POINT = "nnpolicy/PointMass-v0"


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_the_diagnosis_runs_the_evaluation_episodes(cls, tmp_path):
    policy = cls(POINT, NNConfig(train_episodes=30, eval_episodes=0, seed=3)).learn(2)
    diagnosis = diagnose(policy, 40)
    summary = diagnosis.summary()
    assert summary["episodes"] == 40
    assert summary["success_rate"] == policy.evaluate(40).success_rate
    assert sum(diagnosis.dimension_share) == pytest.approx(1.0)
    assert sum(q["episodes"] for q in summary["success_by_key_distance_quartile"]) == 40
    for episode in diagnosis.episodes:
        if cls is NN1:
            # the first step's drift is the distance between the two initial observations
            assert episode.drift[0] == pytest.approx(episode.key_distance, abs=1e-5)
            assert np.isnan(episode.same_episode_share)
        else:
            assert episode.key_distance == pytest.approx(np.mean(episode.drift), rel=1e-5)
            assert 0.0 <= episode.same_episode_share <= 1.0
    assert plot_diagnosis(diagnosis, tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"


def test_an_empty_buffer_has_nothing_to_diagnose():
    with pytest.raises(NNPolicyError, match="empty"):
        diagnose(NN1(POINT, NNConfig(train_episodes=0, eval_episodes=0)), 10)


def test_success_is_judged_as_the_policy_judges_it():
    # PointMass's return is 1 on success, so a threshold of 5 would call every episode a failure
    config = NNConfig().with_options(
        train_episodes=30, eval_episodes=0, seed=3, success="info", threshold=5.0
    )
    policy = NN1(POINT, config).learn(2)
    summary = diagnose(policy, 40).summary()
    assert summary["success_rate"] == policy.evaluate(40).success_rate > 0
