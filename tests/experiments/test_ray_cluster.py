"""A sweep on a real two-node Ray cluster survives losing a node (slow: `pytest -m slow`)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs nnpolicy[ray]"),
]
SCRIPT = Path(__file__).parents[2] / "scripts" / "ray_cluster_check.py"


def test_a_killed_node_leaves_the_sweep_as_the_local_pool_makes_it(tmp_path):
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(tmp_path), "--port", "6391"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    # the script's own error, not a JSON decoding error, when it stopped before its summary
    assert done.stdout.strip(), done.stderr[-3000:]
    result = json.loads(done.stdout)
    assert result["node_killed_after_s"] > 0 and result["ray_exit_code"] == 0
    assert result["runs"] == 24 and result["identical"], result["differing_runs"]
    assert done.returncode == 0
