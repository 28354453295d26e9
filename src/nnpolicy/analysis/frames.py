"""Watching a policy: the frames of an evaluation episode, as a video or a strip of stills."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure

from nnpolicy.envs.mujoco_hooks import offscreen_gl
from nnpolicy.envs.mujoco_tasks import TRACKING_CAMERA
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NNPolicy
from nnpolicy.rollout.episodes import EVALUATE_SAVED, reset_seed
from nnpolicy.rollout.make import make_env


def episode_frames(
    policy: NNPolicy, number: int = 0, size: int = 240
) -> tuple[list[np.ndarray], bool]:
    """RGB frames of evaluation episode ``number`` (as ``evaluate`` runs it), and its success."""
    offscreen_gl("rgb_array")  # any MuJoCo environment, not only nnpolicy's own tasks

    def make(extra: dict[str, int]):  # type: ignore[no-untyped-def]
        return make_env(
            policy.env_id,
            {**policy.env_kwargs, "render_mode": "rgb_array", **extra},
            action_repeat=policy.config.action_repeat,
            max_episode_steps=policy.config.max_episode_steps,
        )

    try:
        env = make({"width": size, "height": size})
    except NNPolicyError:  # an environment that renders at a size of its own
        env = make({})
    follow_body(env)
    observation, _ = env.reset(seed=reset_seed(policy.config.seed, EVALUATE_SAVED, 0, number))
    frames = [env.render()]
    state, total, done = None, 0.0, False
    while not done:
        action, state = policy.predict(observation, state)
        observation, reward, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        total += float(reward)
        done = terminated or truncated
    env.close()
    return [np.asarray(frame) for frame in frames], total >= policy.config.threshold


def follow_body(env: gym.Env[Any, Any]) -> None:
    """Film a MuJoCo environment from its model's tracking camera, if it films from a free one.

    Gymnasium's MuJoCo environments render from a free camera that stays where the body
    started unless a camera is named; a body that runs (Half-Cheetah, Hopper, Walker2d, Ant)
    leaves the picture. Their models carry a camera named ``track`` that follows the body;
    it is used when the environment was given no camera of its own.
    """
    base = env.unwrapped
    renderer = getattr(base, "mujoco_renderer", None)
    if renderer is None or getattr(renderer, "camera_id", None) != -1:
        return
    chosen = (getattr(base, name, None) for name in ("camera_name", "camera_id"))
    if any(camera is not None for camera in chosen):
        return  # a camera the user chose
    import mujoco

    model = getattr(base, "model", None)
    track = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, TRACKING_CAMERA)
    if track != -1:
        renderer.camera_id = track


def write_video(frames: list[np.ndarray], path: Path, fps: int = 30) -> Path:
    """Write ``frames`` as an mp4 (needs imageio-ffmpeg) or a GIF, by ``path``'s suffix."""
    try:
        import imageio.v3 as iio
    except ImportError:
        raise NNPolicyError("videos need imageio: pip install 'nnpolicy[video]'") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    elif suffix == ".mp4":
        try:
            iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264", macro_block_size=8)
        except (ImportError, OSError, RuntimeError) as error:
            raise NNPolicyError(
                f"cannot write mp4 ({error}); pip install 'nnpolicy[video]', or write a .gif"
            ) from None
    else:
        raise NNPolicyError(f"video file must end in .mp4 or .gif, got {path.name}")
    return path


def write_strip(frames: list[np.ndarray], path: Path, title: str, count: int = 6) -> Path:
    """A row of ``count`` evenly spaced frames, as a PNG."""
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    figure = Figure(figsize=(1.8 * count, 2.1))
    axes = figure.subplots(1, count)
    for axis, pick in zip(np.atleast_1d(axes), picks, strict=True):
        axis.imshow(frames[pick])
        axis.set_title(f"step {pick}", fontsize=7)
        axis.axis("off")
    figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    return path


def write_run_video(
    run: Path, out: Path, *, episodes: int = 1, fps: int = 30, size: int = 240
) -> tuple[Path, list[str]]:
    """Film the saved policy of the run folder ``run`` on its first ``episodes`` evaluation
    episodes, one after the other, into ``out`` (.mp4 or .gif); the file and each episode's
    outcome (``success`` or ``failure``).
    """
    from nnpolicy.experiments.run_folder import CHECKPOINT, read_spec
    from nnpolicy.validation import Field, check_value

    check_value(episodes, Field("int", minimum=1, maximum=1000), "--episodes")
    check_value(fps, Field("int", minimum=1, maximum=1000), "--fps")
    check_value(size, Field("int", minimum=16, maximum=4096), "--size")
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise NNPolicyError(f"--out must end in .mp4 or .gif, got {str(out)!r}")
    read_spec(run)
    policy = NNPolicy.load(run / CHECKPOINT)
    frames, outcomes = [], []
    for number in range(episodes):
        episode, success = episode_frames(policy, number, size=size)
        frames.extend(episode)
        outcomes.append("success" if success else "failure")
    return write_video(frames, out, fps=fps), outcomes
