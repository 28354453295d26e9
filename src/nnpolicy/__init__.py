"""nnpolicy: nearest-neighbour policies for continuous control, and the tasks to test them on.

Importing the package registers the ``nnpolicy/...`` Gymnasium environments.
"""

import os

# MuJoCo picks its OpenGL back end when first imported; EGL renders off screen with no display.
os.environ.setdefault("MUJOCO_GL", "egl")

from nnpolicy.envs import TASKS, ActionRepeat  # noqa: E402

__version__ = "0.1.0"

__all__ = ["TASKS", "ActionRepeat", "__version__"]
