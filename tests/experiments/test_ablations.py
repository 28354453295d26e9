import json
from pathlib import Path

import numpy as np
import pytest

from nnpolicy.analysis.ablation_report import (
    export_study,
    rebuild_study,
    write_study_report,
)
from nnpolicy.analysis.stats import flatness
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.ablations import FULL_STUDY, Ablation, Study, run_study, study_requests
from nnpolicy.experiments.run_folder import read_metrics, read_spec
from nnpolicy.policies import NNConfig
from nnpolicy.watching import diagnose_study_runs


def test_flatness_compares_the_last_window_with_the_one_before():
    assert flatness([0.0] * 5 + [0.5] * 5) == pytest.approx(0.5)
    assert flatness([0.25] * 10) == pytest.approx(0.0)
    assert np.isnan(flatness([1.0] * 9))


def test_every_ablation_of_the_full_study_has_a_default_on_the_same_seeds():
    requests = study_requests(FULL_STUDY)
    groups = {(r.task, r.policy) for r in requests}
    for task, policy in groups:
        variants = {r.variant for r in requests if (r.task, r.policy) == (task, policy)}
        assert f"{policy}/default" in variants
    assert {r.seed for r in requests} == set(range(5))
    assert len({r.name for r in requests}) == len(requests)


def test_a_small_study_end_to_end(tmp_path):
    study = Study(
        seeds=2,
        iterations={("PointMass", "nn1"): 3},
        ablations=(
            Ablation("PointMass", "nn1", "default", "the defaults", iterations=4),
            Ablation("PointMass", "nn1", "gaussian", "Gaussian noise", {"noise": "gaussian"}),
            Ablation("PointMass", "nn1", "dt1", "OU with dt 1", {"ou_dt": 1.0}, iterations=5),
        ),
        train_episodes=30,
        eval_episodes=10,
    )
    with pytest.raises(NNPolicyError, match="no finished default run"):
        write_study_report(tmp_path, study, "test")
    requests = run_study(tmp_path, study, workers=1)
    assert len(requests) == 6
    # a plan written in the flat form before a setting existed still matches: the setting
    # reads as its default
    plan = json.loads((tmp_path / "plan.json").read_text())
    for record in plan:
        record["config"] = NNConfig.from_dict(record["config"]).flat()
        del record["config"]["key_scale"]
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    assert run_study(tmp_path, study, workers=1) == requests
    assert [p.name for p in diagnose_study_runs(tmp_path, study)] == ["diagnosis_PointMass_nn1.png"]
    report = write_study_report(tmp_path, study, "nnpolicy ablate --test").read_text()
    assert "**Diagnosis** of the default run of seed 0" in report
    assert "The default ran on to iteration 4" in report
    assert "Some variants ran on (dt1 to iteration 5)" in report
    assert "| gaussian | Gaussian noise |" in report
    assert (tmp_path / "figures" / "ablation_PointMass_nn1.png").is_file()
    exported = export_study(tmp_path, tmp_path / "exported", study, "cmd")
    assert not list((tmp_path / "exported").rglob("checkpoint"))
    before = exported.read_bytes()
    assert "**Diagnosis**" in before.decode()
    assert rebuild_study(tmp_path / "exported", study, "cmd").read_bytes() == before
    final = np.mean(
        [r["eval_success_rate"] for r in read_metrics(tmp_path / "runs" / requests[0].name)[-3:]]
    )
    assert 0.0 <= final <= 1.0


COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "results" / "ablations"


@pytest.mark.skipif(not (COMMITTED / "plan.json").is_file(), reason="no committed study")
def test_the_committed_study_rebuilds_byte_for_byte(tmp_path):
    import shutil

    copy = tmp_path / "ablations"
    shutil.copytree(COMMITTED, copy)
    before = (copy / "ablations.md").read_bytes()
    rebuild_study(copy, FULL_STUDY, "a command that is not recorded")
    assert (copy / "ablations.md").read_bytes() == before


@pytest.mark.parametrize("index", ["exact", "ivf"])
def test_a_search_check_evaluates_the_final_policy_with_both_searches(tmp_path, index):
    from nnpolicy.experiments.backends import SEARCH_FILE, execute, is_done
    from nnpolicy.experiments.paper_runs import RunRequest
    from nnpolicy.experiments.run_folder import CHECKPOINT
    from nnpolicy.policies import NNConfig, NNPolicy

    config = NNConfig().with_options(train_episodes=20, eval_episodes=12, seed=0, index=index)
    request = RunRequest(
        name="run",
        experiment="ablation",
        task="SparseReacher",
        variant="nn2/default",
        seed=0,
        env_id="nnpolicy/SparseReacher-v0",
        policy="nn2",
        config=config,
        iterations=2,
        search_check=True,
    )
    folder = tmp_path / "run"
    execute(request, str(folder))
    assert is_done(request, folder)
    check = json.loads((folder / SEARCH_FILE).read_text())
    policy = NNPolicy.load(folder / CHECKPOINT)
    assert check["keys"] == len(policy.index) > 0
    assert check["episodes"] == 12
    assert check["approximate"]["success_rate"] == policy.evaluate(12).success_rate
    if index == "exact":  # the same search twice: the same episodes, the same outcome
        assert check["exact"] == check["approximate"]
    (folder / SEARCH_FILE).unlink()
    assert not is_done(request, folder)  # a missing check is work left to do


def test_the_studys_graph_runs_have_the_reproductions_half_cheetah_settings_but_the_search():
    """The study's graph runs, saved before NN-2 was guided on the graph by default, searched it
    at every step; the reproduction's runs take the default. All else is the same settings and
    seeds.
    """
    paper = COMMITTED.parent / "paper" / "runs" / "fig2" / "SparseHalfCheetah" / "nn2"
    for seed in range(3):
        ours = COMMITTED / "runs" / f"ablation/SparseHalfCheetah/nn2/hnsw/seed{seed}"
        theirs = paper / f"seed{seed}"
        assert "guidance" not in json.loads((ours / "config.json").read_text())["config"]
        saved = json.loads((theirs / "config.json").read_text())["config"]
        assert (saved["engine"]["index"], saved["engine"]["guidance"]) == ("hnsw", None)
        study, reproduction = read_spec(ours), read_spec(theirs)
        assert study.config.with_options(guidance=0) == reproduction.config.with_options(guidance=0)
        assert (study.env_id, study.policy, study.iterations) == (
            reproduction.env_id,
            reproduction.policy,
            reproduction.iterations,
        )
