"""A sweep's pool workers end with the sweep's process, however it ends."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

SWEEP = """
import time
from nnpolicy.experiments import backends
backends.schedule([600, 600], time.sleep, lambda item: (item,), done=lambda item: False, workers=2)
"""


def children(pid: int) -> set[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return {int(c) for c in path.read_text().split()} if path.exists() else set()


def cmdline(pid: int) -> str:
    path = Path(f"/proc/{pid}/cmdline")
    return path.read_bytes().decode(errors="replace") if path.exists() else ""


def alive(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status")
    return status.exists() and "\tZ" not in status.read_text().split("State:")[1][:4]


def test_the_workers_of_a_sweep_killed_with_sigkill_end_too():
    sweep = subprocess.Popen([sys.executable, "-c", SWEEP])
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2:  # the pool's two workers, not its resource tracker
            assert sweep.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
            workers = {c for c in children(sweep.pid) if "spawn_main" in cmdline(c)}
        time.sleep(2.0)  # each has taken its item and is running it
        sweep.send_signal(signal.SIGKILL)
        sweep.wait()
        deadline = time.monotonic() + 10
        while any(alive(w) for w in workers):
            assert time.monotonic() < deadline, "a worker outlived its sweep"
            time.sleep(0.2)
    finally:
        sweep.kill()
        for worker in workers:
            if alive(worker):
                os.kill(worker, signal.SIGKILL)
