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
    """The machine it runs on: platform, architecture, CPU model and count, the widest vector
    instructions the CPU offers, and the Python version.

    The CPU is named because numpy and faiss choose their vector code when they load, by what
    the CPU offers, and runs of the same code and versions have been measured to part ways
    between two hosts (docs/results.md, "Repeatable"; the cause is not found).
    """
    model, vectors = _cpu()
    return (
        f"{platform.platform()}, {platform.machine()}, {model} ({vectors}), "
        f"{os.cpu_count() or 1} CPUs, Python {platform.python_version()}"
    )


def _cpu(cpuinfo: str = "/proc/cpuinfo") -> tuple[str, str]:
    """The CPU's model name and its widest vector instructions, from ``cpuinfo``."""
    model, flags = platform.processor() or "CPU model unknown", set()
    try:
        with open(cpuinfo) as handle:
            for line in handle:
                name, _, value = line.partition(":")
                if name.strip() == "model name":
                    model = value.strip()
                elif name.strip() in ("flags", "Features"):
                    flags = set(value.split())
    except OSError:
        pass
    for flag, label in (
        ("avx512f", "AVX-512"),
        ("avx2", "AVX2"),
        ("sve", "SVE"),
        ("asimd", "NEON"),
    ):
        if flag in flags:
            return model, label
    return model, "vector instructions unknown" if not flags else "no AVX2"


def versions() -> str:
    """The installed version of each of ``PACKAGES`` (``not installed`` where it is not)."""
    return ", ".join(f"{name} {_version(name)}" for name in PACKAGES)


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"
