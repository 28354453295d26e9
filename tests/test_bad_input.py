"""Bad input, table-driven: each case exits 2 (or raises nnpolicy's error) in one line, with no
traceback, and leaves every file that was there before exactly as it was."""

import hashlib
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from nnpolicy.cli import main
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.paper_runs import Scale
from nnpolicy.experiments.run_folder import RunSpec, open_run, train
from nnpolicy.files import LOCK_FILE
from nnpolicy.index import make_index
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy

POINT = "nnpolicy/PointMass-v0"
TRAIN = ["train", "--env", POINT, "--train-episodes", "4", "--eval-episodes", "2"]
TRAIN_NEW = [*TRAIN, "--out", "new"]


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A folder with a finished run, a user's folder, a file, a dangling link and a sweep."""
    root = tmp_path_factory.mktemp("template")
    config = NNConfig(train_episodes=20, eval_episodes=4, seed=1)
    train(root / "run", RunSpec(POINT, "nn2", config, 1, {}))
    (root / "userdir").mkdir()
    (root / "userdir" / "notes.txt").write_text("my notes\n")
    (root / "afile").write_text("not a folder\n")
    os.symlink(root / "nowhere", root / "dangling")
    sweep = root / "sweep-empty"
    sweep.mkdir()
    (sweep / "plan.json").write_text(
        json.dumps(
            [
                {
                    "name": "r",
                    "experiment": "fig2",
                    "task": "SparseReacher",
                    "variant": "nn1",
                    "seed": 0,
                    "env_id": POINT,
                    "policy": "nn1",
                    "iterations": 1,
                    "ppo_steps": 0,
                    "sticky": [],
                    "env_kwargs": {},
                    "config": config.to_dict(),
                }
            ]
        )
    )
    (sweep / "report.md").write_text("an earlier report\n")
    for name, text in {
        "notjson.json": "{oops",
        "list.json": "[1]",
        "unknown.json": '{"seeds": 1, "bogus": 2}',
        "seeds0.json": '{"seeds": 0}',
        "seedsa.json": '{"seeds": "a"}',
        "negiter.json": json.dumps(
            {
                "iterations": {
                    t: -1
                    for t in (
                        "SparseReacher",
                        "SparseHalfCheetah",
                        "SparseCartpoleSwingup",
                        "SparseDoublePendulum",
                        "SparseMountainCar",
                    )
                }
            }
        ),
        "taus.json": '{"taus": {"DenseReacher": "x"}}',
        "tausnan.json": '{"taus": {"DenseReacher": [NaN]}}',
        "tauslist.json": '{"taus": [-40, -30]}',
        "tausobject.json": '{"taus": {"DenseReacher": {"low": -40}}}',
        "tausunknown.json": '{"taus": {"SparseReacher": [1]}}',
        "ppostepsnumber.json": '{"ppo_steps": 4096}',
        "fig4list.json": '{"fig4_iterations": ["DenseReacher"]}',
        "fig4unknown.json": '{"fig4_iterations": {"Reacher": 4}}',
        "iterationslist.json": '{"iterations": [6, 3]}',
        "quantilesnumber.json": '{"tau_quantiles": 0.5}',
    }.items():
        (root / name).write_text(text)
    return root


def edit_json(relative, change):
    def prepare(root):
        path = root / relative
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))

    return prepare


def write(relative, text):
    def prepare(root):
        (root / relative).write_text(text)

    return prepare


def buffer_path(root):
    meta = json.loads((root / "run/checkpoint/policy.json").read_text())
    return root / "run/checkpoint" / meta["buffer_file"]


def set_field(name, value):
    def change(data):
        data[name] = value

    return change


def set_config(name, value):
    def change(data):
        data["config"][name] = value

    return change


def drop(name):
    def change(data):
        del data[name]

    return change


META = "run/checkpoint/policy.json"
RESUME = [*TRAIN, "--iterations", "2", "--out", "run", "--resume"]
VIDEO = ["video", "run", "--out", "x.gif"]

