"""Filming a policy: the frames of its evaluation episodes (``nnpolicy.analysis.frames`` writes
them as a video or a strip of stills).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from nnpolicy.envs.mujoco_hooks import offscreen_gl
from nnpolicy.envs.mujoco_tasks import TRACKING_CAMERA
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NNPolicy
from nnpolicy.rollout.episodes import EVALUATE_SAVED, reset_seed
from nnpolicy.rollout.make import make_env

if TYPE_CHECKING:
    from nnpolicy.experiments.paper_runs import RunRequest

STRIP_SIZE = 160
"""Width and height of the frames of a sweep report's strips."""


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


def film_run(
    run: Path, *, episodes: int = 1, size: int = 240
) -> tuple[list[np.ndarray], list[str]]:
    """Film the saved policy of the run folder ``run`` on its first ``episodes`` evaluation
    episodes, one after the other: their frames and each episode's outcome (``success`` or
    ``failure``).
    """
    from nnpolicy.experiments.run_folder import CHECKPOINT, read_spec
    from nnpolicy.validation import Field, check_value

    check_value(episodes, Field("int", minimum=1, maximum=1000), "--episodes")
    check_value(size, Field("int", minimum=16, maximum=4096), "--size")
    read_spec(run)
    policy = NNPolicy.load(run / CHECKPOINT)
    frames, outcomes = [], []
    for number in range(episodes):
        episode, success = episode_frames(policy, number, size=size)
        frames.extend(episode)
        outcomes.append("success" if success else "failure")
    return frames, outcomes


def film_final_policies(
    runs: Path, requests: Sequence[RunRequest], size: int = STRIP_SIZE
) -> Iterator[tuple[RunRequest, list[np.ndarray] | None, bool]]:
    """Evaluation episode 0 of each run's final policy (its checkpoint under ``runs``), one run
    after the other: the request, the frames and whether the episode succeeded. A run without
    its checkpoint (an exported one) gives no frames (``None``).
    """
    from nnpolicy.experiments.run_folder import CHECKPOINT, has_checkpoint

    for request in requests:
        run = runs / request.name
        if not has_checkpoint(run):
            yield request, None, False
            continue
        frames, success = episode_frames(NNPolicy.load(run / CHECKPOINT), size=size)
        yield request, frames, success
