"""The report's numbers from hand-written run files: what each record must be, and in what order."""

import json

import numpy as np
import pytest

from nnpolicy.analysis.records import Sweep, best_final_policies, fig2, fig3, fig4, gather, table1
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.policies import METRIC_COLUMNS, NNConfig


def request(experiment, task, variant, seed, iterations=4, **fields):
    config = fields.pop("config", NNConfig(seed=seed))
    return RunRequest(
        name=f"{experiment}/{task}/{variant}/seed{seed}",
        experiment=experiment,
        task=task,
        variant=variant,
        seed=seed,
        env_id=f"nnpolicy/{task}-v0",
        policy=fields.pop("policy", variant.split("-")[0]),
        config=config,
        iterations=iterations,
        **fields,
    )


def write_run(root, req, success, returns=None, norms=None, buffer=3):
    """A run folder with only its metrics rows (as an exported sweep holds it)."""
    folder = root / "runs" / req.name
    folder.mkdir(parents=True)
    rows = []
    for i, rate in enumerate(success):
        row = dict.fromkeys(METRIC_COLUMNS, 0.0)
        row.update(
            iteration=i + 1,
            eval_success_rate=rate,
            eval_return_mean=returns[i] if returns else 0.0,
            action_norm_mean=norms[i] if norms else 0.5,
            buffer_episodes=buffer,
        )
        rows.append(json.dumps(row) + "\n")
    (folder / "metrics.jsonl").write_text("".join(rows))
    return folder


def test_fig2_final_success_and_iterations_to_a_level(tmp_path):
    nn1 = [request("fig2", "SparseReacher", "nn1", seed) for seed in range(3)]
    write_run(tmp_path, nn1[0], [0.2, 0.6, 0.8, 1.0])
    write_run(tmp_path, nn1[1], [0.4, 0.4, 0.9, 0.9])
    write_run(tmp_path, nn1[2], [0.9])  # unfinished: 1 of 4 iterations, left out
    result = fig2(Sweep(tmp_path, nn1))
    assert result.tasks == ["SparseReacher"]
    (curve,) = result.curves["SparseReacher"]
    assert curve.runs == 2
    assert np.allclose(curve.mean, [0.3, 0.5, 0.85, 0.95])
    assert curve.reached == {0.5: [2.0, 3.0], 0.9: [4.0, 3.0]}
    final, to50, to90 = result.records
    assert final.metric == "final_eval_success_rate" and final.seeds == 2
    assert final.mean == pytest.approx(np.mean([0.8, 2.2 / 3]))
    assert (final.paper_value, final.paper_note) == (0.96, "Table 1, 0% noise")
    assert (to50.metric, to50.mean, to50.setting) == (
        "median_iterations_to_50",
        2.5,
        "seeds reaching 50%: 2",
    )
    assert (to90.metric, to90.mean, to90.seeds) == ("median_iterations_to_90", 3.5, 2)


def test_iterations_to_a_level_are_the_median_the_report_prints(tmp_path):
    runs = [request("fig2", "SparseReacher", "nn1", seed) for seed in range(3)]
    for run, iteration in zip(runs, [1, 2, 6], strict=True):  # first reaching 90%
        write_run(tmp_path, run, [0.5] * (iteration - 1) + [0.95] * (7 - iteration))
    records = {r.metric: r for r in fig2(Sweep(tmp_path, runs)).records}
    to90 = records["median_iterations_to_90"]
    assert (to90.mean, to90.seeds) == (2.0, 3)  # the mean would be 3.0
    assert to90.ci_low <= 2.0 <= to90.ci_high


def test_fig2_tasks_in_the_paper_order_and_levels_never_reached(tmp_path):
    requests = [
        request("fig2", "SparseMountainCar", "nn1", 0),
        request("fig2", "SparseReacher", "nn2", 0),
        request("fig2", "SparseReacher", "nn1", 0),
    ]
    for req in requests:
        write_run(tmp_path, req, [0.0, 0.1, 0.2, 0.3])
    result = fig2(Sweep(tmp_path, requests))
    assert result.tasks == ["SparseReacher", "SparseMountainCar"]
    assert [c.variant for c in result.curves["SparseReacher"]] == ["nn1", "nn2"]
    assert [r.metric for r in result.records] == ["final_eval_success_rate"] * 3  # none reached
    assert fig2(Sweep(tmp_path, [])) is None