CLI_CASES = [
    # where a run may go
    ("out empty", [*TRAIN, "--out", ""], None, "--out is empty"),
    ("out cwd", [*TRAIN, "--out", "."], None, "current folder"),
    ("out above cwd", [*TRAIN, "--out", ".."], None, "current folder"),
    ("out is a file", [*TRAIN, "--out", "afile"], None, "is a file"),
    ("out under a file", [*TRAIN, "--out", "afile/run"], None, "is a file"),
    ("out dangling link", [*TRAIN, "--out", "dangling"], None, "link to nothing"),
    ("out under dangling link", [*TRAIN, "--out", "dangling/run"], None, "link to nothing"),
    ("out holds user files", [*TRAIN, "--out", "userdir"], None, "--force"),
    ("force on user files", [*TRAIN, "--out", "userdir", "--force"], None, "not one"),
    ("resume user files", [*TRAIN, "--out", "userdir", "--resume"], None, "no run to resume"),
    ("out holds a run", [*TRAIN, "--out", "run"], None, "already holds files"),
    # environments
    ("discrete actions", ["train", "--env", "CartPole-v1", "--out", "new"], None, "Discrete"),
    ("unknown env", ["train", "--env", "nnpolicy/Nope-v0", "--out", "new"], None, "cannot make"),
    (
        "frame_skip 0",
        [
            "train",
            "--env",
            "nnpolicy/SparseReacher-v0",
            "--env-kwargs",
            '{"frame_skip": 0}',
            "--out",
            "new",
        ],
        None,
        "cannot make",
    ),
    ("env kwargs list", [*TRAIN_NEW, "--env-kwargs", "[1]"], None, "JSON object"),
    ("env kwargs broken", [*TRAIN_NEW, "--env-kwargs", "{bad"], None, "JSON object"),
    ("env kwargs unknown", [*TRAIN_NEW, "--env-kwargs", '{"nope": 1}'], None, "cannot make"),
    # numbers
    ("sigma nan", [*TRAIN_NEW, "--noise-sigma", "nan"], None, "noise_sigma must be a finite"),
    ("sigma inf", [*TRAIN_NEW, "--noise-sigma", "inf"], None, "noise_sigma must be a finite"),
    ("sigma negative", [*TRAIN_NEW, "--noise-sigma", "-1"], None, "noise_sigma must be >= 0"),
    ("threshold nan", [*TRAIN_NEW, "--threshold", "nan"], None, "threshold must be a finite"),
    ("ou dt zero", [*TRAIN_NEW, "--ou-dt", "0"], None, "ou_dt must be > 0"),
    ("ou theta inf", [*TRAIN_NEW, "--ou-theta", "inf"], None, "ou_theta must be a finite"),
    ("iterations 1e30", [*TRAIN_NEW, "--iterations", "1e30"], None, "invalid int value"),
    ("iterations negative", [*TRAIN_NEW, "--iterations", "-1"], None, "iterations must be >= 0"),
    ("iterations huge", [*TRAIN_NEW, "--iterations", "10000000000"], None, "iterations must be <="),
    ("history zero", [*TRAIN_NEW, "--history", "0"], None, "history must be >= 1"),
    ("batch zero", [*TRAIN_NEW, "--batch-episodes", "0"], None, "batch_episodes must be >= 1"),
    ("buffer zero", [*TRAIN_NEW, "--buffer-size", "0"], None, "buffer_size must be >= 1"),
    ("repeat zero", [*TRAIN_NEW, "--action-repeat", "0"], None, "action_repeat must be >= 1"),
    ("horizon zero", [*TRAIN_NEW, "--max-episode-steps", "0"], None, "max_episode_steps must"),
    ("seed negative", [*TRAIN_NEW, "--seed", "-1"], None, "seed must be >= 0"),
    ("episodes negative", [*TRAIN_NEW, "--train-episodes", "-3"], None, "train_episodes must"),
    ("policy unknown", [*TRAIN_NEW, "--policy", "nn3"], None, "invalid choice"),
    ("noise unknown", [*TRAIN_NEW, "--noise", "pink"], None, "invalid choice"),
    ("index unknown", [*TRAIN_NEW, "--index", "lsh"], None, "invalid choice"),
    ("flag unknown", [*TRAIN_NEW, "--foo"], None, "unrecognized arguments"),
    ("env missing", ["train", "--out", "new"], None, "required: --env"),
    ("no command", [], None, "required: command"),
    # evaluate
    ("evaluate missing", ["evaluate", "missing"], None, "not a run folder"),
    ("evaluate user folder", ["evaluate", "userdir"], None, "not a run folder"),
    ("evaluate empty path", ["evaluate", ""], None, "is empty"),
    ("sticky negative", ["evaluate", "run", "--sticky", "-0.5"], None, "--sticky must be >= 0"),
    ("sticky nan", ["evaluate", "run", "--sticky", "nan"], None, "--sticky must be a finite"),
    ("sticky one", ["evaluate", "run", "--sticky", "1"], None, "--sticky must be < 1"),
    ("episodes zero", ["evaluate", "run", "--episodes", "0"], None, "--episodes must be >= 1"),
    ("episodes text", ["evaluate", "run", "--episodes", "abc"], None, "invalid int value"),
    # damaged checkpoint and run files
    ("meta not json", ["evaluate", "run"], write(META, "{oops"), "not valid JSON"),
    (
        "meta iterations -1",
        ["evaluate", "run"],
        edit_json(META, set_field("iterations_done", -1)),
        "iterations_done must be >= 0",
    ),
    (
        "meta iterations text",
        ["evaluate", "run"],
        edit_json(META, set_field("iterations_done", "x")),
        "iterations_done must be a whole",
    ),
    (
        "meta env steps float",
        ["evaluate", "run"],
        edit_json(META, set_field("env_steps", 1.5)),
        "env_steps must be a whole",
    ),
    (
        "meta observation size 0",
        ["evaluate", "run"],
        edit_json(META, set_field("observation_size", 0)),
        "observation_size must be >= 1",
    ),
    (
        "meta buffer path",
        ["evaluate", "run"],
        edit_json(META, set_field("buffer_file", "../x.npz")),
        "is not a name",
    ),
    (
        "meta version",
        ["evaluate", "run"],
        edit_json(META, set_field("format_version", 99)),
        "format version 99",
    ),
    (
        "meta kind",
        ["evaluate", "run"],
        edit_json(META, set_field("kind", "nn3")),
        "kind must be one of",
    ),
    (
        "meta config noise",
        ["evaluate", "run"],
        edit_json(META, set_config("exploration", {"noise": "pink"})),
        "noise must be one of",
    ),
    (
        "meta config unknown",
        ["evaluate", "run"],
        edit_json(META, set_config("bogus", 1)),
        "unknown config fields",
    ),
    (
        "meta index backend",
        ["evaluate", "run"],
        edit_json(META, set_field("index_state", {"backend": "weird"})),
        "backend must be one of",
    ),
    (
        "meta lacks a field",
        ["evaluate", "run"],
        edit_json(META, drop("action_size")),
        "action_size is missing",
    ),
    (
        "buffer garbage",
        ["evaluate", "run"],
        lambda r: buffer_path(r).write_bytes(b"junk"),
        "checksum",
    ),
    ("buffer missing", ["evaluate", "run"], lambda r: buffer_path(r).unlink(), "holds no"),
    ("resume without checkpoint", RESUME, lambda r: (r / META).unlink(), "no checkpoint"),
    (
        "resume damaged meta",
        RESUME,
        edit_json(META, set_field("env_steps", -5)),
        "env_steps must be >= 0",
    ),
    ("config not json", RESUME, write("run/config.json", "{oops"), "not valid JSON"),
    (
        "config iterations text",
        RESUME,
        edit_json("run/config.json", set_field("iterations", "a")),
        "iterations must be a whole",
    ),
    (
        "config policy",
        RESUME,
        edit_json("run/config.json", set_field("policy", "nn9")),
        "policy must be one of",
    ),
    (
        "config env kwargs",
        RESUME,
        edit_json("run/config.json", set_field("env_kwargs", [])),
        "env_kwargs must be an object",
    ),
    (
        "config lacks config",
        RESUME,
        edit_json("run/config.json", drop("config")),
        "config is missing",
    ),
    (
        "config format",
        RESUME,
        edit_json("run/config.json", set_field("format", "x")),
        "not an nnpolicy run config",
    ),
    (
        "config seed nan",
        RESUME,
        edit_json("run/config.json", set_config("noise_sigma", math.inf)),
        "noise_sigma must be a finite",
    ),
    # resuming with settings that contradict the stored run (seed 1, nn2 on PointMass)
    (
        "resume other seed",
        ["train", "--env", POINT, "--out", "run", "--resume", "--seed", "3"],
        None,
        "seed 1 (asked: 3)",
    ),
    (
        "resume other policy",
        ["train", "--env", POINT, "--out", "run", "--resume", "--policy", "nn1"],
        None,
        "policy 'nn2' (asked: 'nn1')",
    ),
    (
        "resume other env",
        ["train", "--env", "nnpolicy/SparseReacher-v0", "--out", "run", "--resume"],
        None,
        "env_id 'nnpolicy/PointMass-v0'",
    ),
    (
        "resume other config flags",
        ["train", "--env", POINT, "--out", "run", "--resume", "--noise", "none"],
        None,
        "noise 'ou' (asked: 'none')",
    ),
    (
        "resume other env kwargs",
        [*RESUME[:-1], "--env-kwargs", '{"goal_radius": 0.2}', "--resume"],
        None,
        "env_kwargs {} (asked:",
    ),
    ("metrics line", RESUME, write("run/metrics.jsonl", "{oops\n"), "not valid JSON"),
    ("metrics emptied", RESUME, write("run/metrics.jsonl", ""), "metrics are damaged"),
    (
        "metrics text value",
        RESUME,
        lambda r: (r / "run/metrics.jsonl").write_text(
            (r / "run/metrics.jsonl")
            .read_text()
            .replace('"buffer_size": ', '"buffer_size": "x", "_": ')
        ),
        "buffer_size must be a number",
    ),
    # video and plot
    ("video fps 0", [*VIDEO, "--fps", "0"], None, "--fps must be >= 1"),
    ("video size 0", [*VIDEO, "--size", "0"], None, "--size must be >= 16"),
    ("video episodes 0", [*VIDEO, "--episodes", "0"], None, "--episodes must be >= 1"),
    ("video suffix", ["video", "run", "--out", "x.avi"], None, ".mp4 or .gif"),
    ("video missing run", ["video", "missing", "--out", "x.gif"], None, "not a run folder"),
    ("plot suffix", ["plot", "run", "--out", "x.xyz"], None, "--out must end in one of"),
    ("plot missing run", ["plot", "missing", "--out", "x.png"], None, "not a run folder"),
    # reproduce and report
    ("only empty", ["reproduce", "--out", "s", "--only", ""], None, "no experiment chosen"),
    ("only unknown", ["reproduce", "--out", "s", "--only", "fig9"], None, "unknown experiments"),
    (
        "workers zero",
        ["reproduce", "--out", "s", "--only", "table1", "--workers", "0"],
        None,
        "--workers must be >= 1",
    ),
    ("seeds zero", ["reproduce", "--out", "s", "--seeds", "0"], None, "--seeds must be >= 1"),
    (
        "runs unmatched",
        ["reproduce", "--out", "s", "--only", "table1", "--runs", "fig9/*"],
        None,
        "--runs 'fig9/*' matches no run",
    ),
    (
        "scale missing",
        ["reproduce", "--out", "s", "--scale", "missing.json"],
        None,
        "cannot read the scale file",
    ),
    (
        "scale not json",
        ["reproduce", "--out", "s", "--scale", "notjson.json"],
        None,
        "cannot read the scale file",
    ),
    (
        "scale a list",
        ["reproduce", "--out", "s", "--scale", "list.json"],
        None,
        "must be a JSON object",
    ),
    (
        "scale unknown",
        ["reproduce", "--out", "s", "--scale", "unknown.json"],
        None,
        "unknown: bogus",
    ),
    (
        "scale seeds 0",
        ["reproduce", "--out", "s", "--scale", "seeds0.json"],
        None,
        "seeds must be >= 1",
    ),
    (
        "scale seeds text",
        ["reproduce", "--out", "s", "--scale", "seedsa.json"],
        None,
        "seeds must be a whole",
    ),
    (
        "scale iterations",
        ["reproduce", "--out", "s", "--scale", "negiter.json"],
        None,
        "must be >= 1",
    ),
    (
        "scale taus",
        ["reproduce", "--out", "s", "--scale", "taus.json"],
        None,
        "taus['DenseReacher'] must be",
    ),
    (
        "scale taus nan",
        ["reproduce", "--out", "s", "--scale", "tausnan.json"],
        None,
        "must be a finite",
    ),
    (
        "scale taus a list",
        ["reproduce", "--out", "s", "--scale", "tauslist.json"],
        None,
        "taus must be an object, got [-40, -30]",
    ),
    (
        "scale taus entry an object",
        ["reproduce", "--out", "s", "--scale", "tausobject.json"],
        None,
        "taus['DenseReacher'] must be a non-empty list of numbers, got {'low': -40}",
    ),
    (
        "scale taus unknown task",
        ["reproduce", "--out", "s", "--scale", "tausunknown.json"],
        None,
        "taus['SparseReacher']: fig4_iterations has no 'SparseReacher'",
    ),
    (
        "scale ppo_steps a number",
        ["reproduce", "--out", "s", "--scale", "ppostepsnumber.json"],
        None,
        "ppo_steps must be an object, got 4096",
    ),
    (
        "scale fig4_iterations a list",
        ["reproduce", "--out", "s", "--scale", "fig4list.json"],
        None,
        "fig4_iterations must be an object, got ['DenseReacher']",
    ),
    (
        "scale fig4_iterations unknown task",
        ["reproduce", "--out", "s", "--scale", "fig4unknown.json"],
        None,
        "fig4_iterations['Reacher']: unknown task",
    ),
    (
        "scale iterations a list",
        ["reproduce", "--out", "s", "--scale", "iterationslist.json"],
        None,
        "iterations must be an object of task: iterations, got [6, 3]",
    ),
    (
        "scale tau_quantiles a number",
        ["reproduce", "--out", "s", "--scale", "quantilesnumber.json"],
        None,
        "tau_quantiles must be a list of numbers, got 0.5",
    ),
    ("sweep out a file", ["reproduce", "--out", "afile", "--only", "table1"], None, "not a folder"),
    ("sweep out cwd", ["reproduce", "--out", ".", "--only", "table1"], None, "current folder"),
    ("report no sweep", ["report", "userdir"], None, "holds no report to rebuild"),
    ("report not a folder", ["report", "nowhere"], None, "nowhere is not a folder"),
    ("ablate rebuild", ["ablate", "--out", "s", "--rebuild"], None, "unrecognized arguments"),
    ("probe rebuild", ["probe", "--out", "p", "--rebuild"], None, "unrecognized arguments"),
    ("sticky not a number", ["evaluate", "run", "--sticky", "0,x"], None, "invalid float value"),
    ("sticky spaced", ["evaluate", "run", "--sticky", "0", "0.5"], None, "unrecognized arg"),
    ("report no runs", ["report", "sweep-empty"], None, "no finished run"),
    ("export no runs", ["report", "sweep-empty", "--export", "exported"], None, "no finished run"),
    (
        "report plan damaged",
        ["report", "sweep-empty"],
        write("sweep-empty/plan.json", "{x"),
        "not valid JSON",
    ),
    (
        "report plan entry",
        ["report", "sweep-empty"],
        write("sweep-empty/plan.json", "[{}]"),
        "lacks or mangles",
    ),
]


