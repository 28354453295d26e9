import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nnpolicy.cli import main
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.backends import is_done
from nnpolicy.experiments.paper_runs import FIG2_TASKS, FULL, QUICK, paper_suite
from nnpolicy.experiments.run_folder import read_metrics, without_clocks
from nnpolicy.reproduction import reproduce

sys.path.insert(0, str(Path(__file__).parent))
from tiny import SCRIPT, TINY  # noqa: E402

NO_FIG4 = ("fig2", "fig3", "table1")  # Fig. 4's full thresholds are measured by the sweep
EVERY = dataclasses.replace(
    TINY,
    train_episodes=2,
    eval_episodes=2,
    sticky_episodes=2,
    # Fig. 3 and Fig. 4 on the tasks whose episodes are short: Reacher's PPO runs take the
    # three settings (penalty, no penalty, sparse) and Cart Pole's the one of rllab's Box2D
    # tasks; Half-Cheetah's would go the same way at twenty times Reacher's episode length
    ppo_steps={"Reacher": 256, "CartpoleSwingup": 256},
    taus={"DenseReacher": (-40.0, -30.0)},
    fig4_iterations={"DenseReacher": 2},
)
"""The whole paper sweep at the smallest scale that still writes every figure and table."""


@pytest.fixture(scope="module")
def table1_sweep(tmp_path_factory):
    """Table 1's sweep at the tiny scale (Sparse Reacher's four runs), made once for the tests
    that read it; a test that changes a sweep works on a copy."""
    out = tmp_path_factory.mktemp("table1") / "sweep"
    reproduce(out, scale=TINY, only=("table1",), workers=1, frames=False)
    return out


def metrics_without_time(folder):
    return without_clocks(read_metrics(folder))


def test_the_suites_hold_every_experiment_at_five_seeds():
    names = [r.name for r in paper_suite(FULL, only=NO_FIG4)]
    assert len(names) == len(set(names))
    variants = {
        (r.task, r.variant) for r in paper_suite(FULL, only=NO_FIG4) if r.experiment == "fig2"
    }
    assert ("SparseCartpoleSwingup", "nn2-repeat4") in variants
    assert ("SparseHalfCheetah", "nn2-capped") in variants
    assert {r.seed for r in paper_suite(FULL, only=NO_FIG4)} == set(range(5))
    quick = dataclasses.replace(QUICK, taus={"DenseReacher": (-40.0,), "DenseHalfCheetah": (0.0,)})
    assert {r.experiment for r in paper_suite(quick)} == {"fig2", "fig3", "fig4"}
    with pytest.raises(NNPolicyError, match="placed on measured returns"):
        paper_suite(QUICK)
    # Table 1 rides on the Reacher runs
    assert any(r.sticky for r in paper_suite(QUICK, only=NO_FIG4))
    with pytest.raises(NNPolicyError, match="unknown experiments"):
        paper_suite(QUICK, only=("fig9",))


