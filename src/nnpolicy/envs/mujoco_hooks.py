"""How the MuJoCo tasks deal with MuJoCo's process-wide settings: its warnings and its OpenGL.

MuJoCo prints each warning to stderr and appends it to ``MUJOCO_LOG.TXT`` in the current
directory unless a Python hook (``mujoco.set_mju_user_warning``) takes it. ``route_warnings``
installs one that raises the warning as a ``MujocoWarning`` through Python's ``warnings``
module instead, and drops only the deprecation MuJoCo 4 reports for Gymnasium's own
``half_cheetah.xml`` (``settotalmass``), which no user of these tasks can act on; it is logged at
debug level on the ``nnpolicy.mujoco`` logger.

``offscreen_gl`` picks MuJoCo's EGL back end for frames drawn off screen where there is no
display, and only then; it imports nothing, so any environment's maker may call it.
"""

from __future__ import annotations

import logging
import os
import sys
import warnings

LOGGER = logging.getLogger("nnpolicy.mujoco")

# MuJoCo 4 warns on every compile of Gymnasium's half_cheetah.xml; the file is Gymnasium's.
ASSET_DEPRECATIONS = ("compiler attribute 'settotalmass' is deprecated",)

# Gymnasium's MuJoCo render modes that draw into an off-screen buffer.
OFFSCREEN_MODES = ("rgb_array", "depth_array", "rgbd_tuple")


class MujocoWarning(RuntimeWarning):
    """A warning MuJoCo's engine or compiler reported (for example an unstable simulation)."""


def _on_warning(message: str) -> None:
    # MuJoCo calls this from C, possibly on a worker thread of ``mujoco.batch``: an exception
    # escaping it would abort the process, so a warning turned into an error is logged instead.
    try:
        if message.startswith(ASSET_DEPRECATIONS):
            LOGGER.debug("MuJoCo: %s", message)
            return
        warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)
    except Exception:
        LOGGER.warning("MuJoCo: %s", message)


def route_warnings() -> None:
    """Take MuJoCo's warnings through Python (see the module docstring), once per process.

    A hook that the program installed itself is left in place.
    """
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_on_warning)


def offscreen_gl(render_mode: str | None) -> None:
    """Set ``MUJOCO_GL=egl`` when ``render_mode`` draws off screen and no display exists.

    Gymnasium reads ``MUJOCO_GL`` when it creates an environment's renderer, at the first
    ``render()``, so calling this when the environment is made is early enough. A value the user
    set is never changed, and with a display (or off Linux) Gymnasium's own choice stands.
    """
    if render_mode not in OFFSCREEN_MODES or "MUJOCO_GL" in os.environ:
        return
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        os.environ["MUJOCO_GL"] = "egl"
