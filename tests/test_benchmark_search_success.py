"""``benchmarks/search_success.py``: the same saved policy evaluated with each search, on as
many episodes as asked, and bad input refused in one line."""

import json

import pytest

from benchmark_script import run_script
from nnpolicy.experiments.run_folder import CHECKPOINT
from nnpolicy.policies import NN2, NNConfig
from nnpolicy.policies.options import Engine


def run(*args):
    return run_script("search_success.py", *args)


def test_each_search_is_evaluated_on_the_episodes_asked_for(tmp_path):
    config = NNConfig(seed=0, train_episodes=40, eval_episodes=4, engine=Engine(index="hnsw"))
    NN2("nnpolicy/SparseReacher-v0", config).learn(2).save(tmp_path / CHECKPOINT)
    ran = run(
        tmp_path,
        "--kinds",
        "exact",
        "--guidance",
        "8",
        "--guide-tolerance",
        "-1",
        "--guide-ef",
        "16",
        "--guide-gap",
        "2",
        "--episodes",
        "6",
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    row = out["runs"][0]
    guidance = {"k": 8, "tolerance": -1.0, "ef": 16, "gap": 2.0}
    assert out["episodes"] == 6 and out["guidance"] == guidance
    assert {kind: row[kind]["episodes"] for kind in ("own", "guided", "exact")} == {
        "own": 6,
        "guided": 6,
        "exact": 6,
    }
    assert row["own"]["index"]["backend"] == "hnsw" and row["exact"]["index"]["backend"] == "exact"
    assert out["summary"]["exact"]["minus_exact"][0] == 0.0


def test_without_own_only_the_others_are_evaluated_and_each_run_is_saved(tmp_path):
    config = NNConfig(seed=1, train_episodes=30, eval_episodes=3, engine=Engine(index="hnsw"))
    NN2("nnpolicy/SparseReacher-v0", config).learn(1).save(tmp_path / CHECKPOINT)
    saved = tmp_path / "saved.json"
    saved.write_text("older numbers")
    ran = run(tmp_path, "--kinds", "exact", "--guidance", "4", "--without-own", "--save", saved)
    assert ran.returncode == 0, ran.stderr
    assert "own" not in ran.stdout and "guided" in ran.stdout
    row = json.loads(saved.read_text())["runs"][0]
    assert set(row) == {"run", "keys", "keys_sha256", "guided", "exact"}
    assert [path.name for path in tmp_path.iterdir() if "partial" in path.name] == []


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--episodes", "0"], "--episodes"),
        (["--guide-ef", "-1"], "guide_ef"),
        (["--guide-ef", "16"], "guidance"),
        (["--guide-gap", "2"], "guide_gap"),
        (["--kinds", "hnsw"], "--kinds"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(tmp_path, args, named):
    (tmp_path / CHECKPOINT).mkdir()
    ran = run(tmp_path, *args)
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


def test_a_folder_without_a_checkpoint_is_named(tmp_path):
    ran = run(tmp_path / "nowhere")
    assert ran.returncode == 2 and "nowhere" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """Two small saved policies and exact search's numbers on them, as ``--save`` wrote them."""
    folders = []
    for seed in (2, 3):
        folder = tmp_path_factory.mktemp(f"run{seed}")
        config = NNConfig(
            seed=seed, train_episodes=30, eval_episodes=3, engine=Engine(index="hnsw")
        )
        NN2("nnpolicy/SparseReacher-v0", config).learn(1).save(folder / CHECKPOINT)
        folders.append(folder)
    saved = folders[0].parent / "exact.json"
    ran = run(*folders, "--kinds", "exact", "--without-own", "--episodes", "5", "--save", saved)
    assert ran.returncode == 0, ran.stderr
    return folders, saved


def test_exact_search_is_taken_from_an_earlier_file_once_checked(measured):
    folders, saved = measured
    ran = run(
        *folders,
        "--kinds",
        "exact",
        "--guidance",
        "4",
        "--without-own",
        "--episodes",
        "5",
        "--exact-from",
        saved,
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    earlier = json.loads(saved.read_text())["runs"]
    assert out["exact_from"] == str(saved)
    assert [row["exact"] for row in out["runs"]] == [row["exact"] for row in earlier]
    assert [row["keys_sha256"] for row in out["runs"]] == [row["keys_sha256"] for row in earlier]
    smallest = min(earlier, key=lambda row: row["keys"])
    assert out["exact_checked"]["run"] == smallest["run"]
    assert out["exact_checked"]["success_rate"] == smallest["exact"]["success_rate"]
    assert all(row["guided"]["episodes"] == 5 for row in out["runs"])


def rewrite(saved, tmp_path, change, which=0):
    numbers = json.loads(saved.read_text())
    change(numbers["runs"][which])
    other = tmp_path / "other.json"
    other.write_text(json.dumps(numbers))
    return other


@pytest.mark.parametrize(
    ("change", "episodes", "named"),
    [
        (lambda row: row["exact"].update(success_rate=0.123), "5", "evaluated exactly again"),
        (lambda row: row.update(keys=row["keys"] + 1), "5", "keys"),
        (lambda row: row.update(run="/elsewhere"), "5", "holds no exact search"),
        (lambda row: row["exact"].update(episodes="5"), "5", "not a number"),
        (lambda row: row.update(keys=True), "5", "not a number"),
        (lambda row: None, "6", "other than 6 episodes"),
    ],
)
def test_an_earlier_file_that_does_not_fit_is_refused_in_one_line(
    measured, tmp_path, change, episodes, named
):
    folders, saved = measured
    other = rewrite(saved, tmp_path, change)
    ran = run(
        folders[0],
        "--kinds",
        "exact",
        "--guidance",
        "4",
        "--episodes",
        episodes,
        "--exact-from",
        other,
    )
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1], ran.stderr
    assert "Traceback" not in ran.stderr


def test_other_keys_in_a_run_that_is_not_evaluated_again_are_refused(measured, tmp_path):
    folders, saved = measured
    rows = json.loads(saved.read_text())["runs"]
    checked = min(range(2), key=lambda i: rows[i]["keys"])
    other = rewrite(saved, tmp_path, lambda row: row.update(keys_sha256="0" * 64), 1 - checked)
    ran = run(*folders, "--kinds", "exact", "--episodes", "5", "--exact-from", other)
    assert ran.returncode == 2 and "keys_sha256" in ran.stderr.splitlines()[-1], ran.stderr


def test_remeasure_measures_exact_search_again_on_a_run_the_file_does_not_fit(measured, tmp_path):
    folders, saved = measured
    rows = json.loads(saved.read_text())["runs"]
    unfit = max(range(2), key=lambda i: rows[i]["keys"])
    other = rewrite(saved, tmp_path, lambda row: row.update(keys=row["keys"] + 1), unfit)
    ran = run(*folders, "--kinds", "exact", "--episodes", "5", "--exact-from", other)
    assert ran.returncode == 2 and "give --remeasure" in ran.stderr.splitlines()[-1]
    ran = run(
        *folders,
        "--kinds",
        "exact",
        "--without-own",
        "--episodes",
        "5",
        "--exact-from",
        other,
        "--remeasure",
        "--json",
    )
    assert ran.returncode == 0, ran.stderr
    assert "measuring it exactly again" in ran.stderr
    out = json.loads(ran.stdout)
    assert out["exact_measured_again"] == [rows[unfit]["run"]]
    assert out["exact_checked"]["run"] == rows[1 - unfit]["run"]
    # measured again on the same keys and episodes, exact search gives the file's numbers
    again = out["runs"][unfit]["exact"]
    assert (again["success_rate"], again["return_mean"]) == (
        rows[unfit]["exact"]["success_rate"],
        rows[unfit]["exact"]["return_mean"],
    )


def test_remeasure_needs_an_earlier_file(measured):
    folders, _ = measured
    ran = run(folders[0], "--remeasure")
    assert ran.returncode == 2 and "--exact-from" in ran.stderr.splitlines()[-1]


def test_a_checkpoint_that_does_not_load_is_refused_in_one_line_with_an_earlier_file(
    measured, tmp_path
):
    folders, saved = measured
    broken = tmp_path / "broken"
    (broken / CHECKPOINT).mkdir(parents=True)
    other = rewrite(saved, tmp_path, lambda row: row.update(run=str(broken)))
    ran = run(broken, "--kinds", "exact", "--exact-from", other, "--remeasure")
    assert ran.returncode == 2 and "policy.json" in ran.stderr.splitlines()[-1], ran.stderr
    assert "Traceback" not in ran.stderr


def test_a_checkpoint_that_does_not_load_is_refused_in_one_line(tmp_path):
    broken = tmp_path / "broken"
    (broken / CHECKPOINT).mkdir(parents=True)
    ran = run(broken, "--kinds", "exact", "--without-own")
    assert ran.returncode == 2 and "policy.json" in ran.stderr.splitlines()[-1], ran.stderr
    assert "Traceback" not in ran.stderr


def test_saving_over_the_file_read_is_refused(measured):
    folders, saved = measured
    before = saved.read_text()
    ran = run(folders[0], "--episodes", "5", "--exact-from", saved, "--save", saved)
    assert ran.returncode == 2 and "--save" in ran.stderr.splitlines()[-1]
    assert saved.read_text() == before


def test_an_earlier_file_that_is_not_json_is_refused_in_one_line(measured, tmp_path):
    folders, _ = measured
    (tmp_path / "bad.json").write_text("{not json")
    ran = run(folders[0], "--exact-from", tmp_path / "bad.json")
    assert ran.returncode == 2 and "bad.json is not an earlier" in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr


def test_a_policy_saved_with_its_own_guidance_is_evaluated_unguided_by_each_kind(tmp_path):
    engine = Engine(index="hnsw", guidance=8, guide_tolerance=100.0, guide_gap=2.5, guide_ef=24)
    config = NNConfig(seed=0, train_episodes=30, eval_episodes=3, engine=engine)
    NN2("nnpolicy/SparseReacher-v0", config).learn(1).save(tmp_path / CHECKPOINT)
    ran = run(tmp_path, "--kinds", "hnsw,exact", "--without-own", "--episodes", "3", "--json")
    assert ran.returncode == 0, ran.stderr
    row = json.loads(ran.stdout)["runs"][0]
    assert row["hnsw"]["episodes"] == row["exact"]["episodes"] == 3
