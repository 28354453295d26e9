"""Thread counts: one thread for small work, a share of the cores for large, never more."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import faiss
import numpy as np
import pytest

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.index import FlatIndex


@pytest.fixture(autouse=True)
def own_registry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A registry of its own, so that runs elsewhere on the machine do not count here."""
    monkeypatch.setattr(threads.tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.delenv(threads.FIXED, raising=False)
    monkeypatch.setattr(threads, "_counted", (-threads.RECOUNT_S, 1))
    return tmp_path


def holder(registry: Path) -> subprocess.Popen[bytes]:
    """Another process that counts itself as a run until it is killed."""
    code = textwrap.dedent(
        f"""
        import sys, time
        from nnpolicy import threads
        threads.tempfile.gettempdir = lambda: {str(registry)!r}
        with threads.running():
            print("ready", flush=True)
            time.sleep(60)
        """
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    assert process.stdout is not None and process.stdout.readline().strip() == b"ready"
    return process


def fresh_count() -> int:
    threads._counted = (-threads.RECOUNT_S, 1)
    return threads.runs_sharing()


def test_runs_sharing_counts_live_runs_and_forgets_dead_ones(own_registry: Path) -> None:
    with threads.running():
        assert fresh_count() == 1
        other = holder(own_registry)
        try:
            assert fresh_count() == 2
        finally:
            other.send_signal(signal.SIGKILL)
            other.wait()
        assert fresh_count() == 1  # a killed run holds no lock
    assert list(threads.registry().glob("*.run")) == []  # its file, and ours, are gone


def test_share_divides_the_cores_among_the_runs(
    own_registry: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(threads, "cores", lambda: 8)
    with threads.running():
        assert threads.share() == 8
        others = [holder(own_registry) for _ in range(3)]
        try:
            threads._counted = (-threads.RECOUNT_S, 1)
            assert threads.share() == 2
        finally:
            for other in others:
                other.kill()
                other.wait()


def test_small_searches_get_one_thread_and_large_ones_the_share(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(threads, "cores", lambda: 4)
    assert threads.search_threads(2, 100, 68) == 1  # 13,600 multiply-adds: too small for a team
    assert threads.search_threads(1, 10_000_000, 68) == 1  # one query cannot be split
    assert threads.search_threads(100, 1_000_000, 68) == 4
    assert threads.search_threads(3, 10_000_000, 68) == 3  # no more threads than queries


def test_the_variable_fixes_every_count(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(threads.FIXED, "3")
    assert threads.share() == 3
    assert threads.search_threads(1, 10, 2) == 3
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(threads.FIXED, bad)
        with pytest.raises(NNPolicyError, match="NNPOLICY_THREADS"):
            threads.share()


@pytest.fixture
def two_core_index(monkeypatch: pytest.MonkeyPatch) -> FlatIndex:
    """500 keys on a machine of 2 cores, where 50 queries pay for a team and 1 does not."""
    monkeypatch.setattr(threads, "cores", lambda: 2)
    monkeypatch.setattr(threads, "TEAM_WORK", 1_000.0)
    index = FlatIndex(4)
    index.add(np.random.default_rng(0).standard_normal((500, 4)))
    return index


def test_a_search_sets_faiss_to_the_count_it_chose(two_core_index: FlatIndex) -> None:
    index = two_core_index
    index.search(np.zeros((1, 4)))
    assert faiss.omp_get_max_threads() == 1
    index.search(np.zeros((50, 4)))
    assert faiss.omp_get_max_threads() == 2
    threads.apply(1)


def test_a_registry_that_cannot_be_made_leaves_the_run_uncounted_not_refused(
    own_registry: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = own_registry / "a-file"
    blocker.write_text("")
    monkeypatch.setattr(threads, "registry", lambda: blocker / "runs")
    with threads.running():
        assert threads._registration is None
        assert threads.share() >= 1


def test_counts_are_cached_briefly(own_registry: Path) -> None:
    with threads.running():
        first = fresh_count()
        other = holder(own_registry)
        try:
            assert threads.runs_sharing() == first  # within RECOUNT_S of the count
            time.sleep(threads.RECOUNT_S)
            assert threads.runs_sharing() == first + 1
        finally:
            other.kill()
            other.wait()


def test_a_pinned_thread_gets_its_count_and_leaves_the_others_theirs(
    two_core_index: FlatIndex,
) -> None:
    index = two_core_index
    index.search(np.zeros((50, 4)))
    assert faiss.omp_get_max_threads() == 2
    seen: list[int] = []

    def pinned_search() -> None:
        with threads.pinned(1):
            seen.append(threads.share())
            index.search(np.zeros((50, 4)))
            seen.append(faiss.omp_get_max_threads())
        seen.append(threads.share())

    worker = threading.Thread(target=pinned_search)
    worker.start()
    worker.join()
    assert seen == [1, 1, 2]
    assert faiss.omp_get_max_threads() == 2  # OpenMP's count is the calling thread's own
    threads.apply(1)
