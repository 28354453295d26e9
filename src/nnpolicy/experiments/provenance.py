"""Where a sweep ran: the machine and the package versions its report names.

``nnpolicy reproduce`` records both in the sweep's ``sweep.json`` when it finishes, so that the
report says where the runs were made, and rebuilds the same, wherever it is rebuilt.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata

PACKAGES = (
    "nnpolicy",
    "gymnasium",
    "mujoco",
    "box2d",
    "faiss-cpu",
    "numpy",
    "scipy",
    "stable-baselines3",
    "torch",
    "ray",
)
"""The packages whose versions the report names, in its order."""


def machine() -> str:
    """The machine it runs on: platform, architecture, CPUs and Python version."""
    return (
        f"{platform.platform()}, {platform.machine()}, "
        f"{os.cpu_count() or 1} CPUs, Python {platform.python_version()}"
    )


def versions() -> str:
    """The installed version of each of ``PACKAGES`` (``not installed`` where it is not)."""
    return ", ".join(f"{name} {_version(name)}" for name in PACKAGES)


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"