def test_fig3_norms_of_the_nn_policies_and_ppo(tmp_path):
    nn = request("fig2", "SparseReacher", "nn1", 0)
    write_run(tmp_path, nn, [1.0] * 4, norms=[0.9, 0.3, 0.4, 0.5])
    ppo = request("fig3", "Reacher", "ppo-penalty", 0, policy="ppo", ppo_steps=256)
    sparse = request("fig3", "Reacher", "ppo-sparse", 0, policy="ppo", ppo_steps=256)
    for req, result in (
        (ppo, {"action_norm_mean": 0.8, "return_mean": -7.5}),
        (sparse, {"success_rate": 0.25}),
    ):
        folder = tmp_path / "runs" / req.name
        folder.mkdir(parents=True)
        (folder / "result.json").write_text(json.dumps({**result, "steps": 256}))
    (tmp_path / "exploration_returns.json").write_text(json.dumps({"DenseReacher": [-40, -44]}))
    gathered = fig3(Sweep(tmp_path, [nn, ppo, sparse]))
    assert gathered.tasks == ["Reacher"]
    assert gathered.norms["Reacher"]["NN1"].mean == pytest.approx(0.4)
    assert gathered.norms["Reacher"]["PPO, penalty"].setting == "256 steps"
    assert gathered.sparse_success["Reacher"].mean == 0.25
    assert gathered.returns["Reacher"]["PPO, penalty"].mean == -7.5
    assert gathered.returns["Reacher"]["random"].mean == -42.0
    assert [(r.variant, r.metric) for r in gathered.records] == [
        ("nn1", "action_norm_mean"),
        ("ppo-penalty", "action_norm_mean"),
        ("ppo-penalty", "dense_return"),
        ("ppo-sparse", "success_rate"),
        ("uniform random", "dense_return"),
    ]
    assert fig3(Sweep(tmp_path, [nn])) is None  # no Fig. 3 run in the plan


def test_fig4_points_by_tau_and_the_best_beside_the_paper(tmp_path):
    requests = [
        request("fig4", "DenseHalfCheetah", f"tau{tau:g}", 0, config=NNConfig(threshold=tau))
        for tau in (-100.0, -300.0)
    ]
    write_run(tmp_path, requests[0], [0.0] * 4, returns=[0, 10, 20, 30], buffer=7)
    write_run(tmp_path, requests[1], [0.0] * 4, returns=[0, -10, -20, -30], buffer=40)
    result = fig4(Sweep(tmp_path, requests))
    (curve,) = result.curves
    assert [p.tau for p in curve.points] == [-300.0, -100.0]
    assert [p.buffer_episodes for p in curve.points] == [40.0, 7.0]
    assert curve.best is curve.points[1].record and curve.best.mean == 20.0
    assert [r.setting for r in result.records] == ["tau=-100", "tau=-300", "best tau"]
    assert result.records[-1].paper_value == 450.0


def test_table1_from_the_sticky_files(tmp_path):
    levels = (0.0, 0.05, 0.25, 0.5)
    requests = [request("fig2", "SparseReacher", "nn2", s, sticky=levels) for s in (0, 1)]
    for seed, req in enumerate(requests):
        folder = write_run(tmp_path, req, [1.0] * 4)
        rates = [{"sticky": p, "success_rate": 1.0 - p - 0.1 * seed} for p in levels]
        (folder / "sticky.json").write_text(json.dumps(rates))
    result = table1(Sweep(tmp_path, requests))
    ((variant, cells),) = result.rows
    assert variant == "nn2" and [c.setting for c in cells] == [f"sticky={p:g}" for p in levels]
    assert cells[2].mean == pytest.approx(0.7) and cells[2].paper_value is not None
    assert table1(Sweep(tmp_path, [])) is None


def test_the_summary_order_and_the_policies_to_film(tmp_path):
    requests = [
        request("fig2", "SparseReacher", "nn1", 0),
        request("fig2", "SparseReacher", "nn2", 0),
        request("fig2", "SparseReacher", "nn2", 1),
    ]
    write_run(tmp_path, requests[0], [0.1, 0.2, 0.3, 0.4])
    write_run(tmp_path, requests[1], [0.5, 0.6, 0.7, 0.8])
    write_run(tmp_path, requests[2], [1.0] * 4)  # seed 1 is never filmed
    sweep = Sweep(tmp_path, requests)
    gathered = gather(sweep)
    assert gathered.fig3 is None and gathered.fig4 is None and gathered.table1 is None
    assert gathered.records == gathered.fig2.records
    assert best_final_policies(sweep) == [requests[1]]


def test_run_clocks_sum_the_finished_runs_own_time_per_setting(tmp_path):
    from nnpolicy.analysis.records import run_clocks

    runs = [request("fig2", "SparseReacher", "nn1", seed) for seed in range(3)]
    for req, rows in zip(runs, (4, 4, 2), strict=True):
        folder = write_run(tmp_path, req, [0.5] * rows)
        lines = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
        for line in lines:
            line["wall_time_s"] = 30.0
        (folder / "metrics.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    ppo = request("fig3", "Reacher", "ppo-penalty", 0, policy="ppo", ppo_steps=10)
    (tmp_path / "runs" / ppo.name).mkdir(parents=True)
    (tmp_path / "runs" / ppo.name / "result.json").write_text(json.dumps({"wall_time_s": 90.0}))
    clocks = run_clocks(Sweep(tmp_path, [*runs, ppo]))
    # the unfinished third run (2 of 4 iterations) is left out
    assert clocks == {
        ("fig2", "SparseReacher", "nn1"): 240.0,
        ("fig3", "Reacher", "ppo-penalty"): 90.0,
    }
