"""faiss runs at AVX2 once nnpolicy's indexes are imported, unless the environment chose."""

import os
import subprocess
import sys

import faiss
import pytest

import nnpolicy.index  # noqa: F401  holds the level
from nnpolicy.index import simd

dispatching = pytest.mark.skipif(
    not (hasattr(faiss, "SIMDConfig") and faiss.SIMDConfig.has_dynamic_dispatch())
    or not faiss.SIMDConfig.is_simd_level_available(faiss.to_simd_level(simd.LEVEL)),
    reason="this faiss cannot run at AVX2 on this host",
)


@dispatching
def test_faiss_runs_at_the_held_level():
    assert faiss.SIMDConfig.get_level_name() == simd.LEVEL
    assert simd.hold_level() == simd.LEVEL


@dispatching
def test_a_level_set_in_the_environment_is_left_alone():
    chosen = "NONE"
    shown = subprocess.run(
        [
            sys.executable,
            "-c",
            "import nnpolicy.index, faiss; print(faiss.SIMDConfig.get_level_name())",
        ],
        env={**os.environ, "FAISS_SIMD_LEVEL": chosen},
        capture_output=True,
        text=True,
        check=True,
    )
    assert shown.stdout.strip() == chosen
