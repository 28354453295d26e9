"""How many threads a call gets: from the size of its work and the cores other runs leave free.

Researchers launch seeds side by side, one process per core. Thread pools that each take every
core then oversubscribe the machine (OpenMP threads spin while they wait), and two runs take
several times as long as one. So a call gets no more than its share of the cores: the cores
this process may use, divided by the nnpolicy runs that are training or evaluating on this
machine now (and one thread when its work is too small to pay for waking a team).

Each run announces itself with a file it holds locked in a folder of the temporary directory;
a run that dies releases its lock, so a crashed run never counts. ``NNPOLICY_THREADS`` fixes the
count for everything (the sweep backends set it to 1: their workers already fill the cores);
``pinned`` fixes it for the calls of one thread (the collection streams of ``rollout.streams``).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from nnpolicy.errors import NNPolicyError

FIXED = "NNPOLICY_THREADS"
TEAM_WORK = 1e5
"""Multiply-adds below which one thread finishes a call before a team would have woken.

Measured on a quiet 2-core machine (faiss 1.16), two threads beat one for every search of 10 or
more queries among 1,000 or more keys of 68 numbers (6.8e5 multiply-adds: 0.08 against 0.15
ms), and by far more than twice for exact search of 100 queries (2.6 against 13.6 ms among
10,000 keys), so only calls far smaller than that stay on one thread."""
RECOUNT_S = 1.0
"""How long a count of the runs sharing the machine is trusted."""

_registration: IO[str] | None = None
_registered = Path()
_depth = 0
_counted: tuple[float, int] = (-RECOUNT_S, 1)
_blas_applied: int | None = None
_controller: Any = None
_this_thread = threading.local()
"""Per thread: ``pinned``, the count ``pinned`` fixes; ``applied``, the count faiss's OpenMP
last got from this thread (OpenMP keeps a count per calling thread)."""


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def fixed() -> int | None:
    """The count ``pinned`` or else ``NNPOLICY_THREADS`` fixes, or None when neither does."""
    pinned_count = _pinned()
    if pinned_count is not None:
        return pinned_count
    value = os.environ.get(FIXED, "").strip()
    if not value:
        return None
    try:
        count = int(value)
    except ValueError:
        count = 0
    if count < 1:
        raise NNPolicyError(
            f"{FIXED}={value!r}: it must be a whole number of threads, at least 1 "
            f"(or unset it to let each call choose)"
        )
    return count


def registry() -> Path:
    """The folder where running nnpolicy processes announce themselves (one per user)."""
    return Path(tempfile.gettempdir()) / f"nnpolicy-runs-{os.getuid()}"


def runs_sharing() -> int:
    """How many nnpolicy runs are training or evaluating on this machine, this one included."""
    global _counted
    now = time.monotonic()
    if now - _counted[0] < RECOUNT_S:
        return _counted[1]
    live = 0
    folder = registry()
    for path in folder.glob("*.run") if folder.is_dir() else ():
        if _registration is not None and path == _registered:
            live += 1
            continue
        try:
            with open(path) as handle:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            live += 1  # its owner holds the lock: it is running
        except OSError:
            continue  # removed while we looked
        else:
            path.unlink(missing_ok=True)  # its owner has gone
    _counted = (now, max(1, live + (_registration is None)))
    return _counted[1]


def share() -> int:
    """The share of the cores this run may take: at least one."""
    count = fixed()
    if count is not None:
        return count
    return max(1, cores() // runs_sharing())


def for_work(multiply_adds: float, parallel_items: int) -> int:
    """Threads for a call of about ``multiply_adds`` that splits into ``parallel_items`` parts."""
    count = fixed()
    if count is not None:
        return count
    if multiply_adds < TEAM_WORK or parallel_items < 2:
        return 1
    return max(1, min(share(), parallel_items))


def search_threads(queries: int, stored: int, dim: int) -> int:
    """Threads for one batched nearest-neighbour search of ``queries`` among ``stored`` keys."""
    return for_work(float(queries) * stored * dim, queries)


def apply(count: int) -> None:
    """Let faiss, its OpenMP and the BLAS libraries use ``count`` threads from now on.

    On a pinned thread only faiss's OpenMP, whose count is the calling thread's own: the BLAS
    libraries' count is the whole process's, and stays the one the main thread chose.
    """
    global _blas_applied, _controller
    if _pinned() is None and count != _blas_applied:
        from threadpoolctl import ThreadpoolController

        if _controller is None:
            _controller = ThreadpoolController()
        _controller.limit(limits=count)
        _blas_applied = count
    if count == getattr(_this_thread, "applied", None):
        return
    import faiss

    faiss.omp_set_num_threads(count)
    _this_thread.applied = count


def _pinned() -> int | None:
    """The count ``pinned`` fixes on this thread, or None."""
    count: int | None = getattr(_this_thread, "pinned", None)
    return count


@contextmanager
def pinned(count: int) -> Iterator[None]:
    """Every call made on this thread while the block runs gets ``count`` threads.

    For a thread that is one of several running side by side, each given its share of the cores.
    """
    previous = _pinned()
    _this_thread.pinned = max(1, int(count))
    try:
        yield
    finally:
        _this_thread.pinned = previous


@contextmanager
def running() -> Iterator[None]:
    """Count this process among the runs sharing the machine while the block runs."""
    global _registration, _registered, _depth, _counted
    if _depth == 0:
        folder = registry()
        try:
            folder.mkdir(mode=0o700, exist_ok=True)
            name = folder / f"{os.getpid()}-{time.monotonic_ns()}"
            handle = open(name.with_suffix(".new"), "w")  # noqa: SIM115
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # locked before it is visible, so no one counting can take it for a dead run's
            os.rename(handle.name, name.with_suffix(".run"))
            _registration, _registered = handle, name.with_suffix(".run")
        except OSError:
            pass  # a read-only temporary folder: this run goes uncounted, not refused
        _counted = (-RECOUNT_S, 1)
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0 and _registration is not None:
            _registered.unlink(missing_ok=True)
            _registration.close()
            _registration = None
            _counted = (-RECOUNT_S, 1)