def test_the_tiny_suite_produces_every_figure_and_table(tmp_path):
    """Every experiment of the paper, through a pool of two workers, to the report and its
    export. The report films nothing here (filming a 1,000-step Half-Cheetah episode costs
    more than the sweep): the runs it would film are checked below, and filming itself is
    checked on Table 1's sweep (test_a_sweep_on_an_exported_folder_runs_only_what_is_missing)
    and in tests/experiments/test_filming.py."""
    pytest.importorskip("stable_baselines3")
    from nnpolicy.analysis.records import Sweep, best_final_policies
    from nnpolicy.experiments.backends import read_plan

    report = reproduce(tmp_path, scale=EVERY, workers=2, frames=False)
    text = report.read_text()
    for heading in ("## Fig. 2", "## Fig. 3", "## Fig. 4", "## Table 1"):
        assert heading in text
    for figure in ("fig2_success.png", "fig3_action_norms.png", "fig4_threshold.png"):
        assert (tmp_path / "figures" / figure).read_bytes()[:4] == b"\x89PNG"
    # the report would film one finished seed-0 run of each of the paper's five tasks
    filmed = best_final_policies(Sweep(tmp_path, read_plan(tmp_path / "plan.json")))
    assert [r.task for r in filmed] == list(FIG2_TASKS)
    assert {(r.experiment, r.seed) for r in filmed} == {("fig2", 0)}
    records = json.loads((tmp_path / "summary.json").read_text())
    assert {r["experiment"] for r in records} == {"fig2", "fig3", "fig4", "table1", "fig2-across"}
    assert "## Fig. 2 across the tasks" in text
    assert (tmp_path / "figures" / "fig2_across_tasks.png").read_bytes()[:4] == b"\x89PNG"
    across = {r["metric"] for r in records if r["experiment"] == "fig2-across"}
    assert across == {"iqm_final_success", "probability_of_improvement", "iqm_success"}
    # the numbers come from the runs' metrics files
    record = next(
        r
        for r in records
        if r["experiment"] == "fig2"
        and r["task"] == "SparseDoublePendulum"
        and r["variant"] == "nn2"
        and r["metric"] == "final_eval_success_rate"
    )
    finals = [
        np.mean(
            [
                row["eval_success_rate"]
                for row in read_metrics(
                    tmp_path / "runs" / f"fig2/SparseDoublePendulum/nn2/seed{seed}"
                )[-3:]
            ]
        )
        for seed in (0, 1)
    ]
    assert record["mean"] == pytest.approx(np.mean(finals))
    assert record["paper_value"] == 0.9 and record["seeds"] == 2
    table1 = [r for r in records if r["experiment"] == "table1"]
    assert {r["setting"] for r in table1} == {
        "sticky=0",
        "sticky=0.05",
        "sticky=0.25",
        "sticky=0.5",
    }
    # the exported plain results (no checkpoints) rebuild the same numbers
    exported = tmp_path.parent / "exported"
    assert main(["report", str(tmp_path), "--export", str(exported)]) == 0
    assert not list(exported.rglob("*.npz"))
    assert json.loads((exported / "summary.json").read_text()) == records
    assert sorted(p.name for p in (exported / "figures").iterdir()) == sorted(
        p.name for p in (tmp_path / "figures").iterdir()
    )


def test_ray_and_local_backends_give_identical_metrics(tmp_path, table1_sweep):
    pytest.importorskip("ray")
    local, remote = table1_sweep, tmp_path / "ray"
    reproduce(remote, scale=TINY, only=("table1",), workers=2, backend="ray", frames=False)
    requests = paper_suite(TINY, only=("table1",))
    assert len(requests) == 4
    for request in requests:
        assert metrics_without_time(local / "runs" / request.name) == metrics_without_time(
            remote / "runs" / request.name
        )
        assert (local / "runs" / request.name / "sticky.json").read_text() == (
            remote / "runs" / request.name / "sticky.json"
        ).read_text()


