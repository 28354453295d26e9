"""``benchmarks/scaling.py`` refuses a guidance setting it cannot measure, in one line."""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "scaling.py"


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--guide-ef", "16"], "--guidance"),
        (["--guidance", "8", "--guide-ef", "-1"], "--guide-ef"),
        (["--guidance", "8", "--guide-tolerance", "-2"], "--guide-tolerance"),
        (["--max-tuples", "10"], "--max-tuples"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(args, named):
    ran = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
    assert ran.returncode == 2 and named in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
