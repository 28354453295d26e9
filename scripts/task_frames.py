"""Draw one frame of each of the paper's tasks for the documentation.

Usage: python scripts/task_frames.py [--out docs/images/tasks] [--size 200]

Each task is reset with seed 0 and run for a few uniform random actions (seed 0), so that the
picture shows the task in motion; the frame is written as ``<task name>.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy.envs import TASKS
from nnpolicy.envs.mujoco_hooks import offscreen_gl
from nnpolicy.experiments.filming import follow_body
from nnpolicy.rollout.make import make_env

STEPS = 20


def frame(env_id: str, size: int) -> np.ndarray:
    """The task ``env_id`` after ``STEPS`` seeded random steps, as an RGB array."""
    offscreen_gl("rgb_array")
    kwargs: dict[str, str | int] = {"render_mode": "rgb_array"}
    if "Reacher" in env_id or "HalfCheetah" in env_id:
        kwargs |= {"width": size, "height": size}
    env = make_env(env_id, kwargs)
    follow_body(env)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(STEPS):
        env.step(env.action_space.sample())
    picture = np.asarray(env.render())
    env.close()
    return picture


def main() -> None:
    """Write one PNG per paper task."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/images/tasks", help="folder for the PNG files")
    parser.add_argument("--size", type=int, default=200, help="width and height in pixels")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for task in TASKS:
        if not task.paper_task:
            continue
        picture = frame(task.env_id, args.size)
        inches = args.size / 100
        figure = Figure(figsize=(inches, inches))
        axis = figure.add_axes((0, 0, 1, 1))
        axis.imshow(picture)
        axis.axis("off")
        path = out / f"{task.name}.png"
        figure.savefig(path, dpi=100)
        print(f"wrote {path} ({path.stat().st_size:,} bytes)")


if __name__ == "__main__":
    main()
