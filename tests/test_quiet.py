"""Importing and using nnpolicy leaves the process, the working directory and stderr alone."""

import os
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from nnpolicy.envs import mujoco_hooks
from nnpolicy.envs.mujoco_hooks import MujocoWarning, offscreen_gl


def run_script(code, cwd, **env_changes):
    """Run ``code`` in a fresh interpreter in ``cwd``; unset variables given as None."""
    env = dict(os.environ)
    for name, value in env_changes.items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_mujoco_tasks_write_no_log_file_and_no_compiler_warning(tmp_path):
    result = run_script(
        """
        import gymnasium as gym
        import nnpolicy

        for env_id in ("nnpolicy/SparseHalfCheetah-v0", "nnpolicy/SparseReacher-v0"):
            env = gym.make(env_id)
            env.reset(seed=0)
            for _ in range(5):
                env.step(env.action_space.sample())
            env.close()
        print("done")
        """,
        tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "done"
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert list(tmp_path.iterdir()) == []
    for noise in ("settotalmass", "deprecated", "WARNING", "MuJoCo"):
        assert noise not in result.stderr, result.stderr


def test_import_leaves_mujoco_gl_and_the_matplotlib_backend_alone(tmp_path):
    result = run_script(
        """
        import os
        import matplotlib

        before = matplotlib.get_backend()
        import nnpolicy
        import nnpolicy.analysis.frames
        import nnpolicy.experiments.filming
        import nnpolicy.analysis.run_curves
        import nnpolicy.analysis.report
        import nnpolicy.envs.mujoco_tasks
        import nnpolicy.rollout.mujoco_batch

        print(repr(os.environ.get("MUJOCO_GL")), before, matplotlib.get_backend())
        """,
        tmp_path,
        MUJOCO_GL=None,
        MPLBACKEND="svg",  # any backend but Agg: a switch to Agg would show
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["None", "svg", "svg"]


def test_a_users_mujoco_gl_is_kept_when_rendering_is_asked_for(tmp_path):
    result = run_script(
        """
        import os
        import gymnasium as gym
        import nnpolicy

        gym.make("nnpolicy/SparseReacher-v0", render_mode="rgb_array")
        print(os.environ["MUJOCO_GL"])
        """,
        tmp_path,
        MUJOCO_GL="glfw",
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "glfw"


def _unset(monkeypatch, *names):
    """Unset ``names`` for one test; whatever the test sets under them is undone too."""
    for name in names:
        monkeypatch.setenv(name, "placeholder")
        monkeypatch.delenv(name)


@pytest.mark.parametrize("render_mode", [None, "human"])
def test_no_gl_back_end_is_chosen_without_off_screen_rendering(monkeypatch, render_mode):
    _unset(monkeypatch, "MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    offscreen_gl(render_mode)
    assert "MUJOCO_GL" not in os.environ


def test_egl_is_chosen_for_off_screen_rendering_only_without_a_display(monkeypatch):
    _unset(monkeypatch, "MUJOCO_GL", "WAYLAND_DISPLAY")
    monkeypatch.setenv("DISPLAY", ":0")
    offscreen_gl("rgb_array")
    assert "MUJOCO_GL" not in os.environ
    monkeypatch.delenv("DISPLAY")
    monkeypatch.setattr(mujoco_hooks.sys, "platform", "linux")
    offscreen_gl("rgb_array")
    assert os.environ["MUJOCO_GL"] == "egl"


@pytest.fixture
def our_hook():
    """nnpolicy's hook, whatever hook an earlier import installed (dm_control installs its own,
    which nnpolicy leaves in place); the earlier one is put back after the test."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(None)
    mujoco_hooks.route_warnings()
    yield
    mujoco.set_mju_user_warning(previous)


def _unstable(env_id):
    env = gym.make(env_id)  # makes sure the task module, and so the hook, is loaded
    model = env.unwrapped.model
    data = mujoco.MjData(model)
    data.qpos[0] = np.nan
    return model, data


def test_other_mujoco_warnings_are_python_warnings(our_hook):
    model, data = _unstable("nnpolicy/SparseReacher-v0")
    with pytest.warns(MujocoWarning, match="Nan, Inf or huge value in QPOS"):
        mujoco.mj_checkPos(model, data)


def test_a_mujoco_warning_made_an_error_does_not_abort_the_process(caplog, our_hook):
    model, data = _unstable("nnpolicy/SparseReacher-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mujoco.mj_checkPos(model, data)  # an exception raised into MuJoCo's C would abort
    assert "QPOS" in caplog.text
