"""A run stopped at any moment resumes to the numbers of an uninterrupted run.

Two ways of stopping it: in process, at every write boundary in turn (each fsync, rename and
removal the run makes), and with SIGKILL from outside at random moments.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from nnpolicy.experiments.run_folder import RunSpec, read_metrics, train
from nnpolicy.policies import NNConfig, NNPolicy

POINT = "nnpolicy/PointMass-v0"


class Crash(BaseException):
    """Stands for the process dying: nothing after it runs, not even except-Exception blocks."""


class Boundaries:
    """Counts the durable steps of a run (fsync, rename, unlink) and dies at the n-th.

    Only steps on files under ``root`` count: the machine-wide register of running runs
    (``nnpolicy.threads``) also renames and removes files, as many times as other runs on the
    machine come and go, which would move the boundaries between two otherwise equal runs.
    """

    def __init__(self, monkeypatch, root, crash_at=None):
        self.count, self.crash_at, self.root = 0, crash_at, str(root)
        for name in ("fsync", "replace", "rename", "unlink"):
            original = getattr(os, name)
            monkeypatch.setattr(os, name, self._wrap(original))

    def _inside(self, target) -> bool:
        if isinstance(target, int):  # fsync's file descriptor
            try:
                target = os.readlink(f"/proc/self/fd/{target}")
            except OSError:
                return True
        return str(target).startswith(self.root)

    def _wrap(self, original):
        def step(*args, **kwargs):
            if args and self._inside(args[0]):
                self.count += 1
                if self.count == self.crash_at:
                    raise Crash
            return original(*args, **kwargs)

        return step


def spec(policy, index="auto", iterations=3, seed=4):
    config = NNConfig().with_options(
        train_episodes=20, eval_episodes=10, batch_episodes=5, seed=seed, index=index
    )
    return RunSpec(POINT, policy, config, iterations, {})


def outcome(folder):
    """Everything a run leaves that must not depend on interruptions (wall time aside)."""
    rows = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in read_metrics(folder)]
    policy = NNPolicy.load(folder / "checkpoint")
    meta = json.loads((folder / "checkpoint" / "policy.json").read_text())
    # the trained cells, seen through their answers (faiss's bytes keep a hash map's order)
    queries = np.random.default_rng(0).uniform(-2, 2, (200, policy.key_size))
    answers = policy.index.search(queries)[1] if len(policy.index) else None
    numbers = {
        k: v for k, v in meta["index_state"].items() if k not in ("file", "sha256", "signature")
    }
    return rows, policy.buffer.state(), (numbers, answers), meta["iterations_done"]


def assert_same(one, other):
    rows, buffer, index, done = one
    assert rows == other[0]
    assert done == other[3]
    assert index[0] == other[2][0]
    np.testing.assert_array_equal(index[1], other[2][1])
    for name in buffer:
        np.testing.assert_array_equal(buffer[name], other[1][name])


def assert_clean(folder):
    leftovers = [p.name for p in folder.parent.iterdir() if ".nnpolicy-" in p.name]
    assert leftovers == []
    assert not list(folder.rglob("*.partial-*"))
    referenced = json.loads((folder / "checkpoint" / "policy.json").read_text())
    files = {p.name for p in (folder / "checkpoint").iterdir()}
    assert files == {"policy.json", referenced["buffer_file"]} | (
        {referenced["index_state"]["file"]} if "file" in referenced["index_state"] else set()
    )


@pytest.mark.parametrize(("policy", "index"), [("nn1", "exact"), ("nn2", "ivf")])
def test_a_stop_at_every_write_boundary_resumes_equal(tmp_path, monkeypatch, policy, index):
    whole = tmp_path / "whole"
    with monkeypatch.context() as patch:
        counter = Boundaries(patch, tmp_path)
        train(whole, spec(policy, index))
    reference = outcome(whole)
    assert reference[2][0]["backend"] == ("ivf" if index == "ivf" else "exact")
    assert counter.count > 20
    for crash_at in range(1, counter.count + 1):
        folder = tmp_path / f"stopped-{crash_at}"
        with monkeypatch.context() as patch:
            Boundaries(patch, tmp_path, crash_at)
            with pytest.raises(Crash):
                train(folder, spec(policy, index))
        train(folder, spec(policy, index), resume=True)
        assert_same(outcome(folder), reference)
        assert_clean(folder)
        shutil.rmtree(folder)


def test_a_stop_while_resuming_or_replacing_loses_nothing(tmp_path, monkeypatch):
    reference_folder = tmp_path / "whole"
    train(reference_folder, spec("nn2", "ivf", iterations=3))
    reference = outcome(reference_folder)
    template = tmp_path / "template"
    train(template, spec("nn2", "ivf", iterations=1))
    with monkeypatch.context() as patch:
        counter = Boundaries(patch, tmp_path)
        train(tmp_path / "count", spec("nn2", "ivf", iterations=3), resume=False)
    for crash_at in range(1, counter.count + 1):
        folder = tmp_path / f"resumed-{crash_at}"
        shutil.copytree(template, folder)
        # a stray row past the checkpoint, as a stop between row and checkpoint leaves
        with (folder / "metrics.jsonl").open("a") as handle:
            handle.write('{"iteration": 2, "eval_')
        with monkeypatch.context() as patch:
            Boundaries(patch, tmp_path, crash_at)
            try:
                train(folder, spec("nn2", "ivf", iterations=3), resume=True)
            except Crash:
                pass
        train(folder, spec("nn2", "ivf", iterations=3), resume=True)
        assert_same(outcome(folder), reference)
        shutil.rmtree(folder)
    # --force over a finished run, stopped at every boundary: the folder is the old run or the
    # new one, never a mixture
    other = spec("nn1", "exact", iterations=1, seed=9)
    for crash_at in range(1, 40):
        folder = tmp_path / f"forced-{crash_at}"
        shutil.copytree(reference_folder, folder)
        with monkeypatch.context() as patch:
            Boundaries(patch, tmp_path, crash_at)
            try:
                train(folder, other, force=True)
            except Crash:
                pass
        if folder.is_dir():
            seed = json.loads((folder / "config.json").read_text())["config"]["seed"]
            if seed == 4:
                assert_same(outcome(folder), reference)
            else:
                assert outcome(folder)[3] in (0, 1)
        shutil.rmtree(folder, ignore_errors=True)


KILL_SCRIPT = """
import sys
from pathlib import Path
from nnpolicy.experiments.run_folder import RunSpec, train
from nnpolicy.policies import NNConfig
policy, folder = sys.argv[1], Path(sys.argv[4])
episodes, iterations = int(sys.argv[2]), int(sys.argv[3])
config = NNConfig(train_episodes=episodes, eval_episodes=20, batch_episodes=10, seed=7)
train(folder, RunSpec("nnpolicy/PointMass-v0", policy, config, iterations, {}), resume=True)
"""


def start(policy, episodes, iterations, folder):
    return subprocess.Popen(
        [sys.executable, "-c", KILL_SCRIPT, policy, str(episodes), str(iterations), str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


KILLS = 5
"""Kills per run; each lands while the run works, past its process's start (imports)."""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """The uninterrupted run of each (policy, episodes, iterations), made once per module: its
    outcome, the seconds its process took to start (until it made the run's folder), and the
    seconds it took in all."""
    made = {}

    def finish(run):
        if run not in made:
            folder = tmp_path_factory.mktemp("whole") / "run"
            started = time.perf_counter()
            process = start(*run, folder)
            while not folder.exists() and process.poll() is None:
                time.sleep(0.01)
            startup = time.perf_counter() - started
            assert process.wait(timeout=120) == 0, process.stderr.read().decode()
            made[run] = (outcome(folder), startup, time.perf_counter() - started)
        return made[run]

    return finish


@pytest.mark.parametrize(
    ("policy", "episodes", "iterations", "backend"),
    [("nn1", 60, 10, "exact"), ("nn2", 100, 12, "ivf")],  # NN-2 passes 10,000 keys: IVF
)
def test_kill_9_at_random_moments_then_resume_equal(
    tmp_path, finished, policy, episodes, iterations, backend
):
    run = (policy, episodes, iterations)
    reference, startup, duration = finished(run)
    assert reference[2][0]["backend"] == backend
    rng = np.random.default_rng(0)
    folder, kills = tmp_path / "killed", 0
    while kills < KILLS:
        process = start(*run, folder)
        time.sleep(startup + rng.uniform(0.0, 0.7 * (duration - startup)))
        if process.poll() is None:
            process.send_signal(signal.SIGKILL)
            process.wait()
            kills += 1
            continue
        # the run got to its end since the last kill: it must equal the uninterrupted one
        assert process.returncode == 0, process.stderr.read().decode()
        assert_same(outcome(folder), reference)
        assert_clean(folder)
        shutil.rmtree(folder)
    process = start(*run, folder)
    assert process.wait(timeout=120) == 0, process.stderr.read().decode()
    assert_same(outcome(folder), reference)
    assert_clean(folder)


def test_a_second_writer_is_refused_and_the_first_finishes_intact(tmp_path, capsys, finished):
    from nnpolicy.cli import main
    from nnpolicy.files import is_locked

    run = ("nn1", 60, 10)
    reference = finished(run)[0]

    folder = tmp_path / "live"
    process = start(*run, folder)
    deadline = time.monotonic() + 60
    while not is_locked(folder):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    flags = ["--env", POINT, "--iterations", "10", "--out", str(folder)]
    for command in (["train", *flags, "--resume"], ["train", *flags, "--force"]):
        assert main(command) == 2
        assert f"in use by process {process.pid}" in capsys.readouterr().err
    assert main(["evaluate", str(folder)]) == 2
    assert "in use by process" in capsys.readouterr().err
    assert process.wait(timeout=120) == 0, process.stderr.read().decode()
    assert_same(outcome(folder), reference)
    assert_clean(folder)