def test_a_killed_sweep_finishes_only_the_missing_runs(tmp_path, table1_sweep):
    out = tmp_path / "sweep"
    script = SCRIPT.format(here=str(Path(__file__).parent))
    requests = paper_suite(TINY, only=("table1",))
    process = subprocess.Popen([sys.executable, "-c", script, str(out)], start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = [r for r in requests if is_done(r, out / "runs" / r.name)]
        if done:
            break
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    done = [r for r in requests if is_done(r, out / "runs" / r.name)]
    assert 1 <= len(done) < len(requests)
    stamps = {r.name: (out / "runs" / r.name / "metrics.jsonl").stat().st_mtime_ns for r in done}
    reproduce(out, scale=TINY, only=("table1",), workers=1, frames=False)
    assert all(is_done(r, out / "runs" / r.name) for r in requests)
    for name, stamp in stamps.items():
        assert (out / "runs" / name / "metrics.jsonl").stat().st_mtime_ns == stamp
    for request in requests:  # the same numbers as a sweep that was never stopped
        assert metrics_without_time(out / "runs" / request.name) == metrics_without_time(
            table1_sweep / "runs" / request.name
        )


def test_a_folder_of_another_sweep_is_refused(tmp_path, table1_sweep):
    sweep = tmp_path / "sweep"
    shutil.copytree(table1_sweep, sweep)
    other = TINY.__class__(**{**TINY.__dict__, "train_episodes": 5})
    with pytest.raises(NNPolicyError, match="other settings"):
        reproduce(sweep, scale=other, only=("table1",), workers=1, frames=False)
    assert (sweep / "plan.json").read_text() == (table1_sweep / "plan.json").read_text()


def test_fig4_thresholds_are_placed_on_the_measured_exploring_returns(tmp_path):
    from nnpolicy.experiments.backends import read_plan
    from nnpolicy.experiments.thresholds import (
        RETURNS_FILE,
        exploration_returns,
        place_thresholds,
    )

    scale = dataclasses.replace(
        TINY,
        taus={},
        fig4_iterations={"DenseReacher": 1},
        tau_quantiles=(0.25, 0.75),
        tau_episodes=12,
    )
    reproduce(tmp_path, scale=scale, only=("fig4",), workers=1, frames=False)
    returns = json.loads((tmp_path / RETURNS_FILE).read_text())["DenseReacher"]
    # uniform random episodes, the evaluation episodes of seed 0 with an empty buffer
    assert returns == exploration_returns("nnpolicy/DenseReacher-v0", 12).tolist()
    taus = sorted({r.config.threshold for r in read_plan(tmp_path / "plan.json")})
    assert tuple(taus) == place_thresholds(returns, (0.25, 0.75))
    assert np.mean(np.array(returns) >= taus[0]) >= 0.75  # each tau admits exploring episodes
    text = (tmp_path / "report.md").read_text()
    assert "exploring episodes reaching tau" in text and "12 episodes" in text
    # the same folder again: the returns are read back, the plan is the same sweep
    reproduce(tmp_path, scale=scale, only=("fig4",), workers=1, frames=False)
    assert sorted({r.config.threshold for r in read_plan(tmp_path / "plan.json")}) == taus


def test_thresholds_are_rounded_and_distinct():
    from nnpolicy.experiments.thresholds import place_thresholds

    assert place_thresholds([-41.234, -20.0, -20.0, -5.5555], (0.0, 0.5, 0.6, 1.0)) == (
        -41.2,
        -20.0,
        -5.56,
    )


def test_the_full_sweep_trains_ppo_on_all_five_tasks_and_sets_iterations_per_variant():
    requests = paper_suite(FULL, only=NO_FIG4)
    ppo = {(r.task, r.variant) for r in requests if r.policy == "ppo"}
    assert {task for task, _ in ppo} == {
        "Reacher",
        "HalfCheetah",
        "CartpoleSwingup",
        "DoublePendulum",
        "MountainCar",
    }
    assert ("CartpoleSwingup", "ppo-no-penalty") in ppo
    assert ("CartpoleSwingup", "ppo-penalty") not in ppo  # rllab's dense reward has no penalty
    assert {r.seed for r in requests if r.policy == "ppo"} == {0, 1, 2}
    by_name = {r.name: r for r in requests}
    assert by_name["fig2/SparseHalfCheetah/nn1/seed0"].iterations == 40
    assert by_name["fig2/SparseHalfCheetah/nn2/seed0"].iterations == 25
    assert by_name["fig2/SparseHalfCheetah/nn2-capped/seed0"].iterations == 20


def test_a_scale_with_an_unknown_task_or_quantile_is_refused():
    with pytest.raises(NNPolicyError, match="unknown task"):
        dataclasses.replace(QUICK, ppo_steps={"Cheetah": 10})
    with pytest.raises(NNPolicyError, match="unknown task"):
        dataclasses.replace(QUICK, iterations={**QUICK.iterations, "Reacher/nn1": 3})
    with pytest.raises(NNPolicyError, match="tau_quantiles"):
        dataclasses.replace(QUICK, tau_quantiles=(1.5,))


def test_a_damaged_exploration_returns_file_is_named_not_used(tmp_path):
    from nnpolicy.experiments.thresholds import RETURNS_FILE, measured_returns

    (tmp_path / RETURNS_FILE).write_text('{"DenseReacher": [')
    with pytest.raises(NNPolicyError, match=RETURNS_FILE):
        measured_returns(tmp_path, ["DenseReacher"], 4)
    (tmp_path / RETURNS_FILE).write_text('{"DenseReacher": "many"}')
    with pytest.raises(NNPolicyError, match="list of returns"):
        measured_returns(tmp_path, ["DenseReacher"], 4)
    assert (tmp_path / RETURNS_FILE).read_text() == '{"DenseReacher": "many"}'  # left as found


def test_a_sweep_on_an_exported_folder_runs_only_what_is_missing_or_named(tmp_path, table1_sweep):
    sweep, exported, again = tmp_path / "sweep", tmp_path / "exported", tmp_path / "again"
    shutil.copytree(table1_sweep, sweep)
    stamps = {path: path.stat().st_mtime_ns for path in sweep.rglob("metrics.jsonl")}
    report = reproduce(sweep, scale=TINY, only=("table1",), workers=1)  # films the best policy
    assert {path: path.stat().st_mtime_ns for path in sweep.rglob("metrics.jsonl")} == stamps
    assert "## The final policies at work" in report.read_text()
    strip = sweep / "figures" / "frames_SparseReacher.png"
    assert strip.read_bytes()[:4] == b"\x89PNG"
    assert main(["report", str(sweep), "--export", str(exported)]) == 0
    assert (exported / "figures" / strip.name).read_bytes() == strip.read_bytes()
    shutil.copytree(exported, again)
    stamps = {path: path.stat().st_mtime_ns for path in again.rglob("metrics.jsonl")}
    # finished exported runs (no checkpoints) are kept, and their strip with them
    report = reproduce(again, scale=TINY, only=("table1",), workers=1)
    assert {path: path.stat().st_mtime_ns for path in again.rglob("metrics.jsonl")} == stamps
    assert (again / "summary.json").read_text() == (exported / "summary.json").read_text()
    assert "frames_SparseReacher.png" in report.read_text()
    # a named run is run again; the others are left as they are
    name = "fig2/SparseReacher/nn2/seed1"
    shutil.rmtree(again / "runs" / name)
    command = "nnpolicy reproduce --runs */nn2/seed1"

    def run_named():
        reproduce(
            again,
            scale=TINY,
            only=("table1",),
            workers=1,
            frames=False,
            runs=("*/nn2/seed1",),
            command=command,
        )

    run_named()
    rerun, first = again / "runs" / name, sweep / "runs" / name
    assert metrics_without_time(rerun) == metrics_without_time(first)
    assert (again / "runs" / name / "checkpoint").is_dir()
    recorded = json.loads((again / "sweep.json").read_text())["command"]
    assert recorded == f"nnpolicy reproduce && {command}"  # the whole history
    run_named()
    assert json.loads((again / "sweep.json").read_text())["command"] == recorded  # once
    assert all(
        path.stat().st_mtime_ns == stamp for path, stamp in stamps.items() if name not in str(path)
    )
    # runs of other settings that --runs leaves out are refused, even with --force: kept
    other = dataclasses.replace(TINY, train_episodes=5)
    with pytest.raises(NNPolicyError, match="that --runs does not name"):
        reproduce(again, scale=other, only=("table1",), workers=1, runs=(name,), force=True)
    assert metrics_without_time(again / "runs" / name) == metrics_without_time(first)
    with pytest.raises(NNPolicyError, match="matches no run"):
        reproduce(again, scale=TINY, only=("table1",), workers=1, runs=("fig2/Nothing*",))


def test_half_cheetah_nn2_searches_the_graph_and_the_other_runs_as_before():
    requests = paper_suite(FULL, only=NO_FIG4)
    graph = {r.name for r in requests if r.config.engine.index == "hnsw"}
    assert graph == {
        f"fig2/SparseHalfCheetah/{variant}/seed{seed}"
        for variant in ("nn2", "nn2-capped")
        for seed in range(5)
    }
    assert all(r.config.engine.index == "auto" for r in requests if r.name not in graph)