def snapshot(root):
    """Every file's bytes under ``root`` (a lock file by name only: it notes its last holder)."""
    files = {}
    for path in sorted(root.rglob("*")):
        if path.is_symlink() or not path.is_file():
            files[str(path.relative_to(root))] = "link" if path.is_symlink() else "folder"
        elif path.name == LOCK_FILE:
            files[str(path.relative_to(root))] = "lock"
        else:
            files[str(path.relative_to(root))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return files


@pytest.fixture
def workspace(template, tmp_path, monkeypatch):
    root = tmp_path / "work"
    shutil.copytree(template, root, symlinks=True)
    monkeypatch.chdir(root)
    return root


@pytest.mark.parametrize(
    ("args", "prepare", "message"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES]
)
def test_bad_cli_input(workspace, capsys, args, prepare, message):
    if prepare is not None:
        prepare(workspace)
    before = snapshot(workspace)
    assert main(args) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert message in err
    assert len(err.splitlines()) == 1 and err.startswith("error:")
    assert "Traceback" not in captured.out + captured.err
    assert snapshot(workspace) == before


def loaded(root):
    return NNPolicy.load(root / "run/checkpoint")


API_CASES = [
    ("buffer size 2.5", lambda r: NNConfig(buffer_size=2.5), "buffer_size must be a whole"),
    ("seed bool", lambda r: NNConfig(seed=True), "seed must be a whole"),
    ("threshold nan", lambda r: NNConfig(threshold=float("nan")), "threshold must be a finite"),
    ("history float", lambda r: NNConfig(history=1.5), "history must be a whole"),
    ("noise number", lambda r: NNConfig().with_options(noise=3), "noise must be a string"),
    ("index unknown", lambda r: NNConfig().with_options(index="x"), "index must be one of"),
    (
        "simulator unknown",
        lambda r: NNConfig().with_options(simulator="x"),
        "simulator must be one of",
    ),
    ("eval episodes huge", lambda r: NNConfig(eval_episodes=10**12), "eval_episodes must be <="),
    ("config from a list", lambda r: NNConfig.from_dict([1]), "must be a JSON object"),
    ("discrete env", lambda r: NN1("CartPole-v1"), "Discrete"),
    ("bad env kwargs", lambda r: NN2(POINT, env_kwargs={"nope": 1}), "cannot make"),
    ("evaluate zero", lambda r: loaded(r).evaluate(0), "episodes must be >= 1"),
    ("evaluate float", lambda r: loaded(r).evaluate(2.5), "episodes must be a whole"),
    ("evaluate sticky 1", lambda r: loaded(r).evaluate(5, sticky=1.0), "sticky must be < 1"),
    ("evaluate sticky nan", lambda r: loaded(r).evaluate(5, sticky=float("nan")), "finite"),
    ("learn negative", lambda r: loaded(r).learn(-1), "iterations must be >= 0"),
    ("learn float", lambda r: loaded(r).learn(1.5), "iterations must be a whole"),
    ("predict nan", lambda r: loaded(r).predict(np.full(4, np.nan)), "NaN or infinite"),
    ("predict inf", lambda r: loaded(r).predict(np.array([0, np.inf, 0, 0])), "NaN or infinite"),
    ("predict shape", lambda r: loaded(r).predict(np.zeros(5)), "expected 4"),
    ("load missing", lambda r: NNPolicy.load(r / "missing"), "not a folder"),
    ("load user folder", lambda r: NNPolicy.load(r / "userdir"), "holds no policy.json"),
    ("load as other kind", lambda r: NN1.load(r / "run/checkpoint"), "not nn1"),
    ("spec policy", lambda r: RunSpec(POINT, "nn3", NNConfig(), 1, {}), "policy must be one of"),
    ("spec iterations", lambda r: RunSpec(POINT, "nn1", NNConfig(), -1, {}), "iterations must"),
    (
        "open run in cwd",
        lambda r: open_run(
            Path("."), RunSpec(POINT, "nn1", NNConfig(), 1, {}), resume=False, force=True
        ),
        "current folder",
    ),
    ("index kind", lambda r: make_index("x", 4), "unknown index"),
    ("scale seeds", lambda r: Scale(seeds=0, iterations={}), "seeds must be >= 1"),
]


@pytest.mark.parametrize(
    ("call", "message"), [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES]
)
def test_bad_api_input(workspace, call, message):
    before = snapshot(workspace)
    with pytest.raises((NNPolicyError, ValueError, TypeError), match=message):
        call(workspace)
    assert snapshot(workspace) == before


def test_the_table_is_as_large_as_promised():
    assert len(CLI_CASES) + len(API_CASES) >= 60
