"""Durable file operations and folder locks: the only way nnpolicy writes its own files.

Every write goes through a handful of primitives here, so that a crash (a kill, a power cut)
at any moment leaves each file either as it was or as intended, never half written:

- a file is replaced by writing a temporary sibling, syncing it to disk, then renaming it over
  the old one (POSIX rename is atomic) and syncing the folder that holds the name;
- a line is appended and synced before anything that depends on it is written;
- a folder is locked with ``fcntl.flock`` for as long as one command writes it; the kernel
  releases the lock when the process dies, however it dies.

Temporary files carry ``.partial`` in their names; readers ignore them and writers remove the
ones a crash left behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from nnpolicy.errors import NNPolicyError

PARTIAL = ".partial"
LOCK_FILE = ".nnpolicy.lock"

try:  # fcntl is POSIX only
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]


def sync_folder(folder: Path) -> None:
    """Make the names in ``folder`` (new, renamed, removed) durable."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def partial_name(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place (unique to this process)."""
    return path.with_name(f"{path.name}{PARTIAL}-{os.getpid()}")


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data``: a crash leaves the old file or the new one, never half."""
    partial = partial_name(path)
    with partial.open("wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    replace(partial, path)


def write_text_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` (UTF-8), atomically and durably."""
    write_bytes_atomic(path, text.encode())


def write_json_atomic(path: Path, data: Any) -> None:
    """Replace ``path`` with ``data`` as indented JSON, atomically and durably."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def replace(source: Path, target: Path) -> None:
    """Rename ``source`` over ``target`` and make the new name durable."""
    os.replace(source, target)
    sync_folder(target.parent)


def append_line(path: Path, line: str) -> None:
    """Append one line to ``path`` and sync it to disk before returning."""
    with path.open("a") as handle:
        handle.write(line + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def remove(path: Path) -> None:
    """Remove the file ``path`` if it exists."""
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


def remove_partials(folder: Path) -> None:
    """Remove what interrupted writes left in ``folder``."""
    for leftover in folder.glob(f"*{PARTIAL}-*"):
        if leftover.is_file():
            remove(leftover)


class FolderLock:
    """An exclusive lock on a folder, held by one command while it writes there.

    The lock is ``flock`` on a small file in the folder, which also names the holder (process,
    host, command, since when) so that a refused command can say who holds it.
    """

    def __init__(self, folder: Path):
        self.folder = folder
        self.path = folder / LOCK_FILE
        self._handle: IO[str] | None = None

    def acquire(self) -> FolderLock:
        """Take the lock, or raise ``NNPolicyError`` naming the process that holds it."""
        handle = self.path.open("a+")
        if fcntl is not None:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "another process"
                handle.close()
                raise NNPolicyError(
                    f"{self.folder} is in use by {holder}; wait for it to finish, "
                    "or stop it, then try again"
                ) from None
        handle.seek(0)
        handle.truncate()
        command = " ".join(Path(sys.argv[0]).name.split() + sys.argv[1:])[:200]
        handle.write(
            f"process {os.getpid()} on {socket.gethostname()} ({command!r}, since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')})\n"
        )
        handle.flush()
        self._handle = handle
        return self

    def release(self) -> None:
        """Let go of the lock (the holder's note stays; it is rewritten by the next holder)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> FolderLock:
        return self.acquire() if self._handle is None else self

    def __exit__(self, *exc: object) -> None:
        self.release()


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[FolderLock]:
    """Hold ``folder``'s lock for the ``with`` block (the folder must exist)."""
    lock = FolderLock(folder).acquire()
    try:
        yield lock
    finally:
        lock.release()


def is_locked(folder: Path) -> bool:
    """Whether some live process holds ``folder``'s lock."""
    path = folder / LOCK_FILE
    if fcntl is None or not path.is_file():
        return False
    with path.open("a+") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
        return False
