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
    """The machine it runs on: platform, architecture, CPU model and count, the vector
    instructions faiss runs, and the Python version.

    The instructions are named because faiss's AVX2 and AVX-512 code paths need not agree on a
    distance's last bits: a near-tie between two stored histories may break the other way, and
    runs that search may part ways between two hosts.
    """
    return (
        f"{platform.platform()}, {platform.machine()}, {_cpu_model()}, "
        f"{os.cpu_count() or 1} CPUs, faiss {_faiss_instructions()}, "
        f"Python {platform.python_version()}"
    )


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "CPU model unknown"


def _faiss_instructions() -> str:
    import faiss

    options = faiss.get_compile_options().split()
    return " ".join(o for o in options if o.startswith(("AVX", "NEON", "SVE"))) or "generic"


def versions() -> str:
    """The installed version of each of ``PACKAGES`` (``not installed`` where it is not)."""
    return ", ".join(f"{name} {_version(name)}" for name in PACKAGES)


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"
