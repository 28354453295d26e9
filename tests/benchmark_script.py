"""A benchmark script run in the test process, as ``python benchmarks/NAME ARGS`` runs it.

A new Python spends two seconds or more importing the simulators, faiss and the library before
a script reads its arguments; in the test process they are imported once. What the script
prints, its exit status and any uncaught exception's traceback come back as ``subprocess.run``
gives them, so a test reads them the same way.
"""

from __future__ import annotations

import contextlib
import io
import runpy
import subprocess
import sys
import traceback
from pathlib import Path

BENCHMARKS = Path(__file__).parents[1] / "benchmarks"


def run_script(name: str, *args: object) -> subprocess.CompletedProcess[str]:
    """Run ``benchmarks/name`` (or the script at the path ``name``) with ``args`` as its command
    line, as its own ``__main__``.
    """
    argv = [str(BENCHMARKS / name), *map(str, args)]
    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_path = sys.argv, list(sys.path)
    sys.argv = argv
    sys.path.insert(0, str(BENCHMARKS))  # as Python puts a script's folder first
    code = 0
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                runpy.run_path(argv[0], run_name="__main__")
            except SystemExit as stop:
                if isinstance(stop.code, str):
                    print(stop.code, file=sys.stderr)
                code = stop.code if isinstance(stop.code, int) else int(stop.code is not None)
            except Exception:
                traceback.print_exc()
                code = 1
    finally:
        sys.argv = saved_argv
        sys.path[:] = saved_path
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())
